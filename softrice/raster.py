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
   listed per tile in submission order and tiles are rasterized in parallel. Every tile owns
   its pixels, so there is no race on the depth buffer and the result is bit-identical for
   any thread count (ties go to the earlier triangle, as on a GPU).
6. **Resolve** (the visibility buffer): per sample the id of the nearest triangle; per pixel
   the perspective-correct barycentrics ``b_k = (l_k / w_k) / sum_j (l_j / w_j)`` of the
   original triangle, where ``l_k`` are the screen-space barycentrics.

MSAA uses the standard Direct3D sample positions for 2, 4 and 8 samples (in 1/16 pixel from
the pixel centre); depth and triangle id are kept per sample.

References: Pineda, "A Parallel Algorithm for Polygon Rasterization", SIGGRAPH 1988 (edge
functions); the Direct3D 11 rasterization rules (top-left rule, fixed-point snapping);
Sutherland and Hodgman 1974 (clipping); Blinn and Newell 1978 (homogeneous clipping).
Lesson 01 (``lessons/01_triangles.py``) shows each step; lesson 02 turns the visibility
buffer into a G-buffer.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numba
import numpy as np
from numba import njit, prange

SUBPIXEL_BITS = 8
SUBPIXEL = 1 << SUBPIXEL_BITS  # fixed-point units per pixel
HALF_PIXEL = SUBPIXEL // 2
TILE = 64  # tile edge in pixels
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


def _validate_size(width: object, height: object, samples: object) -> tuple[int, int, int]:
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            raise ValueError(f"{name} must be an integer number of pixels, got {value!r}")
        if not 1 <= int(value) <= MAX_DIMENSION:
            raise ValueError(f"{name} must be between 1 and {MAX_DIMENSION} pixels, got {value}")
    if samples not in SAMPLE_POSITIONS:
        raise ValueError(f"samples must be one of 1, 2, 4, 8, got {samples!r}")
    w, h, s = int(width), int(height), int(samples)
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
    c = np.ascontiguousarray(c, dtype=np.float64)
    if not np.all(np.isfinite(c)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(c), axis=1))[0])
        raise ValueError(f"clip must be finite: row {bad} is {c[bad].tolist()} (NaN or Inf)")
    f = np.asarray(faces)
    if f.dtype.kind not in "iu" or f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(
            f"faces must be an (M, 3) array of integer vertex indices, got shape {f.shape} "
            f"and dtype {f.dtype}"
        )
    if f.size and (f.min() < 0 or f.max() >= len(c)):
        raise ValueError(
            f"faces must index the {len(c)} rows of clip (0..{len(c) - 1}), "
            f"got indices from {f.min()} to {f.max()}"
        )
    if len(c) >= 2**31 - 1 or len(f) >= 2**31 // 8:
        raise ValueError("clip and faces must have fewer than 2**31 rows and 2**28 faces")
    return c, np.ascontiguousarray(f, dtype=np.int32)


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


@njit(cache=True, parallel=True)
def _project_vertices(clip, width, height, gx, gy, fx, fy, fz, fq, code):
    for i in prange(clip.shape[0]):
        x, y, z, w = clip[i, 0], clip[i, 1], clip[i, 2], clip[i, 3]
        c = _outcode(x, y, z, w, gx, gy)
        code[i] = c
        if c == 0:
            fx[i], fy[i], fz[i], fq[i] = _project(x, y, z, w, width, height)


@njit(cache=True, parallel=True)
def _classify(faces, code, status):
    # 0 = outside one plane (dropped), 1 = inside every plane, 2 = needs clipping
    for t in prange(faces.shape[0]):
        c0, c1, c2 = code[faces[t, 0]], code[faces[t, 1]], code[faces[t, 2]]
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
                dst[m, :] = src[i, :]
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
        poly[:n, :] = scratch[:n, :]
    return n


@njit(cache=True)
def _clip_triangles(clip, faces, code, status, width, height, gx, gy):
    """Clip every triangle with status 2; returns new vertices and fan sub-triangles."""
    todo = np.flatnonzero(status == 2)
    cap_v = todo.size * _MAX_POLY
    vx = np.empty(cap_v, np.int64)
    vy = np.empty(cap_v, np.int64)
    vz = np.empty(cap_v, np.float64)
    vq = np.empty(cap_v, np.float64)
    vb = np.empty((cap_v, 3), np.float64)
    tri_v = np.empty((todo.size * (_MAX_POLY - 2), 3), np.int32)
    tri_orig = np.empty(todo.size * (_MAX_POLY - 2), np.int32)
    nsub = np.zeros(faces.shape[0], np.int32)
    poly = np.zeros((_MAX_POLY, 7), np.float64)
    scratch = np.zeros((_MAX_POLY, 7), np.float64)
    nv = 0
    nt = 0
    for t in todo:
        planes = 0
        for k in range(3):
            v = faces[t, k]
            planes |= code[v]
            poly[k, :4] = clip[v, :]
            poly[k, 4:] = 0.0
            poly[k, 4 + k] = 1.0
        n = _clip_polygon(poly, 3, scratch, planes, gx, gy)
        if n < 3:
            continue
        first = nv
        for k in range(n):
            vx[nv], vy[nv], vz[nv], vq[nv] = _project(
                poly[k, 0], poly[k, 1], poly[k, 2], poly[k, 3], width, height
            )
            vb[nv, :] = poly[k, 4:]
            nv += 1
        for k in range(1, n - 1):
            tri_v[nt, 0], tri_v[nt, 1], tri_v[nt, 2] = first, first + k, first + k + 1
            tri_orig[nt] = t
            nt += 1
        nsub[t] = n - 2
    return vx[:nv], vy[:nv], vz[:nv], vq[:nv], vb[:nv], tri_v[:nt], tri_orig[:nt], nsub


@njit(cache=True, parallel=True)
def _gather_subtriangles(faces, status, offset, n_vertices, clip_v, clip_first, sub_v, sub_orig):
    """Sub-triangles in submission order: unclipped triangles as they are, clipped ones
    as their fan (vertex ids of clipped fans are offset past the original vertices)."""
    for t in prange(faces.shape[0]):
        o = offset[t]
        if status[t] == 1:
            sub_v[o, 0], sub_v[o, 1], sub_v[o, 2] = faces[t, 0], faces[t, 1], faces[t, 2]
            sub_orig[o] = t
        elif status[t] == 2:
            n = offset[t + 1] - o
            for k in range(n):
                for c in range(3):
                    sub_v[o + k, c] = clip_v[clip_first[t] + k, c] + n_vertices
                sub_orig[o + k] = t


# --------------------------------------------------------------------------------------
# Stage 3 to 5: triangle setup, binning, tiled rasterization
# --------------------------------------------------------------------------------------


@njit(cache=True, parallel=True)
def _setup(sub_v, fx, fy, cull, max_offset, width, height, bbox):
    """Pixel bounding box per sub-triangle; bbox[s, 0] = -1 marks culled or empty ones.

    cull: 0 none, 1 back, 2 front. Front faces are CCW in NDC, i.e. negative area with
    y pointing down in window space.
    """
    for s in prange(sub_v.shape[0]):
        i0, i1, i2 = sub_v[s, 0], sub_v[s, 1], sub_v[s, 2]
        x0, y0, x1, y1, x2, y2 = fx[i0], fy[i0], fx[i1], fy[i1], fx[i2], fy[i2]
        area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
        if area == 0 or (cull == 1 and area > 0) or (cull == 2 and area < 0):
            bbox[s, 0] = -1
            continue
        # pixel j's samples lie at x = 256 j + 128 + offset, |offset| <= max_offset
        c0 = (min(x0, x1, x2) - HALF_PIXEL - max_offset + SUBPIXEL - 1) // SUBPIXEL
        c1 = (max(x0, x1, x2) - HALF_PIXEL + max_offset) // SUBPIXEL
        r0 = (min(y0, y1, y2) - HALF_PIXEL - max_offset + SUBPIXEL - 1) // SUBPIXEL
        r1 = (max(y0, y1, y2) - HALF_PIXEL + max_offset) // SUBPIXEL
        c0, r0 = max(c0, 0), max(r0, 0)
        c1, r1 = min(c1, width - 1), min(r1, height - 1)
        if c0 > c1 or r0 > r1:
            bbox[s, 0] = -1
            continue
        bbox[s, 0], bbox[s, 1], bbox[s, 2], bbox[s, 3] = c0, r0, c1, r1


@njit(cache=True)
def _bin(bbox, tiles_x, tiles_y):
    """Per-tile lists of sub-triangle ids in submission order (a CSR layout)."""
    count = np.zeros(tiles_x * tiles_y + 1, np.int64)
    for s in range(bbox.shape[0]):
        if bbox[s, 0] < 0:
            continue
        for ty in range(bbox[s, 1] // TILE, bbox[s, 3] // TILE + 1):
            for tx in range(bbox[s, 0] // TILE, bbox[s, 2] // TILE + 1):
                count[ty * tiles_x + tx + 1] += 1
    start = np.cumsum(count)
    fill = start[:-1].copy()
    items = np.empty(start[-1], np.int32)
    for s in range(bbox.shape[0]):
        if bbox[s, 0] < 0:
            continue
        for ty in range(bbox[s, 1] // TILE, bbox[s, 3] // TILE + 1):
            for tx in range(bbox[s, 0] // TILE, bbox[s, 2] // TILE + 1):
                tile = ty * tiles_x + tx
                items[fill[tile]] = s
                fill[tile] += 1
    return start, items


@njit(cache=True, inline="always")
def _is_top_left(ax, ay, bx, by):
    # For a triangle with positive area (clockwise on screen, y down): a top edge runs
    # exactly horizontally to the right, a left edge runs upwards.
    dy = by - ay
    return dy < 0 or (dy == 0 and bx > ax)


@njit(cache=True, parallel=True)
def _raster_tiles(
    start, items, sub_v, fx, fy, fz, bbox, ox, oy, tiles_x, width, height, depth, sub_id, count
):
    """Rasterize every tile's list into `depth`/`sub_id` (or, with count.size > 0, only
    count covering triangles per sample). Tiles own disjoint pixels: no races."""
    n_samples = ox.size
    counting = count.size > 0
    for tile in prange(start.size - 1):
        tx0 = (tile % tiles_x) * TILE
        ty0 = (tile // tiles_x) * TILE
        tx1 = min(tx0 + TILE, width) - 1
        ty1 = min(ty0 + TILE, height) - 1
        off_e = np.empty((3, n_samples), np.int64)
        for k in range(start[tile], start[tile + 1]):
            s = items[k]
            i0, i1, i2 = sub_v[s, 0], sub_v[s, 1], sub_v[s, 2]
            x0, y0, x1, y1, x2, y2 = fx[i0], fy[i0], fx[i1], fy[i1], fx[i2], fy[i2]
            z0, z1, z2 = fz[i0], fz[i1], fz[i2]
            area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
            if area < 0:  # make the winding clockwise on screen so inside means E >= 0
                x1, y1, z1, x2, y2, z2 = x2, y2, z2, x1, y1, z1
                area = -area
            # Edge k is opposite vertex k: E_k(p) = a_k (p_x - x) + b_k (p_y - y).
            a0, b0 = y1 - y2, x2 - x1
            a1, b1 = y2 - y0, x0 - x2
            a2, b2 = y0 - y1, x1 - x0
            # top-left rule: samples on other edges are out, i.e. need E >= 1
            bias0 = 0 if _is_top_left(x1, y1, x2, y2) else -1
            bias1 = 0 if _is_top_left(x2, y2, x0, y0) else -1
            bias2 = 0 if _is_top_left(x0, y0, x1, y1) else -1
            f1 = (z1 - z0) / area
            f2 = (z2 - z0) / area
            for j in range(n_samples):
                off_e[0, j] = a0 * ox[j] + b0 * oy[j]
                off_e[1, j] = a1 * ox[j] + b1 * oy[j]
                off_e[2, j] = a2 * ox[j] + b2 * oy[j]
            c0 = max(bbox[s, 0], tx0)
            c1 = min(bbox[s, 2], tx1)
            r0 = max(bbox[s, 1], ty0)
            r1 = min(bbox[s, 3], ty1)
            px0 = c0 * SUBPIXEL + HALF_PIXEL
            for row in range(r0, r1 + 1):
                py = row * SUBPIXEL + HALF_PIXEL
                e0 = a0 * (px0 - x1) + b0 * (py - y1)
                e1 = a1 * (px0 - x2) + b1 * (py - y2)
                e2 = a2 * (px0 - x0) + b2 * (py - y0)
                for col in range(c0, c1 + 1):
                    for j in range(n_samples):
                        s0 = e0 + off_e[0, j]
                        s1 = e1 + off_e[1, j]
                        s2 = e2 + off_e[2, j]
                        if ((s0 + bias0) | (s1 + bias1) | (s2 + bias2)) >= 0:
                            if counting:
                                count[j, row, col] += 1
                            else:
                                z = np.float32(min(max(z0 + s1 * f1 + s2 * f2, 0.0), 1.0))
                                if z < depth[j, row, col]:
                                    depth[j, row, col] = z
                                    sub_id[j, row, col] = s
                    e0 += a0 * SUBPIXEL
                    e1 += a1 * SUBPIXEL
                    e2 += a2 * SUBPIXEL


# --------------------------------------------------------------------------------------
# Stage 6: resolve the visibility buffer
# --------------------------------------------------------------------------------------


@njit(cache=True, parallel=True)
def _resolve(sub_id, sub_v, sub_orig, n_vertices, fx, fy, fq, vb, ox0, oy0, triangle, bary):
    """Triangle ids per sample and perspective-correct barycentrics at sample 0."""
    n_samples, height, width = sub_id.shape
    want_bary = bary.size > 0
    for row in prange(height):
        for col in range(width):
            for j in range(n_samples):
                s = sub_id[j, row, col]
                triangle[j, row, col] = sub_orig[s] if s >= 0 else -1
            if not want_bary:
                continue
            s = sub_id[0, row, col]
            if s < 0:
                bary[row, col, :] = np.nan
                continue
            px = col * SUBPIXEL + HALF_PIXEL + ox0
            py = row * SUBPIXEL + HALF_PIXEL + oy0
            i0, i1, i2 = sub_v[s, 0], sub_v[s, 1], sub_v[s, 2]
            # screen-space barycentrics, exact in integers, then divided by w
            l0 = (fx[i2] - fx[i1]) * (py - fy[i1]) - (fy[i2] - fy[i1]) * (px - fx[i1])
            l1 = (fx[i0] - fx[i2]) * (py - fy[i2]) - (fy[i0] - fy[i2]) * (px - fx[i2])
            l2 = (fx[i1] - fx[i0]) * (py - fy[i0]) - (fy[i1] - fy[i0]) * (px - fx[i0])
            c0, c1, c2 = l0 * fq[i0], l1 * fq[i1], l2 * fq[i2]
            total = c0 + c1 + c2
            if i0 < n_vertices:  # an unclipped triangle: its corners are the unit vectors
                bary[row, col, 0] = c0 / total
                bary[row, col, 1] = c1 / total
                bary[row, col, 2] = c2 / total
            else:  # a clipped fan: each corner carries barycentrics of the original
                for k in range(3):
                    v = (
                        c0 * vb[i0 - n_vertices, k]
                        + c1 * vb[i1 - n_vertices, k]
                        + c2 * vb[i2 - n_vertices, k]
                    )
                    bary[row, col, k] = v / total


# --------------------------------------------------------------------------------------
# The public function
# --------------------------------------------------------------------------------------


def guard_band(width: int, height: int) -> tuple[float, float]:
    """Guard-band half-widths (gx, gy) in NDC: clip space keeps ``|x| <= gx w``."""
    return WINDOW_LIMIT * 2.0 / width - 1.0, WINDOW_LIMIT * 2.0 / height - 1.0


def sample_offsets(samples: int) -> tuple[np.ndarray, np.ndarray]:
    """Sample offsets from the pixel centre in fixed-point units (1/256 pixel), x and y."""
    pos = np.array(SAMPLE_POSITIONS[samples], dtype=np.int64) * (SUBPIXEL // 16)
    return np.ascontiguousarray(pos[:, 0]), np.ascontiguousarray(pos[:, 1])


def _prepare(clip, faces, width, height, samples, cull):
    """Clip, project and set up; returns the arrays the tile kernel needs."""
    gx, gy = guard_band(width, height)
    n = len(clip)
    fx = np.zeros(n, np.int64)
    fy = np.zeros(n, np.int64)
    fz = np.zeros(n, np.float64)
    fq = np.zeros(n, np.float64)
    code = np.zeros(n, np.int32)
    _project_vertices(clip, width, height, gx, gy, fx, fy, fz, fq, code)
    status = np.empty(len(faces), np.int8)
    _classify(faces, code, status)
    vx, vy, vz, vq, vb, clip_v, clip_orig, nsub = _clip_triangles(
        clip, faces, code, status, width, height, gx, gy
    )
    per_tri = np.where(status == 1, 1, nsub).astype(np.int64)
    offset = np.zeros(len(faces) + 1, np.int64)
    np.cumsum(per_tri, out=offset[1:])
    clip_first = np.zeros(len(faces), np.int64)
    clip_first[status == 2] = np.cumsum(nsub[status == 2]) - nsub[status == 2]
    sub_v = np.empty((offset[-1], 3), np.int32)
    sub_orig = np.empty(offset[-1], np.int32)
    _gather_subtriangles(faces, status, offset, n, clip_v, clip_first, sub_v, sub_orig)
    fx, fy = np.concatenate([fx, vx]), np.concatenate([fy, vy])
    fz, fq = np.concatenate([fz, vz]), np.concatenate([fq, vq])
    ox, oy = sample_offsets(samples)
    bbox = np.empty((len(sub_v), 4), np.int32)
    max_offset = int(max(np.abs(ox).max(), np.abs(oy).max()))
    _setup(sub_v, fx, fy, CULL_MODES.index(cull), max_offset, width, height, bbox)
    stats = {
        "triangles": len(faces),
        "clipped": int(np.count_nonzero(status == 2)),
        "dropped": int(np.count_nonzero(status == 0)),
        "sub_triangles": len(sub_v),
        "drawn": int(np.count_nonzero(bbox[:, 0] >= 0)),
    }
    return sub_v, sub_orig, fx, fy, fz, fq, vb, bbox, ox, oy, n, stats


def _run_tiles(prepared, width, height, depth, sub_id, count):
    sub_v, _, fx, fy, fz, _, _, bbox, ox, oy, _, stats = prepared
    tiles_x, tiles_y = -(-width // TILE), -(-height // TILE)
    start, items = _bin(bbox, tiles_x, tiles_y)
    stats["tile_entries"] = len(items)
    t = time.perf_counter()
    with numba.parallel_chunksize(1):
        _raster_tiles(
            start, items, sub_v, fx, fy, fz, bbox, ox, oy, tiles_x, width, height,
            depth, sub_id, count,
        )  # fmt: skip
    return time.perf_counter() - t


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


def _validate_cull(cull: str) -> None:
    if cull not in CULL_MODES:
        raise ValueError(f"cull must be one of {', '.join(CULL_MODES)}, got {cull!r}")


def rasterize(
    clip: np.ndarray,
    faces: np.ndarray,
    width: int,
    height: int,
    samples: int = 1,
    cull: str = "none",
    bary: bool = True,
    threads: int | None = None,
) -> RasterResult:
    """Rasterize triangles given in clip space into a visibility buffer.

    Parameters: ``clip`` (N, 4) clip-space positions (OpenGL convention), ``faces`` (M, 3)
    vertex indices, the target size in pixels, ``samples`` in {1, 2, 4, 8} (MSAA with the
    Direct3D standard positions), ``cull`` "none" | "back" | "front" (front faces are
    counter-clockwise in NDC), ``bary=False`` for depth-only work (no barycentrics),
    ``threads`` to run on fewer Numba threads (the output is identical for any count).
    """
    width, height, samples = _validate_size(width, height, samples)
    _validate_cull(cull)
    clip, faces = _validate_geometry(clip, faces)
    timings: dict[str, float] = {}
    with _Threads(threads):
        t0 = time.perf_counter()
        prepared = _prepare(clip, faces, width, height, samples, cull)
        t1 = time.perf_counter()
        depth = np.ones((samples, height, width), np.float32)
        sub_id = np.full((samples, height, width), -1, np.int32)
        timings["raster"] = _run_tiles(
            prepared, width, height, depth, sub_id, np.zeros((0, 0, 0), np.int32)
        )
        t2 = time.perf_counter()
        timings["setup"] = t1 - t0
        timings["bin"] = t2 - t1 - timings["raster"]
        sub_v, sub_orig, fx, fy, _, fq, vb, _, ox, oy, n, stats = prepared
        triangle = np.empty_like(sub_id)
        bary_buf = np.empty((height, width, 3) if bary else (0, 0, 3), np.float32)
        _resolve(sub_id, sub_v, sub_orig, n, fx, fy, fq, vb, ox[0], oy[0], triangle, bary_buf)
        timings["resolve"] = time.perf_counter() - t2
    if samples == 1:
        depth, triangle = depth[0], triangle[0]
    return RasterResult(depth, triangle, bary_buf if bary else None, samples, timings, stats)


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
    """
    width, height, samples = _validate_size(width, height, samples)
    _validate_cull(cull)
    clip, faces = _validate_geometry(clip, faces)
    with _Threads(threads):
        prepared = _prepare(clip, faces, width, height, samples, cull)
        count = np.zeros((samples, height, width), np.int32)
        empty_f = np.zeros((0, 0, 0), np.float32)
        empty_i = np.zeros((0, 0, 0), np.int32)
        _run_tiles(prepared, width, height, empty_f, empty_i, count)
    return count[0] if samples == 1 else count


def warm_up() -> float:
    """Compile (or load from the cache) every kernel; returns the seconds it took."""
    t = time.perf_counter()
    clip = np.array([[-1, -1, 0, 1], [1, -1, 0, 1], [0, 1, 2, 1]], np.float64)
    faces = np.array([[0, 1, 2]], np.int32)
    rasterize(clip, faces, 4, 4)
    coverage_count(clip, faces, 4, 4)
    return time.perf_counter() - t
