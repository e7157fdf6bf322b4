"""Procedural meshes: plane, box, rounded box, sphere, cylinder, torus and surfaces of revolution.

Every function returns a :class:`softrice.scene.Mesh` centred on the origin (the plane lies in
y = 0), in metres, with faces wound counter-clockwise seen from outside (outward normals).
Flat shapes (plane, box) have no vertex normals, so they shade flat; curved ones carry unit
vertex normals for smooth shading. Hard edges of curved shapes (the rim of a cylinder) use
separate vertices on each side of the edge.

``lathe`` is the workhorse of the sushi bar: it revolves a profile ``(r, y)`` about the y axis,
which makes plates, cups, bowls, lamp shades and cylinders from a few numbers.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from softrice import validation
from softrice.scene import DEFAULT_ALBEDO, Mesh


def _count(value: int, name: str, minimum: int, maximum: int = 4096) -> int:
    return validation.integer(value, name, minimum, maximum)


def _sizes(value: float | ArrayLike, name: str, n: int) -> np.ndarray:
    a = np.asarray(value, dtype=object)
    items = [value] * n if a.ndim == 0 else list(value)  # type: ignore[arg-type]
    if len(items) != n:
        raise ValueError(f"{name} must be one positive number or {n} of them, got {value!r}")
    return np.array([validation.positive(v, name) for v in items])


def _counts(value: int | ArrayLike, name: str, n: int, minimum: int) -> list[int]:
    items = [value] * n if np.ndim(value) == 0 else list(value)  # type: ignore[arg-type]
    if len(items) != n:
        raise ValueError(f"{name} must be one integer or {n} of them, got {value!r}")
    return [_count(v, name, minimum) for v in items]


def _grid(
    center: np.ndarray,
    u_axis: np.ndarray,
    v_axis: np.ndarray,
    u_coords: np.ndarray,
    v_coords: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """A quad grid ``center + u * u_axis + v * v_axis``, two triangles per cell, normal u x v."""
    uu, vv = np.meshgrid(u_coords, v_coords, indexing="ij")
    positions = center + uu[..., None] * u_axis + vv[..., None] * v_axis
    nu, nv = len(u_coords), len(v_coords)
    idx = np.arange(nu * nv).reshape(nu, nv)
    p00, p10 = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    p01, p11 = idx[:-1, 1:].ravel(), idx[1:, 1:].ravel()
    faces = np.concatenate([np.stack([p00, p10, p01], 1), np.stack([p10, p11, p01], 1)])
    return positions.reshape(-1, 3), faces


def _concat(parts: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    offsets = np.cumsum([0] + [len(p) for p, _ in parts[:-1]])
    positions = np.concatenate([p for p, _ in parts])
    faces = np.concatenate([f + o for (_, f), o in zip(parts, offsets, strict=True)])
    return positions, faces


_X, _Y, _Z = np.eye(3)
# (outward normal, u axis, v axis) with u x v = normal, for the six faces of a box
_BOX_FACES = (
    (_X, _Y, _Z),
    (-_X, _Z, _Y),
    (_Y, _Z, _X),
    (-_Y, _X, _Z),
    (_Z, _X, _Y),
    (-_Z, _Y, _X),
)


def _box_surface(coords: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The six faces of the box spanned by per-axis grid coordinates (first/last = the sides)."""
    parts = []
    for normal, u, v in _BOX_FACES:
        axis, ua, va = (int(np.argmax(np.abs(a))) for a in (normal, u, v))
        side = coords[axis][-1] if normal[axis] > 0 else -coords[axis][-1]
        parts.append(_grid(normal * abs(side), u, v, coords[ua], coords[va]))
    return _concat(parts)


def plane(
    size: float | ArrayLike = 10.0,
    subdivisions: int | ArrayLike = 1,
    *,
    albedo: ArrayLike = DEFAULT_ALBEDO,
    name: str = "plane",
) -> Mesh:
    """A square (or ``size = (sx, sz)``) in y = 0 facing +y, split into a grid of cells.

    Parameters
    ----------
    size : float or array_like, optional
        Edge length in metres, or ``(sx, sz)``.
    subdivisions : int or array_like, optional
        Cells along each edge, or ``(nx, nz)``.
    albedo : array_like, optional
        Linear RGB in [0, 1].
    name : str, optional
        The mesh's name.

    Returns
    -------
    Mesh
        ``(nx + 1)(nz + 1)`` vertices, ``2 nx nz`` triangles, flat-shaded.

    Examples
    --------
    >>> from softrice.scene import face_normals
    >>> m = plane(2.0, subdivisions=2)
    >>> len(m.positions), len(m.faces), face_normals(m.positions, m.faces)[0].tolist()
    (9, 8, [0.0, 1.0, 0.0])
    """
    sx, sz = _sizes(size, "size", 2)
    nx, nz = _counts(subdivisions, "subdivisions", 2, minimum=1)
    z = np.linspace(-sz / 2.0, sz / 2.0, nz + 1)
    x = np.linspace(-sx / 2.0, sx / 2.0, nx + 1)
    positions, faces = _grid(np.zeros(3), _Z, _X, z, x)  # z x x = +y
    return Mesh(positions, faces, albedo=albedo, name=name)


def box(
    size: float | ArrayLike = 1.0,
    subdivisions: int = 1,
    *,
    albedo: ArrayLike = DEFAULT_ALBEDO,
    name: str = "box",
) -> Mesh:
    """An axis-aligned box of edge lengths ``size`` (one number or 3), flat-shaded.

    Each face is a grid of ``subdivisions``² cells: 12 triangles when ``subdivisions = 1``.

    Parameters
    ----------
    size : float or array_like, optional
        Edge length in metres, or ``(sx, sy, sz)``.
    subdivisions : int, optional
        Cells along each edge of each face.
    albedo, name : optional
        As in :func:`plane`.

    Returns
    -------
    Mesh
        Centred on the origin, outward-facing.

    Examples
    --------
    >>> m = box((2.0, 1.0, 1.0))
    >>> len(m.faces), m.positions.min(axis=0).tolist(), m.positions.max(axis=0).tolist()
    (12, [-1.0, -0.5, -0.5], [1.0, 0.5, 0.5])
    """
    half = _sizes(size, "size", 3) / 2.0
    n = _count(subdivisions, "subdivisions", 1)
    coords = [np.linspace(-h, h, n + 1) for h in half]
    positions, faces = _box_surface(coords)
    return Mesh(positions, faces, albedo=albedo, name=name)


def rounded_box(
    size: float | ArrayLike = 1.0,
    radius: float = 0.1,
    segments: int = 3,
    *,
    albedo: ArrayLike = DEFAULT_ALBEDO,
    name: str = "rounded_box",
) -> Mesh:
    """A box with edges and corners rounded to ``radius``, smooth-shaded.

    Built from a box grid whose vertices are pulled onto the rounded shape: with ``q`` the
    closest point of the inner box (shrunk by ``radius``), a vertex ``p`` moves to
    ``q + radius * (p - q) / |p - q|``, and that unit vector is its normal. ``segments`` cells
    span each rounded edge.

    Parameters
    ----------
    size : float or array_like, optional
        Edge length in metres, or ``(sx, sy, sz)``.
    radius : float, optional
        Rounding radius in metres, at most half the smallest edge.
    segments : int, optional
        Cells across each rounded edge, 1 to 64.
    albedo, name : optional
        As in :func:`plane`.

    Returns
    -------
    Mesh
        Smooth-shaded (unit vertex normals).

    Examples
    --------
    The rounded box keeps the box's extent, and its normals are unit vectors:

    >>> m = rounded_box(1.0, radius=0.1)
    >>> float(np.abs(m.positions).max()), bool(np.allclose(np.linalg.norm(m.normals, axis=1), 1))
    (0.5, True)
    """
    half = _sizes(size, "size", 3) / 2.0
    r = validation.positive(radius, "radius")
    if r > half.min():
        raise ValueError(f"radius must be at most half the smallest size {half.min()}, got {r}")
    k = _count(segments, "segments", 1, maximum=64)
    theta = np.linspace(np.pi / 4.0, 0.0, k + 1)  # equal angles along each rounded edge
    edge = r * (1.0 - np.tan(theta))  # 0 at the box side, r where the flat part starts
    coords = [np.unique(np.concatenate([-h + edge, h - edge])) for h in half]
    p, faces = _box_surface(coords)
    inner = half - r
    q = np.clip(p, -inner, inner)
    normals = (p - q) / np.linalg.norm(p - q, axis=1, keepdims=True)
    return Mesh(q + r * normals, faces, albedo=albedo, normals=normals, name=name)


def sphere(
    radius: float = 1.0,
    subdivisions: int = 3,
    *,
    albedo: ArrayLike = DEFAULT_ALBEDO,
    name: str = "sphere",
) -> Mesh:
    """An icosphere: an icosahedron subdivided ``subdivisions`` times (20·4^s triangles).

    Parameters
    ----------
    radius : float, optional
        Radius in metres.
    subdivisions : int, optional
        Subdivision steps s, 0 to 7.
    albedo, name : optional
        As in :func:`plane`.

    Returns
    -------
    Mesh
        Vertices on the sphere, smooth-shaded with radial normals.

    Examples
    --------
    >>> m = sphere(2.0, subdivisions=1)
    >>> len(m.faces), bool(np.allclose(np.linalg.norm(m.positions, axis=1), 2.0))
    (80, True)
    """
    r = validation.positive(radius, "radius")
    s = _count(subdivisions, "subdivisions", 0, maximum=7)
    import trimesh  # imported when first used: `import softrice` stays quick

    ico = trimesh.creation.icosphere(subdivisions=s, radius=1.0)
    normals = np.asarray(ico.vertices, dtype=np.float64)
    normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    return Mesh(r * normals, ico.faces, albedo=albedo, normals=normals, name=name)


def _revolve(profile: np.ndarray, segments: int, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    """Revolve a polyline of ``(r, y)`` points about the y axis; points with r = 0 are poles.

    Vertex ``(r cos a, y, r sin a)``; the profile running counter-clockwise in the (r, y)
    half-plane (out along the bottom, up the outside, in along the top) faces outward.
    """
    angles = 2.0 * np.pi * np.arange(segments) / segments
    cos, sin = np.cos(angles), np.sin(angles)
    positions, rings = [], []
    count = 0
    for r, y in profile:
        if r == 0.0:
            positions.append([[0.0, y, 0.0]])
            rings.append(np.full(segments, count))
            count += 1
        else:
            positions.append(np.stack([r * cos, np.full(segments, y), r * sin], axis=1))
            rings.append(np.arange(count, count + segments))
            count += segments
    pairs = list(zip(range(len(rings) - 1), range(1, len(rings)), strict=True))
    if closed:
        pairs.append((len(rings) - 1, 0))
    faces = []
    for i, j in pairs:
        a, c = rings[i], rings[j]
        b, d = np.roll(a, -1), np.roll(c, -1)
        if profile[i, 0] > 0.0:
            faces.append(np.stack([a, c, b], axis=1))
        if profile[j, 0] > 0.0:
            faces.append(np.stack([b, c, d], axis=1))
    faces_arr = np.concatenate(faces) if faces else np.zeros((0, 3), dtype=np.int64)
    return np.concatenate(positions), faces_arr


def _profile_normals(profile: np.ndarray, closed: bool) -> np.ndarray:
    """Unit (r, y) normals at the profile points: the mean of the adjacent segments' normals.

    A segment ``(dr, dy)`` of a counter-clockwise profile has the outward normal ``(dy, -dr)``.
    On the axis (r = 0) the normal is along y, as symmetry demands.
    """
    ends = np.roll(profile, -1, axis=0) if closed else profile[1:]
    d = ends - profile[: len(ends)]
    seg = np.stack([d[:, 1], -d[:, 0]], axis=1)
    seg /= np.linalg.norm(seg, axis=1, keepdims=True)
    before = np.roll(seg, 1, axis=0) if closed else np.vstack([seg[:1], seg])
    after = seg if closed else np.vstack([seg, seg[-1:]])
    n = before + after
    on_axis = profile[:, 0] == 0.0
    n[on_axis] = np.stack([np.zeros(on_axis.sum()), np.sign(n[on_axis, 1])], axis=1)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def _revolve_normals(profile: np.ndarray, segments: int, closed: bool) -> np.ndarray:
    """Vertex normals of ``_revolve``: profile normals turned about the y axis (same order)."""
    angles = 2.0 * np.pi * np.arange(segments) / segments
    cos, sin = np.cos(angles), np.sin(angles)
    out = []
    for (r, _), (nr, ny) in zip(profile, _profile_normals(profile, closed), strict=True):
        if r == 0.0:
            out.append([[0.0, ny, 0.0]])
        else:
            out.append(np.stack([nr * cos, np.full(segments, ny), nr * sin], axis=1))
    return np.concatenate(out)


def lathe(
    profile: ArrayLike,
    segments: int = 32,
    *,
    closed: bool = False,
    albedo: ArrayLike = DEFAULT_ALBEDO,
    name: str = "lathe",
) -> Mesh:
    """The surface of revolution of ``profile`` (K, 2) ``(r, y)`` points about the y axis.

    List the profile counter-clockwise in the (r, y) half-plane (r to the right, y up): out
    along the bottom, up the outside, back in along the top; the surface then faces outward.
    A point with r = 0 closes the surface at the axis. Repeat a point to make a hard edge
    there (the shading normals do not blend across it). ``closed`` joins the last point to
    the first (a torus is a revolved circle). A vertex normal is the mean of the normals of
    the two profile segments meeting there, turned about the axis, so it does not depend on
    how the quads are split into triangles.

    Parameters
    ----------
    profile : array_like
        (K, 2) points ``(r, y)`` in metres, ``r >= 0``, at least 2.
    segments : int, optional
        Steps around the axis, ``>= 3``.
    closed : bool, optional
        Join the last profile point to the first.
    albedo, name : optional
        As in :func:`plane`.

    Returns
    -------
    Mesh
        Smooth-shaded, outward-facing.

    Examples
    --------
    A vertical segment at r = 1 makes an open tube of 8 quads; its normals point outward:

    >>> m = lathe([(1.0, 0.0), (1.0, 1.0)], segments=8)
    >>> len(m.positions), len(m.faces), (m.normals[0] + 0.0).round(12).tolist()
    (16, 16, [1.0, 0.0, 0.0])
    """
    p = np.asarray(profile, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 2:
        raise ValueError(f"profile must be an array of at least 2 (r, y) points, got {p.shape}")
    if not np.all(np.isfinite(p)) or np.any(p[:, 0] < 0.0):
        raise ValueError("profile must be finite with radii r >= 0")
    n = _count(segments, "segments", 3)
    crease = np.flatnonzero(np.all(p[1:] == p[:-1], axis=1)) + 1
    pieces = [q for q in np.split(p, crease) if len(q) >= 2]
    if closed and len(pieces) != 1:
        raise ValueError("a closed profile cannot have repeated points (hard edges)")
    parts = []
    for q in pieces:
        positions, faces = _revolve(q, n, closed)
        parts.append((positions, faces, _revolve_normals(q, n, closed)))
    offsets = np.cumsum([0] + [len(pos) for pos, _, _ in parts[:-1]])
    positions = np.concatenate([pos for pos, _, _ in parts])
    faces = np.concatenate([f + o for (_, f, _), o in zip(parts, offsets, strict=True)])
    normals = np.concatenate([nrm for _, _, nrm in parts])
    return Mesh(positions, faces, albedo=albedo, normals=normals, name=name)


def cylinder(
    radius: float = 0.5,
    height: float = 1.0,
    segments: int = 32,
    caps: bool = True,
    *,
    albedo: ArrayLike = DEFAULT_ALBEDO,
    name: str = "cylinder",
) -> Mesh:
    """A cylinder about the y axis from y = -height/2 to +height/2; smooth side, flat caps.

    ``caps=False`` leaves an open tube (``2 * segments`` triangles, else ``4 * segments``).

    Parameters
    ----------
    radius, height : float, optional
        In metres.
    segments : int, optional
        Steps around the axis, ``>= 3``.
    caps : bool, optional
        Close both ends with flat discs.
    albedo, name : optional
        As in :func:`plane`.

    Returns
    -------
    Mesh
        A :func:`lathe` of the profile.

    Examples
    --------
    >>> len(cylinder(segments=16).faces), len(cylinder(segments=16, caps=False).faces)
    (64, 32)
    """
    r, h = validation.positive(radius, "radius"), validation.positive(height, "height") / 2.0
    validation.boolean(caps, "caps")
    side = [(r, -h), (r, h)]
    profile = [(0.0, -h), (r, -h), *side, (r, h), (0.0, h)] if caps else side
    return lathe(profile, segments, albedo=albedo, name=name)


def torus(
    major_radius: float = 1.0,
    minor_radius: float = 0.25,
    major_segments: int = 48,
    minor_segments: int = 16,
    *,
    albedo: ArrayLike = DEFAULT_ALBEDO,
    name: str = "torus",
) -> Mesh:
    """A ring about the y axis: a circle of ``minor_radius`` revolved at ``major_radius``.

    Parameters
    ----------
    major_radius : float, optional
        Distance of the tube's centre from the axis, metres.
    minor_radius : float, optional
        Radius of the tube, metres, ``< major_radius``.
    major_segments, minor_segments : int, optional
        Steps around the axis and around the tube, ``>= 3``.
    albedo, name : optional
        As in :func:`plane`.

    Returns
    -------
    Mesh
        A closed :func:`lathe` of the circle.

    Examples
    --------
    The points lie between ``1 - 0.25`` and ``1 + 0.25`` from the axis:

    >>> m = torus(1.0, 0.25, major_segments=8, minor_segments=4)
    >>> r = np.hypot(m.positions[:, 0], m.positions[:, 2])
    >>> len(m.faces), round(float(r.min()), 12), round(float(r.max()), 12)
    (64, 0.75, 1.25)
    """
    big, small = (
        validation.positive(major_radius, "major_radius"),
        validation.positive(minor_radius, "minor_radius"),
    )
    if small >= big:
        raise ValueError(f"minor_radius must be < major_radius, got {small} >= {big}")
    m = _count(minor_segments, "minor_segments", 3)
    v = 2.0 * np.pi * np.arange(m) / m
    circle = np.stack([big + small * np.cos(v), small * np.sin(v)], axis=1)
    return lathe(circle, major_segments, closed=True, albedo=albedo, name=name)


PRIMITIVES: dict[str, Callable[..., Mesh]] = {
    "plane": plane,
    "box": box,
    "rounded_box": rounded_box,
    "sphere": sphere,
    "cylinder": cylinder,
    "torus": torus,
    "lathe": lathe,
}
"""The primitives a TOML scene file can name with ``primitive = "..."``."""
