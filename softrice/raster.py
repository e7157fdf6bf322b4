"""The triangle rasterizer: clip space in, visibility buffer out.

softrice draws every buffer of its pipeline (camera view, shadow maps) with this one
rasterizer. It follows what GPUs do, so a learner can read each step:

1. **Clipping** (homogeneous, Sutherland-Hodgman). Every triangle is classified by outcodes
   against the near plane ``z >= -w``, the far plane ``z <= w``, a *guard band*
   ``|x|, |y| <= G w`` (a few thousand viewports wide, so that fixed-point coordinates never
   overflow) and ``w > 0``. Triangles entirely outside one plane are dropped; triangles
   crossing a plane are clipped and fan-triangulated. The intersection on an edge is always
   computed from its inside vertex, so two triangles sharing an edge get bit-identical new
   vertices and the mesh stays watertight.
2. **Projection and snapping.** Perspective divide, viewport mapping
   ``x = (x_ndc + 1)/2 W``, ``y = (1 - y_ndc)/2 H`` (row 0 at the top), window depth
   ``d = (z_ndc + 1)/2``; x and y are snapped to 8 sub-pixel bits (1/256 pixel).
3. **Edge functions** in int64: ``E_ab(p) = (b_x - a_x)(p_y - a_y) - (b_y - a_y)(p_x - a_x)``,
   exact for snapped coordinates. A sample is inside when all three are >= 0, with the
   **top-left rule** breaking ties on an edge: a sample exactly on an edge is drawn only for
   top edges (horizontal, the triangle below them) and left edges. Two triangles sharing an
   edge therefore never both draw, and never both miss, a sample on it. Zero-area triangles
   draw nothing. Front faces are counter-clockwise in NDC (OpenGL).
4. **Depth**: window depth interpolated *linearly in screen space* (as GPUs do; ``z_ndc`` is
   affine in screen space), test less-than against a buffer cleared to 1.0.
5. **Binning**: the screen is cut into tiles of ``TILE`` x ``TILE`` pixels; triangles are
   listed per tile in submission order and tiles are rasterized in parallel, each thread
   taking the next run of tiles from a shared counter (``softrice/parallel.py``'s guided
   schedule: a share of what is left, down to single tiles, so a thread slowed by another
   program takes fewer). Every tile owns its pixels, so there is no race on the
   depth buffer and the result is bit-identical for any thread count (ties go to the earlier
   triangle, as on a GPU). Within a tile a triangle is drawn row by row, each row's span of
   covered samples walked exactly from the row above (each edge's bound ``floor(E / |a|)``
   and its remainder, as a DDA walks a line) and depth-tested in groups of ``LANES``
   columns; a box of at most ``NARROW`` columns as one such group per row whose lanes
   test the edge functions themselves; column by column when it is much taller than wide
   (a sliver seen edge-on).
6. **Resolve** (the visibility buffer): per sample the id of the nearest triangle; per pixel
   the perspective-correct barycentrics ``b_k = (l_k / w_k) / sum_j (l_j / w_j)`` of the
   original triangle, where ``l_k`` are the screen-space barycentrics. A row of tiles is
   resolved as soon as its last tile is drawn, by the thread that drew it (each row counts
   its drawn tiles, ``parallel.arrive``): no thread waits, and the resolve needs no
   parallel call of its own, whose second thread another program on the other core can
   keep from waking.

Every parallel stage (projection, classification, setup, binning, tiles with the resolve) is
a serial kernel that claims blocks of its work (vertices, triangles, tiles) until none is
left, run on all threads by ``parallel.run``; on entry it borrows its arrays
(``parallel.borrow``), so that the views its inner loops take update no reference counts.
The resolve's function, which the tiles' kernel calls, borrows them again: without, it sees
arrays of unknown count, and the resolve was 1.2x slower (``benchmarks/RESULTS.md``, "Issue
15, sixth pass").
The gathers of per-vertex and per-triangle data index with unsigned integers
(``np.uint64``), which Numba indexes without its test for a negative index.

MSAA uses the standard Direct3D sample positions for 2, 4 and 8 samples (in 1/16 pixel from
the pixel centre); depth and triangle id are kept per sample.

References: Pineda, "A Parallel Algorithm for Polygon Rasterization", SIGGRAPH 1988 (edge
functions); the Direct3D 11 rasterization rules (top-left rule, fixed-point snapping);
Sutherland and Hodgman 1974 (clipping); Blinn and Newell 1978 (homogeneous clipping);
Bresenham, "Algorithm for computer control of a digital plotter", IBM Systems Journal 1965
(the integer walk with a remainder that steps each edge's bound from row to row).
Lesson 01 (``lessons/01_triangles.py``) shows each step; lesson 02 turns the visibility
buffer into a G-buffer.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numba
import numpy as np
from numba import njit

from softrice import parallel, validation
from softrice.parallel import arrive, borrow, claim, guided

SUBPIXEL_BITS = 8
SUBPIXEL = 1 << SUBPIXEL_BITS  # fixed-point units per pixel
HALF_PIXEL = SUBPIXEL // 2
TILE_BITS = 6
TILE = 1 << TILE_BITS  # tile edge in pixels
LINE = 64  # bytes in a cache line
BIN_CHUNKS = 16  # triangle chunks binned in parallel (any number gives the same lists)
BLOCK = 4096  # the fewest vertices or triangles a thread claims at a time (parallel.guided)
# Fewer vertices or triangles than this are set up on the calling thread alone (see _run)
PARALLEL_ITEMS = 8 * BLOCK
LANES = 16  # columns of a wide row drawn at a time (_draw_lanes)
NARROW = 16  # boxes of at most this many columns: each row one group of lanes
TALL = 6  # boxes with this many rows or more, over twice their columns, drawn in columns
MAX_DIMENSION = 32768
# Window coordinates stay within +-WINDOW_LIMIT pixels after guard-band clipping, so that
# fixed-point values are < 2**29 and edge functions (products of differences) < 2**61.
WINDOW_LIMIT = 1 << 21

# Direct3D standard sample positions, in 1/16 pixel from the pixel centre, y down.
SAMPLE_POSITIONS = {
    1: ((0, 0),),
    2: ((4, 4), (-4, -4)),
    4: ((-2, -6), (6, -2), (-6, 2), (2, 6)),
    8: ((1, -3), (-1, 3), (5, 1), (-3, -5), (-5, 5), (-7, -1), (3, 7), (7, -7)),
}
CULL_MODES = ("none", "back", "front")

# Outcode bits: which clip plane a vertex violates.
_NEAR, _FAR, _LEFT, _RIGHT, _BOTTOM, _TOP, _WPOS = 1, 2, 4, 8, 16, 32, 64
_N_PLANES = 7
_W_MIN = 1e-200  # the w > 0 plane: keeps the perspective divide finite
_MAX_POLY = 3 + _N_PLANES  # a triangle clipped by k planes has at most 3 + k vertices


@dataclass
class RasterResult:
    """The visibility buffer of one draw.

    ``depth`` (H, W) float32 window depth, 1.0 where empty; ``triangle`` (H, W) int32 index of
    the triangle in ``faces``, -1 where empty (both (S, H, W) with ``samples = S > 1``);
    ``bary`` (H, W, 3) float32 perspective-correct barycentrics of that triangle at sample 0,
    NaN where empty (None with ``bary=False``). ``timings`` holds seconds per stage and
    ``stats`` counts of triangles (input, clipped, drawn sub-triangles, tile entries).

    Attributes
    ----------
    depth : numpy.ndarray
        (H, W) or (S, H, W) float32 window depth in [0, 1], 1.0 where empty.
    triangle : numpy.ndarray or None
        (H, W) or (S, H, W) int32 face index, -1 where empty (None with ``ids=False``).
    bary : numpy.ndarray or None
        (H, W, 3) float32 perspective-correct barycentrics at sample 0.
    samples : int
        MSAA samples per pixel.
    timings : dict of str to float
        Seconds of the stages ``setup`` and ``raster``; ``raster`` includes the resolve
        (ids and barycentrics, done row by row of tiles as they are drawn), and
        ``resolve`` is 0.0, kept for code that reads it.
    stats : dict of str to int
        Triangle counts of the stages.

    Examples
    --------
    >>> r = rasterize(np.array([[-1, -1, 0, 1], [3, -1, 0, 1], [-1, 3, 0, 1]], float),
    ...               np.array([[0, 1, 2]]), 2, 2)
    >>> r.samples, r.triangle.tolist(), sorted(r.timings)
    (1, [[0, 0], [0, 0]], ['raster', 'resolve', 'setup'])
    """

    depth: np.ndarray
    triangle: np.ndarray
    bary: np.ndarray | None
    samples: int
    timings: dict[str, float] = field(default_factory=dict)
    stats: dict[str, int] = field(default_factory=dict)


# --------------------------------------------------------------------------------------
# Validation (the public boundary)
# --------------------------------------------------------------------------------------


def validate_size(width: object, height: object, samples: object) -> tuple[int, int, int]:
    """Checked (width, height, samples) of a render target; ValueError names the problem.

    Parameters
    ----------
    width, height : int
        Size in pixels, 1 to ``MAX_DIMENSION``.
    samples : int
        MSAA samples per pixel, one of 1, 2, 4, 8.

    Returns
    -------
    tuple of int
        ``(width, height, samples)`` as Python ints.

    Raises
    ------
    ValueError
        For a size or sample count out of range, or a target needing more than half of the
        machine's memory.

    Examples
    --------
    >>> validate_size(640, 480, 4)
    (640, 480, 4)
    """
    w = validation.integer(width, "width", 1, MAX_DIMENSION)
    h = validation.integer(height, "height", 1, MAX_DIMENSION)
    s = int(validation.choice(samples, "samples", SAMPLE_POSITIONS))
    _check_memory(w, h, s)
    return w, h, s


def _physical_memory() -> int:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 8 << 30


def _check_memory(width: int, height: int, samples: int) -> None:
    # depth + sub-triangle id + triangle id per sample, barycentrics per pixel
    need = width * height * (samples * 12 + 12)
    have = _physical_memory()
    if need > have // 2:
        raise ValueError(
            f"a {width}x{height} target with {samples} sample(s) needs about "
            f"{need / 2**30:.1f} GiB, more than half of this machine's {have / 2**30:.1f} GiB; "
            "choose a smaller width, height or samples"
        )


def _validate_geometry(clip: object, faces: object) -> tuple[np.ndarray, np.ndarray]:
    c = np.asarray(clip)
    if c.dtype.kind not in "fiu" or c.ndim != 2 or c.shape[1] != 4:
        raise ValueError(
            f"clip must be an (N, 4) array of real clip-space positions, got shape {c.shape} "
            f"and dtype {c.dtype}"
        )
    # read-only inputs are copied: the kernels take writable arrays, one signature each
    c = np.require(c, np.float64, ["C_CONTIGUOUS", "WRITEABLE"])
    f = np.require(faces, None, ["C_CONTIGUOUS", "WRITEABLE"])
    kernel = f.dtype in (np.int32, np.int64) and f.ndim == 2 and f.shape[1] == 3
    if kernel:  # one pass over both (converting int64 faces): the usual case
        f32 = f if f.dtype == np.int32 else np.empty(f.shape, np.int32)
        finite, lo, hi = _geometry_range(c.reshape(-1), f.reshape(-1), f32.reshape(-1))
    else:
        finite = bool(np.all(np.isfinite(c)))
    if not finite:  # checked first, as its message names the row
        bad = int(np.flatnonzero(~np.all(np.isfinite(c), axis=1))[0])
        raise ValueError(f"clip must be finite: row {bad} is {c[bad].tolist()} (NaN or Inf)")
    if f.dtype.kind not in "iu" or f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(
            f"faces must be an (M, 3) array of integer vertex indices, got shape {f.shape} "
            f"and dtype {f.dtype}"
        )
    if not kernel:
        f32 = None
        lo, hi = (int(f.min()), int(f.max())) if f.size else (0, 0)
    if f.size and (lo < 0 or hi >= len(c)):
        raise ValueError(
            f"faces must index the {len(c)} rows of clip (0..{len(c) - 1}), "
            f"got indices from {lo} to {hi}"
        )
    if len(c) >= 2**31 - 1 or len(f) >= 2**31 // 8:
        raise ValueError("clip and faces must have fewer than 2**31 rows and 2**28 faces")
    return c, f32 if f32 is not None else f.astype(np.int32)


@njit(cache=True, nogil=True)
def _geometry_range(clip, faces, out):
    """Whether every clip coordinate is finite, and the smallest and largest face index
    (0, 0 for none); the indices are also copied into ``out`` unless it is ``faces``. One
    pass over each array (three NumPy reductions and a conversion read the faces four
    times)."""
    finite = True
    for i in range(clip.size):
        finite &= np.isfinite(clip[i])
    lo = faces[0] if faces.size else 0
    hi = lo
    copy = out.ctypes.data != faces.ctypes.data
    for i in range(faces.size):
        v = faces[i]
        lo, hi = min(lo, v), max(hi, v)
        if copy:
            out[i] = v
    return finite, lo, hi


# --------------------------------------------------------------------------------------
# Stage 1 and 2: outcodes, projection, clipping
# --------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _plane_distance(x, y, z, w, plane, gx, gy):
    # Signed distance to clip plane `plane`; >= 0 is inside.
    if plane == 0:
        return w + z
    if plane == 1:
        return w - z
    if plane == 2:
        return gx * w + x
    if plane == 3:
        return gx * w - x
    if plane == 4:
        return gy * w + y
    if plane == 5:
        return gy * w - y
    return w - _W_MIN


@njit(cache=True, inline="always")
def _outcode(x, y, z, w, gx, gy):
    code = 0
    for plane in range(_N_PLANES):
        if _plane_distance(x, y, z, w, plane, gx, gy) < 0.0:
            code |= 1 << plane
    return code


@njit(cache=True, inline="always")
def _project(x, y, z, w, width, height):
    """Window position snapped to fixed point, window depth and 1/w of one clip vertex."""
    q = 1.0 / w
    xw = (x * q + 1.0) * 0.5 * width
    yw = (1.0 - y * q) * 0.5 * height
    fx = np.int64(np.floor(xw * SUBPIXEL + 0.5))
    fy = np.int64(np.floor(yw * SUBPIXEL + 0.5))
    d = min(max((z * q + 1.0) * 0.5, 0.0), 1.0)
    return fx, fy, d, q


@njit(cache=True, nogil=True)
def _project_vertices(queue, clip, width, height, gx, gy, fx, fy, fz, fq, code):
    """Outcode of every vertex and, inside every plane, its window position, depth and
    1/w; blocks of vertices (guided, at least ``BLOCK``) claimed from ``queue`` (run by
    :func:`parallel.run`)."""
    clip, fx, fy, fz, fq = borrow(clip), borrow(fx), borrow(fy), borrow(fz), borrow(fq)
    code = borrow(code)
    n = clip.shape[0]
    while True:
        lo, hi = guided(queue, n, BLOCK)
        if lo >= n:
            return
        for k in range(lo, hi):
            i = np.uint64(k)  # unsigned indices: no wrap-around test per access
            x, y, z, w = clip[i, 0], clip[i, 1], clip[i, 2], clip[i, 3]
            c = _outcode(x, y, z, w, gx, gy)
            code[i] = c
            if c == 0:
                fx[i], fy[i], fz[i], fq[i] = _project(x, y, z, w, width, height)


@njit(cache=True, nogil=True)
def _classify(queue, faces, code, status):
    """Status of every triangle from its corners' outcodes: 0 outside one plane (dropped),
    1 inside every plane, 2 needs clipping; blocks (guided, at least ``BLOCK``) claimed
    from ``queue``."""
    faces, code, status = borrow(faces), borrow(code), borrow(status)
    m = faces.shape[0]
    while True:
        lo, hi = guided(queue, m, BLOCK)
        if lo >= m:
            return
        for k in range(lo, hi):
            t = np.uint64(k)  # unsigned indices: no wrap-around test per access
            i0, i1, i2 = np.uint64(faces[t, 0]), np.uint64(faces[t, 1]), np.uint64(faces[t, 2])
            c0, c1, c2 = code[i0], code[i1], code[i2]
            if c0 & c1 & c2:
                status[t] = 0
            elif c0 | c1 | c2:
                status[t] = 2
            else:
                status[t] = 1


@njit(cache=True)
def _clip_polygon(poly, n, scratch, planes, gx, gy):
    """Sutherland-Hodgman: clip polygon rows (x, y, z, w, b0, b1, b2) against `planes`."""
    in_scratch = False  # which buffer holds the current polygon
    for plane in range(_N_PLANES):
        if not (planes >> plane) & 1 or n == 0:
            continue
        src, dst = (scratch, poly) if in_scratch else (poly, scratch)
        m = 0
        for i in range(n):
            j = (i + 1) % n
            di = _plane_distance(src[i, 0], src[i, 1], src[i, 2], src[i, 3], plane, gx, gy)
            dj = _plane_distance(src[j, 0], src[j, 1], src[j, 2], src[j, 3], plane, gx, gy)
            if di >= 0.0:
                for k in range(7):  # element loops: a slice copy compiles a shape check
                    dst[m, k] = src[i, k]
                m += 1
            if (di >= 0.0) != (dj >= 0.0):
                # from the inside vertex, so that both users of an edge get the same point
                a, b, da, db = (i, j, di, dj) if di >= 0.0 else (j, i, dj, di)
                t = da / (da - db)
                for k in range(7):
                    dst[m, k] = src[a, k] + t * (src[b, k] - src[a, k])
                m += 1
        in_scratch = not in_scratch
        n = m
    if in_scratch:
        for i in range(n):
            for k in range(7):
                poly[i, k] = scratch[i, k]
    return n


def _clip_triangles(clip, faces, code, status, width, height, gx, gy):
    """Clip every triangle with status 2; returns new vertices and fan sub-triangles:
    window positions, depths, 1/w and barycentrics (in the original triangle) of the new
    vertices, the fans' corners, the original triangle of each, the fan size of each input
    triangle and the index of its first fan triangle (set only where status is 2). The
    buffers are allocated here, so the kernel compiles no allocator."""
    todo = np.flatnonzero(status == 2)
    if todo.size == 0:  # the usual case: nothing to clip, no kernel call
        # (both are read only where status is 2)
        nsub, first = np.empty(len(faces), np.int32), np.empty(len(faces), np.int64)
        none_i, none_f = np.zeros(0, np.int64), np.zeros(0, np.float64)
        tri = np.zeros((0, 3), np.int32)
        return none_i, none_i, none_f, none_f, np.zeros((0, 3)), tri, tri[:, 0], nsub, first
    cap_v, cap_t = todo.size * _MAX_POLY, todo.size * (_MAX_POLY - 2)
    vx, vy = np.empty(cap_v, np.int64), np.empty(cap_v, np.int64)
    vz, vq = np.empty(cap_v, np.float64), np.empty(cap_v, np.float64)
    vb = np.empty((cap_v, 3), np.float64)
    tri_v, tri_orig = np.empty((cap_t, 3), np.int32), np.empty(cap_t, np.int32)
    nsub = np.zeros(len(faces), np.int32)
    polygons = np.zeros((2, _MAX_POLY, 7), np.float64)  # the polygon and a scratch buffer
    nv, nt = _clip_fans(clip, faces, code, todo, width, height, gx, gy, polygons, vx, vy, vz,
                        vq, vb, tri_v, tri_orig, nsub)  # fmt: skip
    first = np.empty(len(faces), np.int64)  # the other entries are never read
    first[todo] = np.cumsum(nsub[todo]) - nsub[todo]
    return vx[:nv], vy[:nv], vz[:nv], vq[:nv], vb[:nv], tri_v[:nt], tri_orig[:nt], nsub, first


@njit(cache=True)
def _clip_fans(
    clip, faces, code, todo, width, height, gx, gy, polygons, vx, vy, vz, vq, vb, tri_v,
    tri_orig, nsub,
):  # fmt: skip
    """The kernel of :func:`_clip_triangles`: clips triangles ``todo`` in order, fills the
    buffers and returns the numbers of new vertices and fan triangles."""
    poly, scratch = polygons[0], polygons[1]
    nv = 0
    nt = 0
    for t in todo:
        # element loops: a slice copy from an array compiles Numba's shape-error message
        for k in range(3):
            for c in range(4):
                poly[k, c] = clip[faces[t, k], c]
            for c in range(3):
                poly[k, 4 + c] = 1.0 if c == k else 0.0
        planes = code[faces[t, 0]] | code[faces[t, 1]] | code[faces[t, 2]]
        n = _clip_polygon(poly, np.int64(3), scratch, np.int64(planes), gx, gy)  # one signature
        if n < 3:
            continue
        first = nv
        for k in range(n):
            vx[nv], vy[nv], vz[nv], vq[nv] = _project(
                poly[k, 0], poly[k, 1], poly[k, 2], poly[k, 3], width, height
            )
            for c in range(3):
                vb[nv, c] = poly[k, 4 + c]
            nv += 1
        for k in range(1, n - 1):
            tri_v[nt, 0], tri_v[nt, 1], tri_v[nt, 2] = first, first + k, first + k + 1
            tri_orig[nt] = t
            nt += 1
        nsub[t] = n - 2
    return nv, nt


@njit(cache=True, inline="always")
def _corners(s, faces, clip_v):
    """Vertex ids of triangle s: an input face (s < M) or a clipped fan triangle (s >= M)."""
    m = faces.shape[0]
    if s < m:
        return faces[s, 0], faces[s, 1], faces[s, 2]
    return clip_v[s - m, 0], clip_v[s - m, 1], clip_v[s - m, 2]


# --------------------------------------------------------------------------------------
# Stage 3 to 5: triangle setup, binning, tiled rasterization
# --------------------------------------------------------------------------------------


@njit(cache=True, nogil=True)
def _setup(queue, faces, clip_v, status, fx, fy, fz, cull, max_offset, width, height, bbox,
           tri_xy, tri_z):  # fmt: skip
    """Pixel bounding box per triangle; bbox[s, 0] = -1 marks dropped, culled or empty ones.

    cull: 0 none, 1 back, 2 front. Front faces are CCW in NDC, i.e. negative area with
    y pointing down in window space. Each drawn triangle's corners are also copied, in
    clockwise order on screen, into ``tri_xy[s]`` (x0, y0, x1, y1, x2, y2 in fixed point)
    and ``tri_z[s]`` (window depths): the tiles then read one row per triangle, in order,
    instead of gathering its vertices from all over the vertex arrays. Blocks of triangles
    (guided, at least ``BLOCK``) are claimed from ``queue``.
    """
    faces, clip_v, status, fx = borrow(faces), borrow(clip_v), borrow(status), borrow(fx)
    fy, fz = borrow(fy), borrow(fz)
    bbox, tri_xy, tri_z = borrow(bbox), borrow(tri_xy), borrow(tri_z)
    m = faces.shape[0]
    n = m + clip_v.shape[0]
    while True:
        lo, hi = guided(queue, n, BLOCK)
        if lo >= n:
            return
        for t in range(lo, hi):
            s = np.uint64(t)  # unsigned indices: no wrap-around test per access
            if t < m and status[s] != 1:  # outside, or replaced by its clipped fan
                bbox[s, 0] = -1
                continue
            i0, i1, i2 = _corners(t, faces, clip_v)
            i0, i1, i2 = np.uint64(i0), np.uint64(i1), np.uint64(i2)
            x0, y0, x1, y1, x2, y2 = fx[i0], fy[i0], fx[i1], fy[i1], fx[i2], fy[i2]
            area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
            if area == 0 or (cull == 1 and area > 0) or (cull == 2 and area < 0):
                bbox[s, 0] = -1
                continue
            # pixel j's samples lie at x = 256 j + 128 + offset, |offset| <= max_offset
            c0 = (min(x0, x1, x2) - HALF_PIXEL - max_offset + SUBPIXEL - 1) >> SUBPIXEL_BITS
            c1 = (max(x0, x1, x2) - HALF_PIXEL + max_offset) >> SUBPIXEL_BITS
            r0 = (min(y0, y1, y2) - HALF_PIXEL - max_offset + SUBPIXEL - 1) >> SUBPIXEL_BITS
            r1 = (max(y0, y1, y2) - HALF_PIXEL + max_offset) >> SUBPIXEL_BITS
            c0, r0 = max(c0, 0), max(r0, 0)
            c1, r1 = min(c1, width - 1), min(r1, height - 1)
            if c0 > c1 or r0 > r1:
                bbox[s, 0] = -1
                continue
            bbox[s, 0], bbox[s, 1], bbox[s, 2], bbox[s, 3] = c0, r0, c1, r1
            if area < 0:  # make the winding clockwise on screen, so that inside means E >= 0
                i1, i2 = i2, i1
            tri_xy[s, 0], tri_xy[s, 1], tri_xy[s, 2] = fx[i0], fy[i0], fx[i1]
            tri_xy[s, 3], tri_xy[s, 4], tri_xy[s, 5] = fy[i1], fx[i2], fy[i2]
            tri_z[s, 0], tri_z[s, 1], tri_z[s, 2] = fz[i0], fz[i1], fz[i2]


@njit(cache=True)
def _bin_chunk(t0, t1, bbox, status, clip_first, nsub, tiles_x, count, fill, items):
    """Count (fill.size == 0) or list the tiles each triangle t0 <= t < t1 overlaps.

    Input triangle t stands for itself, or (status 2) for its clipped fan
    M + clip_first[t] + k, so lists stay in submission order.
    """
    m = status.size
    counting = fill.size == 0
    for t in range(t0, t1):
        first, last = t, t + 1
        if status[t] != 1:
            if status[t] == 0:
                continue
            first, last = m + clip_first[t], m + clip_first[t] + nsub[t]
        for s in range(first, last):
            u = np.uint64(s)  # unsigned indices: no wrap-around test per access
            if bbox[u, 0] < 0:
                continue
            tx0, ty0 = bbox[u, 0] >> TILE_BITS, bbox[u, 1] >> TILE_BITS
            tx1, ty1 = bbox[u, 2] >> TILE_BITS, bbox[u, 3] >> TILE_BITS
            if counting:  # one loop per pass, without a test inside
                for ty in range(ty0, ty1 + 1):
                    for tx in range(tx0, tx1 + 1):
                        count[np.uint64(ty * tiles_x + tx)] += 1
                continue
            for ty in range(ty0, ty1 + 1):
                for tx in range(tx0, tx1 + 1):
                    tile = np.uint64(ty * tiles_x + tx)
                    items[np.uint64(fill[tile])] = s
                    fill[tile] += 1


@njit(cache=True, nogil=True)
def _bin_chunks(queue, bbox, status, clip_first, nsub, tiles_x, count, fill, items):
    """One pass of :func:`_bin` over its chunks of triangles, chunk c claimed from ``queue``
    as block c: counts per tile into ``count[c]`` (``fill.shape[1] == 0``), or the lists."""
    bbox, status, clip_first, nsub = borrow(bbox), borrow(status), borrow(clip_first), borrow(nsub)
    count, fill, items = borrow(count), borrow(fill), borrow(items)
    n_chunks = count.shape[0]
    size = (status.size + n_chunks - 1) // n_chunks
    while True:
        c = claim(queue)
        if c >= n_chunks:
            return
        t0, t1 = c * size, min(status.size, (c + 1) * size)
        _bin_chunk(t0, t1, bbox, status, clip_first, nsub, tiles_x, count[c], fill[c], items)


def _bin(bbox, status, clip_first, nsub, tiles_x, tiles_y, n_chunks):
    """Per-tile lists of triangle ids in submission order (a CSR layout: tile i's list is
    items[start[i]:start[i + 1]]). Chunks of triangles are binned in parallel; a tile's
    list holds chunk 0's entries first, then chunk 1's, ..., so the order is the same for
    any thread count."""
    count = np.zeros((n_chunks, tiles_x * tiles_y), np.int64)
    _run(_bin_chunks, len(bbox), bbox, status, clip_first, nsub, tiles_x, count, count[:, :0],
         np.zeros(0, np.int32))  # fmt: skip
    start = np.zeros(count.shape[1] + 1, np.int64)
    np.cumsum(count.sum(axis=0), out=start[1:])
    # chunk c's entries of a tile follow those of the chunks before it
    fill = start[:-1] + np.cumsum(count, axis=0) - count
    items = np.empty(start[-1], np.int32)
    _run(_bin_chunks, len(bbox), bbox, status, clip_first, nsub, tiles_x, count, fill, items)
    return start, items


@njit(cache=True, inline="always")
def _is_top_left(ax, ay, bx, by):
    # For a triangle with positive area (clockwise on screen, y down): a top edge runs
    # exactly horizontally to the right, a left edge runs upwards.
    dy = by - ay
    return dy < 0 or (dy == 0 and bx > ax)


@njit(cache=True, nogil=True)
def _raster_tiles(
    queue, start, items, tri_xy, tri_z, bbox, ox, oy, tiles_x, width, height, depth, sub_id,
    count, rows_done, faces, clip_v, clip_orig, fx, fy, fq, vb, triangle, bary,
):  # fmt: skip
    """Rasterize every tile's list into `depth`/`sub_id` (or, with count.size > 0, only
    count covering triangles per sample), tiles claimed from ``queue`` by a guided
    schedule (:func:`parallel.guided`: a share of the tiles left, row by row, down to single
    tiles), so that a thread slowed by another program takes fewer of them. Tiles own
    disjoint pixels: no races.

    With ``triangle`` (the ids of clipped triangles) or ``bary`` not empty, the visibility
    buffer is resolved as well (:func:`_resolve_rows`), each row of tiles by the thread that
    draws its last tile: ``rows_done`` counts the drawn tiles of each row
    (:func:`parallel.arrive`), which tells that thread it is the last and lets it see the
    other threads' pixels, so that no thread waits for another.
    """
    start, items, tri_xy, tri_z = borrow(start), borrow(items), borrow(tri_xy), borrow(tri_z)
    bbox, ox, oy, depth = borrow(bbox), borrow(ox), borrow(oy), borrow(depth)
    sub_id, count, rows_done = borrow(sub_id), borrow(count), borrow(rows_done)
    resolve = triangle.size > 0 or bary.size > 0
    n_tiles = start.size - 1
    while True:
        # guided: a share of the tiles left, row by row (contiguous tiles on one thread;
        # the targets are aligned to cache lines, see _aligned)
        first, last = guided(queue, n_tiles, 1)
        if first >= n_tiles:
            return
        for tile in range(first, last):
            _raster_tile(tile, start, items, tri_xy, tri_z, bbox, ox, oy, tiles_x, width,
                         height, depth, sub_id, count)  # fmt: skip
            if not resolve:
                continue
            r = tile // tiles_x
            if arrive(rows_done, r) == tiles_x - 1:  # the row's last tile: resolve the row
                _resolve_rows(r * TILE, min(r * TILE + TILE, height), sub_id, faces, clip_v,
                              clip_orig, fx, fy, fq, vb, ox[0], oy[0], triangle, bary)  # fmt: skip


@njit(cache=True)
def _raster_tile(
    tile, start, items, tri_xy, tri_z, bbox, ox, oy, tiles_x, width, height, depth, sub_id,
    count,
):  # fmt: skip
    """Rasterize the list of one tile.

    The tile first clears its own pixels (depth 1.0, id -1, count 0): the clear runs in
    parallel and leaves the tile in the cache. ``sub_id.size == 0`` skips the ids
    (depth-only rendering). Each triangle is drawn line by line where it crosses the tile:
    in rows (:func:`_raster_rows`), or in columns (:func:`_raster_columns`) where it is
    much taller than wide, so that a thin sliver costs few lines.
    """
    n_samples = ox.size
    tx0 = (tile % tiles_x) * TILE
    ty0 = (tile // tiles_x) * TILE
    tx1 = min(tx0 + TILE, width) - 1
    ty1 = min(ty0 + TILE, height) - 1
    for j in range(n_samples):
        for row in range(ty0, ty1 + 1):
            if count.size > 0:
                count[j, row, tx0 : tx1 + 1] = 0
                continue
            depth[j, row, tx0 : tx1 + 1] = 1.0
            if sub_id.size > 0:
                sub_id[j, row, tx0 : tx1 + 1] = -1
    for k in range(start[tile], start[tile + 1]):
        s = items[np.uint64(k)]
        u = np.uint64(s)  # unsigned indices: no wrap-around test per access
        # the corners, clockwise on screen (see _setup): inside means E >= 0
        x0, y0 = np.int64(tri_xy[u, 0]), np.int64(tri_xy[u, 1])
        x1, y1 = np.int64(tri_xy[u, 2]), np.int64(tri_xy[u, 3])
        x2, y2 = np.int64(tri_xy[u, 4]), np.int64(tri_xy[u, 5])
        z0, z1, z2 = tri_z[u, 0], tri_z[u, 1], tri_z[u, 2]
        area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
        # Edge k is opposite vertex k: E_k(p) = a_k (p_x - x) + b_k (p_y - y).
        a0, b0 = y1 - y2, x2 - x1
        a1, b1 = y2 - y0, x0 - x2
        a2, b2 = y0 - y1, x1 - x0
        # top-left rule: samples on other edges are out, i.e. need E >= 1
        bias0 = 0 if _is_top_left(x1, y1, x2, y2) else -1
        bias1 = 0 if _is_top_left(x2, y2, x0, y0) else -1
        bias2 = 0 if _is_top_left(x0, y0, x1, y1) else -1
        # depth plane d = z0 + dzdx (p_x - x0) + dzdy (p_y - y0), from E_1 and E_2
        f1 = (z1 - z0) / area
        f2 = (z2 - z0) / area
        plane = (z0, f1 * a1 + f2 * a2, f1 * b1 + f2 * b2)
        c0 = max(bbox[u, 0], tx0)
        c1 = min(bbox[u, 2], tx1)
        r0 = max(bbox[u, 1], ty0)
        r1 = min(bbox[u, 3], ty1)
        box = (c0, c1, r0, r1)
        # columns for a triangle over twice as tall as wide (and at least TALL rows), rows
        # otherwise: a sliver seen edge-on then costs a few columns, not many short rows
        tall = r1 - r0 >= TALL and r1 - r0 > 2 * (c1 - c0)
        for j in range(n_samples):
            sx0 = c0 * SUBPIXEL + HALF_PIXEL + ox[j]  # sample x in column c0
            sy0 = r0 * SUBPIXEL + HALF_PIXEL + oy[j]  # sample y in row r0
            # edge values at the sample of (c0, r0)
            e = (
                a0 * (sx0 - x1) + b0 * (sy0 - y1) + bias0,
                a1 * (sx0 - x2) + b1 * (sy0 - y2) + bias1,
                a2 * (sx0 - x0) + b2 * (sy0 - y0) + bias2,
            )
            # and the sample's offset from corner 0, for the depth plane
            d = (sx0 - x0, sy0 - y0)
            if tall:
                _raster_columns(s, j, e, (a0, a1, a2), (b0, b1, b2), d, plane, box, depth,
                                sub_id, count)  # fmt: skip
            else:
                _raster_rows(s, j, e, (a0, a1, a2), (b0, b1, b2), d, plane, box, (tx0, tx1),
                             depth, sub_id, count)  # fmt: skip


@njit(cache=True, inline="always")
def _walk_start(e, s, t):
    """The state of one edge's walk down the rows: with ``m = |s|`` (1 when ``s == 0``),
    ``q = floor(e / m)`` and ``r = e - q m`` at the first row, and the same split of the
    step ``t`` per row: ``q`` then bounds the covered columns exactly (see _raster_rows)."""
    m = abs(s) if s != 0 else 1
    q = e // m
    qt = t // m
    return q, e - q * m, m, qt, t - qt * m


@njit(cache=True, inline="always")
def _walk_step(walk):
    """The walk one row down: ``q += floor(t / m)`` plus the carry of the remainders."""
    q, r, m, qt, rt = walk
    r += rt
    carry = r >= m
    return q + qt + carry, r - m if carry else r, m, qt, rt


@njit(cache=True, inline="always")
def _walk_bounds(q, s, n):
    """Column offsets ``[lo, hi]`` within ``0..n`` where ``e + s c >= 0``: for ``s > 0``
    ``c >= ceil(-e / s) = -q``, for ``s < 0`` ``c <= floor(e / -s) = q``, for ``s == 0``
    every column or none (``q = e``)."""
    lo = -q if s > 0 else 0
    hi = q if s < 0 else (n if (s > 0 or q >= 0) else -1)
    return lo, hi


@njit(cache=True, inline="always")
def _walk_edges(e, s, t):
    """The walks of a triangle's three edges (:func:`_walk_start` of each)."""
    return (
        _walk_start(e[0], s[0], t[0]),
        _walk_start(e[1], s[1], t[1]),
        _walk_start(e[2], s[2], t[2]),
    )


@njit(cache=True, inline="always")
def _walk_span(walks, s, n):
    """The offsets ``[lo, hi]`` (within ``0..n``) where all three edges are >= 0 in this
    row (an empty span when lo > hi), and the three walks one row on."""
    w0, w1, w2 = walks
    lo0, hi0 = _walk_bounds(w0[0], s[0], n)
    lo1, hi1 = _walk_bounds(w1[0], s[1], n)
    lo2, hi2 = _walk_bounds(w2[0], s[2], n)
    steps = (_walk_step(w0), _walk_step(w1), _walk_step(w2))
    return max(lo0, lo1, lo2), min(hi0, hi1, hi2), steps


@njit(cache=True, inline="always")
def _raster_rows(s, j, e, a, b, d, plane, box, window, depth, sub_id, count):
    """Draw triangle ``s`` at sample ``j`` in the rows of ``box = (c0, c1, r0, r1)``.

    ``e`` are the edge values at the sample of (c0, r0), stepping by ``a_k SUBPIXEL`` per
    column and ``b_k SUBPIXEL`` per row; ``d`` is that sample's offset (dx, dy) from corner
    0 and ``plane = (z0, dzdx, dzdy)`` the depth plane. A box of at most ``NARROW``
    columns is drawn by :func:`_narrow_lanes`. In a wider one each row's span of covered
    columns is walked exactly from the row above (an edge's bound ``floor(e / |s|)`` and
    its remainder, as a DDA walks a line), so that the inner loop (:func:`_draw_lanes`) only
    interpolates depth and tests it; ``count`` (coverage_count) is always drawn so.
    """
    c0, c1, r0, r1 = box
    z0, dzdx, dzdy = plane
    n = c1 - c0
    x_c0 = d[0] - c0 * SUBPIXEL  # sample x minus x0 is x_c0 + col SUBPIXEL
    s0, s1, s2 = a[0] * SUBPIXEL, a[1] * SUBPIXEL, a[2] * SUBPIXEL  # per column
    t0, t1, t2 = b[0] * SUBPIXEL, b[1] * SUBPIXEL, b[2] * SUBPIXEL  # per row
    if n < NARROW and count.size == 0:  # a few columns: one group of lanes per row
        _narrow_lanes(s, j, e, (s0, s1, s2), (t0, t1, t2), d, plane, box, window, depth,
                      sub_id)  # fmt: skip
        return
    no_ids = sub_id.reshape(-1)  # (depth alone) an empty row of ids of the same type
    walks = _walk_edges(e, (s0, s1, s2), (t0, t1, t2))
    for row in range(r0, r1 + 1):
        lo, hi, walks = _walk_span(walks, (s0, s1, s2), n)
        lo, hi = c0 + lo, c0 + hi
        if lo > hi:
            continue
        if count.size > 0:
            for col in range(lo, hi + 1):
                count[j, row, col] += 1
            continue
        # sample y minus y0 in this row; sample x minus x0 is x_c0 + col SUBPIXEL (exact in
        # float64: below 2**53)
        z_row = z0 + dzdy * np.float64(d[1] + (row - r0) * SUBPIXEL)
        if sub_id.size == 0:  # depth alone
            _draw_lanes(s, lo, hi, window, z_row, dzdx, x_c0, depth[j, row], no_ids)
        else:
            _draw_lanes(s, lo, hi, window, z_row, dzdx, x_c0, depth[j, row], sub_id[j, row])


@njit(cache=True, inline="always")
def _lane_depth(z_row, dzdx, x, inside):
    """A lane's sample depth ``float32(max(z_row + dzdx x, 0))``, or +inf for a lane
    outside the triangle or the span (so that the depth test keeps the pixel as it is)."""
    z = np.float32(max(z_row + dzdx * x, 0.0))
    return z if inside else np.float32(np.inf)


@njit(cache=True, inline="always")
def _narrow_lanes(s, j, e, step, row_step, d, plane, box, window, depth, sub_id):
    """Draw a box of at most ``NARROW`` columns: each row is one group of 8 or ``NARROW``
    lanes (fewer in a narrower tile) holding the box, kept inside ``window`` (the tile's
    columns, as in :func:`_draw_lanes`), each lane testing the edge functions at its own
    sample. Lanes outside the triangle are masked; the group's size varies little (a
    varying loop count costs a mispredicted branch per row)."""
    c0, c1, r0, r1 = box
    z0, dzdx, dzdy = plane
    s0, s1, s2 = step
    t0, t1, t2 = row_step
    first, last = window
    group = 8 if c1 - c0 < 8 else NARROW  # lanes holding the box
    lanes = min(group, last + 1 - first)
    base = min(c0, last + 1 - lanes)
    x_base = np.float64(d[0] + (base - c0) * SUBPIXEL)
    # edge values at the sample of (base, r0)
    shift = base - c0
    e0_row, e1_row, e2_row = e[0] + s0 * shift, e[1] + s1 * shift, e[2] + s2 * shift
    for row in range(r0, r1 + 1):
        e0, e1, e2 = e0_row, e1_row, e2_row
        e0_row, e1_row, e2_row = e0_row + t0, e1_row + t1, e2_row + t2
        z_row = z0 + dzdy * np.float64(d[1] + (row - r0) * SUBPIXEL)
        depth_lanes = depth[j, row, base : base + lanes]
        if sub_id.size == 0:
            for i in range(lanes):
                inside = ((e0 + s0 * i) | (e1 + s1 * i) | (e2 + s2 * i)) >= 0
                z = _lane_depth(z_row, dzdx, x_base + 256.0 * i, inside)
                depth_lanes[i] = min(z, depth_lanes[i])
            continue
        id_lanes = sub_id[j, row, base : base + lanes]
        for i in range(lanes):
            inside = ((e0 + s0 * i) | (e1 + s1 * i) | (e2 + s2 * i)) >= 0
            z = _lane_depth(z_row, dzdx, x_base + 256.0 * i, inside)
            nearer = z < depth_lanes[i]
            id_lanes[i] = s if nearer else id_lanes[i]
            depth_lanes[i] = z if nearer else depth_lanes[i]


@njit(cache=True, inline="always")
def _draw_lanes(s, lo, hi, window, z_row, dzdx, x_c0, depth_row, id_row):
    """Depth-test columns ``lo..hi`` of one row (and write ``s`` into ``id_row`` where
    nearer, unless it is empty), ``LANES`` columns at a time:
    each group has a fixed number of lanes, shifted left to stay inside ``window`` (the
    tile's first and last column: this thread owns them) and masked to the span, so that
    the loop's trip count does not vary with the span (a varying one costs a mispredicted
    branch per row). ``x_c0 + col SUBPIXEL`` is column col's sample x minus x0."""
    first, last = window
    # a count known at run time only (a wide box's tile has more than LANES columns, the
    # min() guards a change of the constants): LLVM then vectorizes the loop instead of
    # unrolling it into scalar code
    lanes = min(LANES, last + 1 - first)
    limit = last + 1 - lanes
    x_row = np.float64(x_c0)
    for start in range(lo, hi + 1, lanes):
        base = min(start, limit)
        depth_lanes = depth_row[base : base + lanes]
        if id_row.size == 0:
            for i in range(lanes):
                col = base + i
                x = x_row + np.float64(col * SUBPIXEL)
                z = _lane_depth(z_row, dzdx, x, (col >= start) & (col <= hi))
                depth_lanes[i] = min(z, depth_lanes[i])
            continue
        id_lanes = id_row[base : base + lanes]
        for i in range(lanes):
            col = base + i
            x = x_row + np.float64(col * SUBPIXEL)
            z = _lane_depth(z_row, dzdx, x, (col >= start) & (col <= hi))
            nearer = z < depth_lanes[i]
            id_lanes[i] = s if nearer else id_lanes[i]
            depth_lanes[i] = z if nearer else depth_lanes[i]


@njit(cache=True)
def _raster_columns(s, j, e, a, b, d, plane, box, depth, sub_id, count):
    """:func:`_raster_rows` with rows and columns swapped: each column of ``box`` gets the
    span of covered rows (it has ``TALL`` rows or more), walked from the column before. A
    sample's depth is the same sum in the same order, ``(z0 + dzdy dy) + dzdx dx``, so both
    give the same bits."""
    c0, c1, r0, r1 = box
    z0, dzdx, dzdy = plane
    s0, s1, s2 = b[0] * SUBPIXEL, b[1] * SUBPIXEL, b[2] * SUBPIXEL  # per row
    t0, t1, t2 = a[0] * SUBPIXEL, a[1] * SUBPIXEL, a[2] * SUBPIXEL  # per column
    n = r1 - r0
    walks = _walk_edges(e, (s0, s1, s2), (t0, t1, t2))
    dy = np.float64(d[1])
    for col in range(c0, c1 + 1):
        lo, hi, walks = _walk_span(walks, (s0, s1, s2), n)
        if count.size > 0:
            for i in range(lo, hi + 1):
                count[j, r0 + i, col] += 1
            continue
        z_col = dzdx * np.float64(d[0] + (col - c0) * SUBPIXEL)
        for i in range(lo, hi + 1):
            z = np.float32(max((z0 + dzdy * (dy + 256.0 * i)) + z_col, 0.0))
            row = r0 + i
            nearer = z < depth[j, row, col]
            if sub_id.size > 0:
                sub_id[j, row, col] = s if nearer else sub_id[j, row, col]
            depth[j, row, col] = z if nearer else depth[j, row, col]


# --------------------------------------------------------------------------------------
# Stage 6: resolve the visibility buffer
# --------------------------------------------------------------------------------------


@njit(cache=True, error_model="numpy")
def _resolve_rows(r0, r1, sub_id, faces, clip_v, clip_orig, fx, fy, fq, vb, ox0, oy0, triangle,
                  bary):  # fmt: skip
    """Triangle ids per sample in rows r0..r1-1 (``triangle.size == 0``: they are ``sub_id``
    as they are) and perspective-correct barycentrics at sample 0 (``bary.size == 0``:
    none). Called with borrowed arrays, it borrows them again: only then does the compiler
    know that their views count no references."""
    sub_id, faces, clip_v = borrow(sub_id), borrow(faces), borrow(clip_v)
    clip_orig, fx, fy, fq = borrow(clip_orig), borrow(fx), borrow(fy), borrow(fq)
    vb, triangle, bary = borrow(vb), borrow(triangle), borrow(bary)
    n_samples, _, width = sub_id.shape
    m = faces.shape[0]
    for row in range(r0, r1):
        if triangle.size > 0:
            for j in range(n_samples):
                for col in range(width):
                    s = sub_id[j, row, col]
                    triangle[j, row, col] = s if s < m else clip_orig[s - m]
        if bary.size == 0:
            continue
        row_bary = bary[row]
        col = 0
        while col < width:  # one run of pixels of the same triangle at a time
            s = sub_id[0, row, col]
            end = col + 1
            while end < width and sub_id[0, row, end] == s:
                end += 1
            if s < 0:
                row_bary[col:end] = np.nan
            else:
                _bary_run(s, row, col, end, faces, clip_v, fx, fy, fq, vb, ox0, oy0,
                          row_bary)  # fmt: skip
            col = end


@njit(cache=True, inline="always", error_model="numpy")
def _bary_run(s, row, col0, col1, faces, clip_v, fx, fy, fq, vb, ox0, oy0, out):
    """Barycentrics of triangle s in columns col0..col1-1 of one row: out[col, k].

    The screen-space barycentrics l_k are its edge functions, exact in integers and affine
    along the row (a step of -(y_j - y_i) SUBPIXEL per column); dividing l_k / w_k by their
    sum makes them perspective-correct.
    """
    m = faces.shape[0]
    i0, i1, i2 = _corners(s, faces, clip_v)
    # the corners' positions and 1/w (unsigned indices: no wrap-around test per access)
    u0, u1, u2 = np.uint64(i0), np.uint64(i1), np.uint64(i2)
    x0, y0, x1, y1, x2, y2 = fx[u0], fy[u0], fx[u1], fy[u1], fx[u2], fy[u2]
    px = col0 * SUBPIXEL + HALF_PIXEL + ox0
    py = row * SUBPIXEL + HALF_PIXEL + oy0
    l0 = (x2 - x1) * (py - y1) - (y2 - y1) * (px - x1)
    l1 = (x0 - x2) * (py - y2) - (y0 - y2) * (px - x2)
    l2 = (x1 - x0) * (py - y0) - (y1 - y0) * (px - x0)
    d0 = -(y2 - y1) * SUBPIXEL
    d1 = -(y0 - y2) * SUBPIXEL
    d2 = -(y1 - y0) * SUBPIXEL
    q0, q1, q2 = fq[u0], fq[u1], fq[u2]
    # spans indexed from 0, so that Numba vectorizes the loops
    run = out[col0:col1]
    if s < m:  # an input triangle: its corners are the unit vectors
        for i in range(col1 - col0):
            c0, c1, c2 = (l0 + d0 * i) * q0, (l1 + d1 * i) * q1, (l2 + d2 * i) * q2
            total = c0 + c1 + c2
            run[i, 0] = c0 / total
            run[i, 1] = c1 / total
            run[i, 2] = c2 / total
        return
    # a clipped fan: each corner carries barycentrics of the original triangle
    n_vertices = fx.size - vb.shape[0]
    v0, v1, v2 = i0 - n_vertices, i1 - n_vertices, i2 - n_vertices
    for i in range(col1 - col0):
        c0, c1, c2 = (l0 + d0 * i) * q0, (l1 + d1 * i) * q1, (l2 + d2 * i) * q2
        total = c0 + c1 + c2
        run[i, 0] = (c0 * vb[v0, 0] + c1 * vb[v1, 0] + c2 * vb[v2, 0]) / total
        run[i, 1] = (c0 * vb[v0, 1] + c1 * vb[v1, 1] + c2 * vb[v2, 1]) / total
        run[i, 2] = (c0 * vb[v0, 2] + c1 * vb[v1, 2] + c2 * vb[v2, 2]) / total


# --------------------------------------------------------------------------------------
# The public functions
# --------------------------------------------------------------------------------------


def guard_band(width: int, height: int) -> tuple[float, float]:
    """Guard-band half-widths (gx, gy) in NDC: clip space keeps ``|x| <= gx w``.

    Chosen so that window coordinates stay within ``WINDOW_LIMIT`` pixels: fixed-point
    edge functions then fit in int64.

    Parameters
    ----------
    width, height : int
        The target's size in pixels.

    Returns
    -------
    tuple of float
        ``(gx, gy) = (2 WINDOW_LIMIT / width - 1, 2 WINDOW_LIMIT / height - 1)``.

    References
    ----------
    .. [1] J. F. Blinn and M. E. Newell, "Clipping using homogeneous coordinates",
       SIGGRAPH 1978 (the guard band): see :func:`rasterize`.

    Examples
    --------
    ``2 * 2**21 / 1024 - 1``:

    >>> guard_band(1024, 1024)
    (4095.0, 4095.0)
    """
    return WINDOW_LIMIT * 2.0 / width - 1.0, WINDOW_LIMIT * 2.0 / height - 1.0


def sample_offsets(samples: int) -> tuple[np.ndarray, np.ndarray]:
    """Sample offsets from the pixel centre in fixed-point units (1/256 pixel), x and y.

    Parameters
    ----------
    samples : int
        MSAA samples per pixel, one of 1, 2, 4, 8.

    Returns
    -------
    tuple of numpy.ndarray
        (samples,) int64 x offsets and y offsets (y down), the Direct3D standard positions.

    References
    ----------
    .. [1] Direct3D 11.3 functional specification (standard sample positions): see
       :func:`rasterize`.

    Examples
    --------
    The 4x pattern, given in 1/16 pixel as (-2, -6), (6, -2), (-6, 2), (2, 6), times 16:

    >>> [o.tolist() for o in sample_offsets(4)]
    [[-32, 96, -96, 32], [-96, -32, 32, 96]]
    """
    pos = np.array(SAMPLE_POSITIONS[samples], dtype=np.int64) * (SUBPIXEL // 16)
    return np.ascontiguousarray(pos[:, 0]), np.ascontiguousarray(pos[:, 1])


@dataclass
class _Setup:
    """Everything the tile kernel and the resolve need, after clipping and setup.

    Triangle ids: s < M is input face s; s >= M is triangle s - M of the clipped fans,
    whose vertices follow the N input vertices in fx, fy, fz, fq.
    """

    faces: np.ndarray
    clip_v: np.ndarray
    clip_orig: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    fz: np.ndarray
    fq: np.ndarray
    vb: np.ndarray
    bbox: np.ndarray
    tri_xy: np.ndarray
    tri_z: np.ndarray
    start: np.ndarray
    items: np.ndarray
    ox: np.ndarray
    oy: np.ndarray
    stats: dict[str, int]


def _run(kernel, items, *args) -> None:
    """``parallel.run(kernel, *args)`` for a kernel over ``items`` vertices or triangles, or
    the kernel on this thread alone (one queue, every block) when there are fewer than
    ``PARALLEL_ITEMS``: a pool thread takes 20-100 us to wake, about the time this thread
    needs to set up 10^4 triangles, so below that it would arrive when little is left."""
    if items < PARALLEL_ITEMS:
        kernel(parallel.new_queue(), *args)
    else:
        parallel.run(kernel, *args)


def _prepare(clip, faces, width, height, samples, cull) -> _Setup:
    """Stages 1 to 3 and binning: clip, project, set up and bin every triangle."""
    gx, gy = guard_band(width, height)
    n, m = len(clip), len(faces)
    # not zeroed: every vertex gets its code, and a vertex's window position, depth and 1/w
    # (written where it is inside every plane) are read only for triangles drawn unclipped,
    # whose corners are all inside
    fx, fy = np.empty(n, np.int64), np.empty(n, np.int64)
    fz, fq = np.empty(n, np.float64), np.empty(n, np.float64)
    code = np.empty(n, np.int32)
    _run(_project_vertices, n, clip, width, height, gx, gy, fx, fy, fz, fq, code)
    status = np.empty(m, np.int8)
    _run(_classify, m, faces, code, status)
    vx, vy, vz, vq, vb, clip_v, clip_orig, nsub, clip_first = _clip_triangles(
        clip, faces, code, status, width, height, gx, gy
    )
    clip_v += n  # clipped-fan vertices are stored after the input vertices
    if len(vx):
        fx, fy = np.concatenate([fx, vx]), np.concatenate([fy, vy])
        fz, fq = np.concatenate([fz, vz]), np.concatenate([fq, vq])
    ox, oy = sample_offsets(samples)
    bbox = np.empty((m + len(clip_v), 4), np.int32)
    # fixed-point coordinates are below 2**29 (WINDOW_LIMIT): int32 holds them
    tri_xy, tri_z = np.empty((len(bbox), 6), np.int32), np.empty((len(bbox), 3), np.float64)
    max_offset = int(max(np.abs(ox).max(), np.abs(oy).max()))
    _run(_setup, len(bbox), faces, clip_v, status, fx, fy, fz, CULL_MODES.index(cull),
         max_offset, width, height, bbox, tri_xy, tri_z)  # fmt: skip
    tiles_x, tiles_y = -(-width // TILE), -(-height // TILE)
    start, items = _bin(bbox, status, clip_first, nsub, tiles_x, tiles_y, BIN_CHUNKS)
    stats = {
        "triangles": m,
        "clipped": int(np.count_nonzero(status == 2)),
        "dropped": int(np.count_nonzero(status == 0)),
        "clipped_fan_triangles": len(clip_v),
        "drawn": int(np.count_nonzero(bbox[:, 0] >= 0)),
        "tile_entries": len(items),
    }
    return _Setup(faces, clip_v, clip_orig, fx, fy, fz, fq, vb, bbox, tri_xy, tri_z, start,
                  items, ox, oy, stats)  # fmt: skip


def _run_tiles(st: _Setup, width, height, depth, sub_id, count=None, triangle=None, bary=None):
    """The tiles on every thread: drawn into ``depth`` and ``sub_id``, or counted into
    ``count`` where given; the resolve too where ``triangle`` (the ids of clipped triangles)
    or ``bary`` is given and not empty."""
    rows_done = np.zeros(-(-height // TILE), np.int64)
    count = np.zeros((0, 0, 0), np.int32) if count is None else count
    triangle = np.empty((0, 0, 0), np.int32) if triangle is None else triangle
    bary = np.empty((0, 0, 3), np.float32) if bary is None else bary
    parallel.run(
        _raster_tiles, st.start, st.items, st.tri_xy, st.tri_z, st.bbox, st.ox, st.oy,
        -(-width // TILE), width, height, depth, sub_id, count, rows_done, st.faces, st.clip_v,
        st.clip_orig, st.fx, st.fy, st.fq, st.vb, triangle, bary,
    )  # fmt: skip


class _Threads:
    """Run a block with a given number of Numba threads (None: leave as it is)."""

    def __init__(self, threads: int | None):
        if threads is not None and not 1 <= threads <= numba.config.NUMBA_NUM_THREADS:
            raise ValueError(
                f"threads must be between 1 and {numba.config.NUMBA_NUM_THREADS}, got {threads}"
            )
        self.threads, self.previous = threads, None

    def __enter__(self):
        if self.threads is not None:
            self.previous = numba.get_num_threads()
            numba.set_num_threads(self.threads)

    def __exit__(self, *exc):
        if self.previous is not None:
            numba.set_num_threads(self.previous)


def _checked_target(clip, faces, width, height, samples, cull):
    """The checked ``(clip, faces, width, height, samples)`` of a draw; ``cull`` checked."""
    width, height, samples = validate_size(width, height, samples)
    validation.choice(cull, "cull", CULL_MODES)
    return (*_validate_geometry(clip, faces), width, height, samples)


def rasterize(
    clip: np.ndarray,
    faces: np.ndarray,
    width: int,
    height: int,
    samples: int = 1,
    cull: str = "none",
    bary: bool = True,
    threads: int | None = None,
    ids: bool = True,
    out: RasterResult | None = None,
) -> RasterResult:
    """Rasterize triangles given in clip space into a visibility buffer.

    Parameters: ``clip`` (N, 4) clip-space positions (OpenGL convention), ``faces`` (M, 3)
    vertex indices, the target size in pixels, ``samples`` in {1, 2, 4, 8} (MSAA with the
    Direct3D standard positions), ``cull`` "none" | "back" | "front" (front faces are
    counter-clockwise in NDC), ``bary=False`` for depth-only work (no barycentrics),
    ``threads`` to run on fewer Numba threads (the output is identical for any count),
    ``ids=False`` (with ``bary=False``) for a depth buffer alone, as shadow maps need:
    ``triangle`` is then None. ``out``, the result of an earlier call of the same size,
    samples, ``bary`` and ``ids``, lends its arrays: the new result holds them, overwritten,
    so that a caller drawing many frames allocates (and page-faults) them once.
    Lesson 01 (``lessons/01_triangles.py``) shows every stage.

    Parameters
    ----------
    clip : numpy.ndarray
        (N, 4) finite clip-space vertex positions (x, y, z, w).
    faces : numpy.ndarray
        (M, 3) integer vertex indices into ``clip``.
    width, height : int
        The target's size in pixels.
    samples : int, optional
        MSAA samples per pixel: 1, 2, 4 or 8.
    cull : {"none", "back", "front"}, optional
        Which faces to drop.
    bary : bool, optional
        Compute the barycentrics.
    threads : int or None, optional
        Numba threads to use (None: the current setting).
    ids : bool, optional
        Keep the triangle ids.
    out : RasterResult or None, optional
        An earlier result whose ``depth``, ``triangle`` and ``bary`` this call overwrites
        and returns (None: new arrays).

    Returns
    -------
    RasterResult
        The visibility buffer: depth, triangle ids, barycentrics, timings and counts.

    References
    ----------
    .. [1] J. Pineda, "A parallel algorithm for polygon rasterization", SIGGRAPH 1988 (edge
       functions). https://doi.org/10.1145/54852.378457
    .. [2] Direct3D 11.3 functional specification, the rasterization rules (top-left rule,
       fixed-point snapping, standard sample positions).
       https://microsoft.github.io/DirectX-Specs/d3d/archive/D3D11_3_FunctionalSpec.htm
    .. [3] J. F. Blinn and M. E. Newell, "Clipping using homogeneous coordinates",
       SIGGRAPH 1978. https://doi.org/10.1145/800248.807398

    Examples
    --------
    A triangle over the lower-left half of a 4 x 4 target. Its hypotenuse runs through the
    centres of the diagonal pixels; it is a right edge, so the top-left rule leaves them out.
    Window depth is ``(z_ndc + 1) / 2 = 0.5``; pixel (3, 0) has its centre at (0.5, 3.5),
    barycentrics ``(1 - 1/8 - 1/8, 0.5/4, 0.5/4)``.

    >>> clip = np.array([[-1, -1, 0, 1], [1, -1, 0, 1], [-1, 1, 0, 1], [1, 1, 0, 1]], float)
    >>> r = rasterize(clip, np.array([[0, 1, 2]]), 4, 4)
    >>> (r.triangle == 0).astype(int).tolist()
    [[0, 0, 0, 0], [1, 0, 0, 0], [1, 1, 0, 0], [1, 1, 1, 0]]
    >>> float(r.depth[3, 0]), r.bary[3, 0].tolist()
    (0.5, [0.75, 0.125, 0.125])
    """
    if bary and not ids:
        raise ValueError("bary=True needs the triangle ids: pass ids=True or bary=False")
    clip, faces, width, height, samples = _checked_target(clip, faces, width, height, samples, cull)
    timings: dict[str, float] = {}
    with _Threads(threads):
        t0 = time.perf_counter()
        st = _prepare(clip, faces, width, height, samples, cull)
        t1 = time.perf_counter()
        clipped = len(st.clip_v) > 0
        depth, sub_id, triangle, bary_buf = _targets(out, width, height, samples, bary, ids,
                                                     clipped)  # fmt: skip
        # every tile clears its own pixels, in parallel; without clipping, drawn ids are the
        # input face ids (no copy needed), and without barycentrics nothing else to resolve
        _run_tiles(st, width, height, depth, sub_id, None, triangle if clipped else None,
                   bary_buf)  # fmt: skip
        t2 = time.perf_counter()
    timings.update(setup=t1 - t0, raster=t2 - t1, resolve=0.0)
    triangle = triangle if ids else None
    if out is not None:  # the very arrays lent
        depth, triangle = out.depth, out.triangle if ids else None
        bary_buf = out.bary if bary else None
    elif samples == 1:
        depth = depth[0]
        triangle = None if triangle is None else triangle[0]
    return RasterResult(depth, triangle, bary_buf if bary else None, samples, timings, st.stats)


def _targets(out, width, height, samples, bary, ids, clipped):
    """The buffers of one draw: depth and sub-triangle ids (S, H, W), triangle ids (the
    sub-triangle ids themselves when nothing was clipped) and barycentrics (H, W, 3),
    empty where not wanted; those of ``out`` where given."""
    shape, bary_shape = (samples, height, width), (height, width, 3)
    if out is None:
        depth = _aligned(shape, np.float32)
        triangle = _aligned(shape if ids else (0, 0, 0), np.int32)
        bary_buf = np.empty(bary_shape if bary else (0, 0, 3), np.float32)
    else:
        if not isinstance(out, RasterResult):
            raise ValueError(f"out must be a RasterResult or None, got {type(out).__name__}")
        depth = _lent(out.depth, "depth", shape, np.float32)
        triangle = _lent(out.triangle, "triangle", shape, np.int32) if ids else None
        bary_buf = _lent(out.bary, "bary", bary_shape, np.float32) if bary else None
        triangle = np.empty((0, 0, 0), np.int32) if triangle is None else triangle
        bary_buf = np.empty((0, 0, 3), np.float32) if bary_buf is None else bary_buf
    # with clipping, the tiles draw sub-triangle ids, which the resolve maps to triangle ids
    sub_id = _aligned(triangle.shape, np.int32) if clipped else triangle
    return depth, sub_id, triangle, bary_buf


def _aligned(shape: tuple[int, ...], dtype) -> np.ndarray:
    """An uninitialized C-contiguous array whose data starts on a 64-byte cache line.

    NumPy's buffers start 16 or 48 bytes past a line; then two tiles side by side share a
    cache line in every row, and two threads drawing them write the same lines (false
    sharing). Aligned, a tile's rows (64 pixels of 4 bytes) are whole lines when the width
    is a multiple of 16.
    """
    nbytes = int(np.prod(shape)) * np.dtype(dtype).itemsize
    raw = np.empty(nbytes + LINE, np.uint8)
    skip = -raw.ctypes.data % LINE
    return raw[skip : skip + nbytes].view(dtype).reshape(shape)


def _lent(a, name, shape, dtype):
    """Array ``out.name`` viewed as a target of ``shape`` (an (S, H, W) target with S = 1
    is (H, W) in a result); ValueError if it cannot be."""
    want = shape[1:] if name != "bary" and shape[0] == 1 else shape
    if not (isinstance(a, np.ndarray) and a.dtype == dtype and a.shape == want):
        got = "None" if a is None else f"{getattr(a, 'dtype', '')} {getattr(a, 'shape', '')}"
        raise ValueError(
            f"out.{name} must be a {np.dtype(dtype).name} array of shape {want}, got {got}: "
            "pass out=None or the result of a call with the same width, height, samples, "
            "bary and ids"
        )
    if not (a.flags.c_contiguous and a.flags.writeable):
        raise ValueError(f"out.{name} must be writeable and C-contiguous; pass out=None")
    return a.reshape(shape)


def coverage_count(
    clip: np.ndarray,
    faces: np.ndarray,
    width: int,
    height: int,
    samples: int = 1,
    cull: str = "none",
    threads: int | None = None,
) -> np.ndarray:
    """How many triangles cover each sample: (H, W) int32, or (S, H, W) with MSAA.

    The same coverage test as :func:`rasterize`, without the depth test: a watertight mesh
    covers every inner sample exactly once. Lesson 01 and the watertightness tests use it.

    Parameters
    ----------
    clip, faces, width, height, samples, cull, threads
        As in :func:`rasterize`.

    Returns
    -------
    numpy.ndarray
        (H, W) int32 counts, or (S, H, W) with ``samples > 1``.

    References
    ----------
    .. [1] Pineda 1988 and the Direct3D 11.3 rasterization rules: see :func:`rasterize`.

    Examples
    --------
    Two triangles sharing the diagonal of a 4 x 4 quad cover every pixel exactly once,
    including the pixels whose centres lie on the shared edge:

    >>> clip = np.array([[-1, -1, 0, 1], [1, -1, 0, 1], [-1, 1, 0, 1], [1, 1, 0, 1]], float)
    >>> coverage_count(clip, np.array([[0, 1, 2], [1, 3, 2]]), 4, 4).tolist()
    [[1, 1, 1, 1], [1, 1, 1, 1], [1, 1, 1, 1], [1, 1, 1, 1]]
    """
    clip, faces, width, height, samples = _checked_target(clip, faces, width, height, samples, cull)
    with _Threads(threads):
        st = _prepare(clip, faces, width, height, samples, cull)
        count = _aligned((samples, height, width), np.int32)
        count[...] = 0
        empty_f = np.zeros((0, 0, 0), np.float32)
        empty_i = np.zeros((0, 0, 0), np.int32)
        _run_tiles(st, width, height, empty_f, empty_i, count)
    return count[0] if samples == 1 else count


def warm_up() -> float:
    """Compile (or load from the cache) every kernel; returns the seconds it took.

    Returns
    -------
    float
        Wall-clock seconds of one tiny :func:`rasterize` and :func:`coverage_count`.

    Examples
    --------
    >>> warm_up() >= 0.0
    True
    """
    t = time.perf_counter()
    clip = np.array([[-1, -1, 0, 1], [1, -1, 0, 1], [0, 1, 2, 1]], np.float64)
    faces = np.array([[0, 1, 2]], np.int32)
    rasterize(clip, faces, 4, 4)
    coverage_count(clip, faces, 4, 4)
    _validate_geometry(clip, faces.astype(np.int64))  # meshes' faces are often int64
    return time.perf_counter() - t
