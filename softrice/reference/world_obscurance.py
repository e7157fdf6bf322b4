"""Ground truth for obscurance in world space: how much of the sphere lies inside the solids.

The screen-space truth (``softrice.reference.exhaustive_obscurance``) is exact for the model
every technique shares: the depth buffer as a height field, everything behind a visible
surface counted as solid. That model cannot see what it gets wrong: thin objects counted as
infinitely thick, halos where a near object is counted as filling the space behind it, and
geometry that is off the screen or hidden. This truth looks at the scene itself.

Definition. For a G-buffer point ``p`` and a sphere radius ``R``,

    O(p) = vol(B(p, R) ∩ S) / vol(B(p, R)),

``S`` the scene's solids:

* every *closed* surface of the scene (a connected part of the merged triangles, vertices
  welded by position, in which each edge is used as often in one direction as in the other:
  the oriented boundary of a union of solids) bounds its interior; parts that touch face to
  face, such as the 5 m pieces of the sushi bar's counter, are one solid together; a part
  wound inside out (negative volume) is turned the right way (so a cavity modelled as a
  separate inward-facing shell would count as solid);
* the scene's *boundary*: open planar surfaces that lie on a face of the scene's bounding
  box and face into it (the floor, and the walls of a room) count as the half-space beyond
  that face, within the rectangle they cover: the floor is the top of an infinitely deep
  slab of ground, a wall the front of the building behind it;
* every other open part (a tube without caps, a one-sided sheet inside the scene, a
  liquid's surface) counts as zero thickness: volume 0. ``solid_report`` lists what counts
  as what.

A point on an open floor thus gets 1/2, the same as the screen-space model's flat open
surface. With ``hemisphere=True`` the ball is cut to its half on the side of the surface's
normal, ``vol(H(p, R) ∩ S) / vol(H(p, R))``: open floor 0, the truth of
``softrice.obscurance.hemisphere``'s remap.

Estimator. ``O(p) = (1 / 4 pi) ∫_sphere g(w) dw`` with ``g(w) = (3 / R^3) ∫_0^R 1_S(p + r w)
r^2 dr`` the occupied share of the thin cone around direction ``w``. Each pixel casts
``samples`` rays from ``p``: a spherical Fibonacci set of ``samples / 2`` directions and their
opposites (antithetic pairs: a flat floor gives exactly ``g(w) + g(-w) = 1``), turned by a
random rotation per pixel (seeded). Along each ray, Embree returns the hits one after the
other; between consecutive hits the ray is inside a solid when the hit before is a front
face (entering: the outward normal against the ray) or the hit after is a back face
(leaving). Each inside segment ``[a, b]`` adds ``(b^3 - a^3) / R^3``; the boundary slabs (boxes
outside the bounding box: they never overlap a solid) add their parts analytically. The
mean over the rays is an unbiased estimate of ``O``.

Why the "or". Two solids that touch face to face (a plate on the counter) have coincident
faces; Embree reports one of the pair and the next query steps past both. The segment after
the contact is bounded by the contact and by the far solid's own back face, which the "or"
still sees; only a segment with a contact at both ends (a solid squeezed between two others
along the ray), or inside three solids that overlap, can be missed. A segment can never be
counted inside when it is not: outside a solid, the hit before is a back face and the hit
after a front face. Rays start ``eps`` off the surface along the face normal that faces the
camera (outside every solid: the camera ray reached the point through free space), ``eps``
16 float32 steps at the point's coordinates (``origin_offsets``).

Error and cost. The antithetic, stratified directions make the estimate exact for a flat
floor and converge faster than ``1 / sqrt(N)`` near smooth shapes
(``tests/test_world_obscurance.py``: a floor point near a wall, also with the wall cut into
touching boxes, a point on a sphere). Systematic errors: the ``eps`` offset moves the
sphere's centre off the surface, about ``-0.75 eps / R`` on a flat floor; a segment squeezed
between two contacts can be lost (see "Why the or"); a ray is cut after ``MAX_HITS``
queries. The cost is one Embree query per hit within ``R`` plus one per ray, the bookkeeping
in Numba; ``benchmarks/world_obscurance.py`` measures time and noise on the sushi bar.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from softrice import validation
from softrice.obscurance._common import check_radius
from softrice.reference.shadows import _gbuffer_arrays

MAX_SAMPLES = 4096  # rays per pixel
MAX_HITS = 64  # Embree queries per ray at most (a ray still going is cut there)
_CHUNK_RAYS = 1 << 18  # rays per batch: memory stays bounded at any resolution
_ORIGIN_ULPS = 16.0  # ray origins: this many float32 steps off the surface
_STEP_ULPS = 4.0  # after a hit, the next query starts this many float32 steps further on
_WELD = 1e-9  # vertices closer than this share of the scene's extent are welded
_CACHE_SIZE = 2


# ---------------------------------------------------------------------------------------------
# which parts are solid


@njit(cache=True)
def _find(parent, x):
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


@njit(cache=True)
def _join(n_faces, pairs):
    """Connected part of every face, by union-find over the (K, 2) face pairs."""
    parent = np.arange(n_faces)
    for k in range(pairs.shape[0]):
        a, b = _find(parent, pairs[k, 0]), _find(parent, pairs[k, 1])
        if a != b:
            parent[b] = a
    out = np.empty(n_faces, np.int64)
    for f in range(n_faces):
        out[f] = _find(parent, f)
    return out


def _welded(positions: np.ndarray, extent: float) -> np.ndarray:
    """Vertex ids with vertices at the same position (to ``_WELD * extent``) merged."""
    grid = np.round(positions / (_WELD * max(extent, 1e-300))).astype(np.int64)
    return np.unique(grid, axis=0, return_inverse=True)[1].reshape(-1)


def _edge_sums(key: np.ndarray, sign: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Group ids of ``key`` and, per group, the sum of ``sign`` (0: balanced)."""
    _, group = np.unique(key, return_inverse=True)
    return group.reshape(-1), np.bincount(group.reshape(-1), weights=sign)


def _closed_parts(welded: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(part of each face, closed flag per part).

    Faces are joined across every edge that the whole scene uses as often in one direction
    as in the other (an edge where an open sheet meets a solid is not); a part is closed when
    its own faces use each of its edges equally often in both directions.
    """
    m = len(welded)
    if m == 0:
        return np.zeros(0, np.int64), np.zeros(0, bool)
    a = welded.reshape(-1)
    b = welded[:, [1, 2, 0]].reshape(-1)
    v = int(welded.max()) + 1
    key = np.minimum(a, b) * v + np.maximum(a, b)
    sign = np.where(a < b, 1.0, -1.0)
    face = np.repeat(np.arange(m), 3)
    group, total = _edge_sums(key, sign)
    shared = total[group] == 0.0
    order = np.argsort(group[shared], kind="stable")
    g, f = group[shared][order], face[shared][order]
    same = g[1:] == g[:-1]
    pairs = np.stack([f[:-1][same], f[1:][same]], axis=1)
    _, part = np.unique(_join(m, pairs), return_inverse=True)
    part = part.reshape(-1)
    n = int(part.max()) + 1
    own_group, own_total = _edge_sums(np.repeat(part, 3) * (v * v) + key, sign)
    bad = np.zeros(n, bool)
    np.logical_or.at(bad, np.repeat(part, 3), own_total[own_group] != 0.0)
    return part, ~bad


def _signed_volumes(p: np.ndarray, faces: np.ndarray, part: np.ndarray, n: int) -> np.ndarray:
    a, b, c = (p[faces[:, k]] for k in range(3))
    return np.bincount(part, weights=np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0, minlength=n)


def _boundary_slabs(p: np.ndarray, faces: np.ndarray, candidate: np.ndarray, tol: float):
    """Faces on a face of the bounding box, facing in, and per such box face the slab beyond.

    Returns (M,) bool and a tuple of (lo, hi) corners (3,) of the slabs: infinite in the
    outward direction, the rectangle the faces cover across it.
    """
    cross = np.cross(p[faces[:, 1]] - p[faces[:, 0]], p[faces[:, 2]] - p[faces[:, 0]])
    length = np.linalg.norm(cross, axis=1)
    corners = p[faces]  # (M, 3, 3)
    box_lo, box_hi = p.min(axis=0), p.max(axis=0)
    on = np.zeros(len(faces), bool)
    slabs = []
    for axis in range(3):
        for plane, inward in ((box_lo[axis], 1.0), (box_hi[axis], -1.0)):
            facing = inward * cross[:, axis] >= 0.999 * length
            flat = np.all(np.abs(corners[:, :, axis] - plane) <= tol, axis=1)
            mine = candidate & facing & flat & (length > 0.0)
            if not mine.any():
                continue
            on |= mine
            pts = corners[mine].reshape(-1, 3)
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            lo[axis], hi[axis] = (-np.inf, plane) if inward > 0 else (plane, np.inf)
            slabs.append((lo, hi))
    return on, tuple(slabs)


@dataclass(frozen=True)
class Solids:
    """A scene's triangles sorted into what counts as solid (module docstring).

    Attributes: ``positions`` (N, 3) and ``faces`` (M, 3) of the closed parts (the triangles
    the rays see), ``normals`` (M, 3) their outward unit normals, ``slabs`` the boundary's
    half-spaces as boxes ``(lo, hi)`` (3,) with one infinite side, ``extent`` the scene's
    bounding-box diagonal and ``report``: per mesh name, the numbers of its triangles in
    closed parts, on the boundary and in other (zero-thickness) open parts.
    """

    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    slabs: tuple[tuple[np.ndarray, np.ndarray], ...]
    extent: float
    report: dict[str, tuple[int, int, int]]


def solids(scene: Any) -> Solids:
    """Sort the scene's triangles into closed solids, boundary and zero-thickness open parts.

    Parameters
    ----------
    scene : Scene
        The scene (its ``merged()`` geometry and mesh names are read).

    Returns
    -------
    Solids
        The closed parts' triangles with outward normals, the boundary's slabs and a
        per-mesh report (module docstring, "Definition").

    Examples
    --------
    >>> import softrice as sr
    >>> s = solids(sr.builtin_scene("box-on-plane"))
    >>> s.report["box"], s.report["ground"], [(float(lo[1]), float(hi[1])) for lo, hi in s.slabs]
    ((12, 0, 0), (0, 200, 0), [(-inf, 0.0)])
    """
    geometry = scene.merged()
    p = np.asarray(geometry.positions, np.float64)
    faces = np.asarray(geometry.faces, np.int64)
    lo, hi = p.min(axis=0), p.max(axis=0)
    extent = float(np.linalg.norm(hi - lo))
    welded = _welded(p, extent)[faces]
    keep = ~(welded == np.roll(welded, 1, axis=1)).any(axis=1)  # welded shut: bounds nothing
    part = np.full(len(faces), -1, np.int64)
    part[keep], closed = _closed_parts(welded[keep])
    volume = _signed_volumes(p - (lo + hi) / 2.0, faces[keep], part[keep], len(closed))
    closed = np.append(closed & (np.abs(volume) > 0.0), False)  # part -1: not closed
    volume = np.append(volume, 0.0)
    face_closed = closed[part]
    face_boundary, slabs = _boundary_slabs(p, faces, ~face_closed, 1e-6 * max(extent, 1e-300))
    normals = _outward_normals(p, faces[face_closed], np.sign(volume[part[face_closed]]))
    report = _report(scene, geometry.face_mesh, face_closed, face_boundary)
    return Solids(p, faces[face_closed], normals, slabs, extent, report)


def _outward_normals(p: np.ndarray, faces: np.ndarray, sign: np.ndarray) -> np.ndarray:
    cross = np.cross(p[faces[:, 1]] - p[faces[:, 0]], p[faces[:, 2]] - p[faces[:, 0]])
    length = np.linalg.norm(cross, axis=1, keepdims=True)
    return sign[:, None] * cross / np.where(length > 0.0, length, 1.0)


def _report(scene, face_mesh, face_closed, face_boundary) -> dict[str, tuple[int, int, int]]:
    out: dict[str, tuple[int, int, int]] = {}
    for k, mesh in enumerate(scene.meshes):
        mine = face_mesh == k
        c, g = int(np.sum(mine & face_closed)), int(np.sum(mine & face_boundary))
        name = mesh.name or f"mesh {k}"
        prev = out.get(name, (0, 0, 0))
        out[name] = (prev[0] + c, prev[1] + g, prev[2] + int(np.sum(mine)) - c - g)
    return out


def solid_report(scene: Any) -> dict[str, tuple[int, int, int]]:
    """Per mesh name: triangles in closed solids, on the boundary, in zero-thickness parts.

    Parameters
    ----------
    scene : Scene
        The scene to sort (see :func:`solids`).

    Returns
    -------
    dict of str to (int, int, int)
        ``(closed, boundary, open)`` triangle counts per mesh name.

    Examples
    --------
    >>> import softrice as sr
    >>> solid_report(sr.builtin_scene("sphere"))["sphere"]
    (5120, 0, 0)
    """
    return solids(scene).report


# ---------------------------------------------------------------------------------------------
# rays


class _Rays:
    """Embree closest-hit queries over the closed parts (float32, centred on the scene)."""

    def __init__(self, s: Solids) -> None:
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        self.solids = s
        self.centre = (s.positions.min(axis=0) + s.positions.max(axis=0)) / 2.0
        self.scene = None
        if len(s.faces):
            self.scene = rtcore_scene.EmbreeScene()
            vertices = (s.positions - self.centre).astype(np.float32)
            TriangleMesh(scene=self.scene, vertices=vertices, indices=s.faces.astype(np.int32))

    def first_hits(self, origins: np.ndarray, directions: np.ndarray):
        """(distance, face) of the first hit per ray; inf and -1 where it misses."""
        n = len(origins)
        if self.scene is None or n == 0:
            return np.full(n, np.inf), np.full(n, -1, np.int64)
        o = (origins - self.centre).astype(np.float32)
        out = self.scene.run(o, directions.astype(np.float32), output=1)
        face = np.asarray(out["primID"], np.int64)
        hit = face >= 0
        t = np.where(hit, np.asarray(out["tfar"], np.float64), np.inf)
        face[~hit] = -1
        return t, face


_cache: OrderedDict[int, tuple[Any, _Rays]] = OrderedDict()


def _rays_for(scene: Any) -> _Rays:
    geometry = scene.merged()
    key = id(geometry)
    if key in _cache:
        _cache.move_to_end(key)
        return _cache[key][1]
    rays = _Rays(solids(scene))
    _cache[key] = (geometry, rays)
    while len(_cache) > _CACHE_SIZE:
        _cache.popitem(last=False)
    return rays


@njit(cache=True)
def _shell(a, b, big_r):
    """The share ``(b^3 - a^3) / R^3`` of a ray's cone between distances a < b (clipped)."""
    a = min(max(a, 0.0), big_r)
    b = min(max(b, 0.0), big_r)
    return max(b**3 - a**3, 0.0) / big_r**3


@njit(cache=True)
def _slab_intervals(origins, directions, lo, hi):
    """(n, S) distances t0, t1 along each ray inside each box [lo_k, hi_k] (t0 >= t1: it
    misses), by the slab method; the boxes may be infinite on some sides."""
    n, count = origins.shape[0], lo.shape[0]
    t0 = np.zeros((n, count))
    t1 = np.full((n, count), np.inf)
    for i in range(n):
        for k in range(count):
            near, far = 0.0, np.inf
            for axis in range(3):
                o, d = origins[i, axis], directions[i, axis]
                if d == 0.0:
                    if o < lo[k, axis] or o > hi[k, axis]:
                        near, far = np.inf, -np.inf
                    continue
                a, b = (lo[k, axis] - o) / d, (hi[k, axis] - o) / d
                near, far = max(near, min(a, b)), min(far, max(a, b))
            t0[i, k], t1[i, k] = near, far
    return t0, t1


@njit(cache=True)
def _advance(live, t, face, normals, directions, state, t0, t1, big_r, step):
    """Book one query's hits: add the segment from the previous hit to this one (all of it
    if the hit before enters or this one leaves, else its parts in the boundary slabs) and
    move on. ``state`` columns: previous hit distance, entering flag, previous face, total.
    Returns which rays go on (hit before R, or the same face again: stepped past)."""
    go_on = np.zeros(live.shape[0], np.bool_)
    for q in range(live.shape[0]):
        r = live[q]
        f = face[q]
        if f >= 0 and f == state[r, 2]:  # the same triangle again: step further on
            state[r, 0] += step
            go_on[q] = True
            continue
        leaving = False
        if f >= 0:
            dot = 0.0
            for axis in range(3):
                dot += normals[f, axis] * directions[r, axis]
            leaving = dot > 0.0
        end = t[q] if f >= 0 else np.inf
        a = state[r, 0]
        if state[r, 1] > 0.0 or leaving:
            state[r, 3] += _shell(a, end, big_r)
        else:
            for k in range(t0.shape[1]):
                state[r, 3] += _shell(max(a, t0[r, k]), min(end, t1[r, k]), big_r)
        if f >= 0:
            state[r, 0], state[r, 1], state[r, 2] = t[q], 0.0 if leaving else 1.0, f
            go_on[q] = t[q] < big_r
    return go_on


def _march(rays: _Rays, origins: np.ndarray, directions: np.ndarray, big_r: float, step: float):
    """g(w) (module docstring) for every ray: the occupied share of its cone up to R."""
    s = rays.solids
    lo = np.array([b[0] for b in s.slabs]).reshape(-1, 3)
    hi = np.array([b[1] for b in s.slabs]).reshape(-1, 3)
    t0, t1 = _slab_intervals(origins, directions, lo, hi)
    state = np.zeros((len(origins), 4))  # the ray starts outside every solid
    state[:, 2] = -1.0
    live = np.arange(len(origins))
    for _ in range(MAX_HITS):  # a ray cut at MAX_HITS keeps what it has
        if len(live) == 0:
            break
        start = state[live, 0] + np.where(state[live, 2] >= 0, step, 0.0)
        at = origins[live] + start[:, None] * directions[live]
        t, face = rays.first_hits(at, directions[live])
        go_on = _advance(live, t + start, face, s.normals, directions, state, t0, t1, big_r, step)
        live = live[go_on]
    return state[:, 3]


# ---------------------------------------------------------------------------------------------
# directions


def fibonacci_directions(n: int) -> np.ndarray:
    """(2 n, 3) unit vectors: a spherical Fibonacci set of n and their opposites.

    Parameters
    ----------
    n : int
        Directions in the first half (>= 1).

    Returns
    -------
    numpy.ndarray
        ``(2 n, 3)`` float64; row ``n + k`` is ``-row k``.

    Examples
    --------
    >>> d = fibonacci_directions(3)
    >>> d.shape, bool(abs(d.sum()) < 1e-12)
    ((6, 3), True)
    """
    k = np.arange(n) + 0.5
    y = 1.0 - 2.0 * k / n
    phi = math.pi * (3.0 - math.sqrt(5.0)) * k
    r = np.sqrt(np.maximum(1.0 - y * y, 0.0))
    d = np.stack([r * np.cos(phi), y, r * np.sin(phi)], axis=1)
    return np.concatenate([d, -d])


def _random_rotations(count: int, rng: np.random.Generator) -> np.ndarray:
    """(count, 3, 3) uniformly random rotations (unit quaternions from 3 uniforms each)."""
    u1, u2, u3 = rng.random((3, count))
    a, b = np.sqrt(1.0 - u1), np.sqrt(u1)
    w, x = a * np.sin(2 * math.pi * u2), a * np.cos(2 * math.pi * u2)
    y, z = b * np.sin(2 * math.pi * u3), b * np.cos(2 * math.pi * u3)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


# ---------------------------------------------------------------------------------------------
# the truth


def _check_samples(samples) -> int:
    ok = isinstance(samples, (int, np.integer)) and not isinstance(samples, bool)
    if not ok or not 2 <= samples <= MAX_SAMPLES or samples % 2:
        raise ValueError(
            f"samples must be an even whole number in 2 .. {MAX_SAMPLES} (rays per pixel, "
            f"in opposite pairs), got {samples!r}"
        )
    return int(samples)


def origin_offsets(position: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """The rays' start offsets off the surface: 16 float32 steps at the point's coordinates.

    Parameters
    ----------
    position : numpy.ndarray
        (N, 3) surface points (world metres).
    centre : numpy.ndarray
        (3,) the centre Embree's float32 coordinates are taken from.

    Returns
    -------
    numpy.ndarray
        (N,) eps in metres: ``_ORIGIN_ULPS`` float32 steps at the larger of the point's
        largest world coordinate (the G-buffer's rounding) and its largest coordinate
        relative to ``centre`` (Embree's).

    Examples
    --------
    >>> origin_offsets(np.array([[200.0, 1.0, 0.0]]), np.zeros(3))  # 16 * 2^-16
    array([0.00024414])
    """
    a = np.max(np.abs(position), axis=1)
    b = np.max(np.abs(position - centre), axis=1)
    return _ORIGIN_ULPS * np.spacing(np.maximum(a, b).astype(np.float32)).astype(np.float64)


def _ray_origins(scene, position, triangle, centre):
    """Surface points moved eps along the face normal that faces the camera, and that
    normal."""
    normals = np.asarray(scene.merged().face_normals, np.float64)[triangle]
    eye = np.asarray(scene.camera.eye, np.float64)
    flip = np.einsum("ij,ij->i", normals, eye - position) < 0.0
    normals[flip] *= -1.0
    return position + origin_offsets(position, centre)[:, None] * normals, normals


def _into_hemisphere(d: np.ndarray, normals: np.ndarray, n: int) -> np.ndarray:
    """(P * n, 3) directions: each of the P pixels' n directions turned to the side of its
    normal (``w`` with ``w . N < 0`` replaced by ``-w``)."""
    d = d.reshape(len(normals), n, 3)
    below = np.einsum("pki,pi->pk", d, normals) < 0.0
    return np.where(below[..., None], -d, d).reshape(-1, 3)


def world_obscurance(
    scene: Any,
    gbuffer: Any,
    radius: float,
    *,
    samples: int = 64,
    seed: int = 0,
    hemisphere: bool = False,
) -> np.ndarray:
    """(H, W) float64 world-space obscurance: the share of each sphere inside the solids.

    Parameters
    ----------
    scene : Scene
        The scene the G-buffer was rendered from (its closed surfaces, boundary and camera).
    gbuffer : GBuffer
        ``position`` (H, W, 3) and ``triangle`` (H, W) (an index into ``scene.merged()``).
    radius : float
        The sphere's radius ``R`` in metres.
    samples : int, optional
        Rays per pixel, even (opposite pairs), 2 .. ``MAX_SAMPLES``.
    seed : int, optional
        Picks the per-pixel rotations; the same seed gives the same bits.
    hemisphere : bool, optional
        The share of the half ball on the side of the surface's normal (the face normal
        that faces the camera) instead of the whole ball: every ray direction on the other
        side is turned over, so the pairs become ``samples / 2`` directions counted twice.
        Open ground gets 0, a flat wall or floor of a solid ``2 O_sphere - 1``
        (``softrice.obscurance.hemisphere``).

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` float64 in [0, 1], NaN where the G-buffer is empty.

    References
    ----------
    Loos and Sloan, "Volumetric Obscurance", I3D 2010 (the definition); the module docstring
    (what counts as solid, the estimator, its error).

    Examples
    --------
    >>> import softrice as sr
    >>> scene = sr.builtin_scene("plane")
    >>> frame = sr.render(scene, 24, 16, shadow_filter=None, obscurance=None)
    >>> o = world_obscurance(scene, frame.gbuffer, 0.5, samples=8)
    >>> round(float(np.nanmedian(o)), 3)  # open ground: half of each sphere is below it
    0.5
    >>> o = world_obscurance(scene, frame.gbuffer, 0.5, samples=8, hemisphere=True)
    >>> round(float(np.nanmedian(o)), 3)  # the half ball above the ground is empty
    0.0
    """
    big_r = check_radius(radius)
    if not isinstance(hemisphere, (bool, np.bool_)):
        raise ValueError(f"hemisphere must be True or False, got {hemisphere!r}")
    n = _check_samples(samples)
    rng_seed = validation.integer(seed, "seed", 0)
    position, _ = _gbuffer_arrays(gbuffer)
    triangle = np.asarray(getattr(gbuffer, "triangle", None))
    if triangle.shape != position.shape[:2]:
        raise ValueError(
            f"gbuffer.triangle must be (H, W) like gbuffer.position, got {triangle.shape}"
        )
    rays = _rays_for(scene)
    s = rays.solids
    scale = max(float(np.max(np.abs(s.positions - rays.centre), initial=0.0)), big_r, 1e-30)
    step = _STEP_ULPS * float(np.spacing(np.float32(scale)))
    out = np.full(triangle.shape, np.nan)
    pixels = np.flatnonzero(triangle.reshape(-1) >= 0)
    base = fibonacci_directions(n // 2)
    per_chunk = max(1, _CHUNK_RAYS // n)
    flat_p = position.reshape(-1, 3).astype(np.float64)
    flat_t = triangle.reshape(-1).astype(np.int64)
    for chunk, first in enumerate(range(0, len(pixels), per_chunk)):
        idx = pixels[first : first + per_chunk]
        rng = np.random.default_rng([rng_seed, chunk])
        turn = _random_rotations(len(idx), rng)
        d = np.einsum("pij,kj->pki", turn, base).reshape(-1, 3)
        o, normals = _ray_origins(scene, flat_p[idx], flat_t[idx], rays.centre)
        if hemisphere:
            d = _into_hemisphere(d, normals, n)
        g = _march(rays, np.repeat(o, n, axis=0), d, big_r, step)
        out.reshape(-1)[idx] = g.reshape(len(idx), n).mean(axis=1)
    return out
