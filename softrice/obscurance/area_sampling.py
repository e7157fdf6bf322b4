"""Area sampling: volumetric obscurance from the mean and spread of the footprint's depths.

Seed notes section 3 (Loos and Sloan, I3D 2010, "area sampling"); lesson 14. Line sampling
reads many depths per pixel. Area sampling reads one *statistical description* of the depths
under the sphere's screen footprint instead, as variance shadow maps do: mipmaps of the view
depth ``z`` and of ``z^2`` give, in one trilinear lookup, the footprint's mean ``mu`` and
standard deviation ``sigma``. The depths are then assumed uniform on
``[mu - h, mu + h]``, ``h = spread * sigma``.

The obscurance is the occupied fraction of the central chord ``[z_a, z_b] = [d - R, d + R]``
through the sphere (``d`` the pixel's view depth, ``R`` the sphere radius). A point of the
chord at depth ``z`` is occupied where the depth buffer is in front of it, which for the
uniform model happens with the linear ramp ``P(Z < z) = clamp((z - mu + h) / (2 h), 0, 1)``.
The seed's term integrates that ramp over a piece ``[z0, z1]`` of the chord::

    V_c(z0, z1, a, b) = a (z1^2 - z0^2) / 2 + b (z1 - z0),   a z + b = ramp,

(the slide writes ``a = -1/(2 sigma)``, ``b = -a (mu + sigma)``, i.e. ``h = sigma``, in GL view
space, where view z = -depth: there ``a z + b = (mu + sigma - z) / (2 sigma) = P(Z > z)`` is
the same occupancy ramp, as a test checks). Here the chord is
split where the ramp saturates (0 in front of ``mu - h``, 1 behind ``mu + h``) and the
saturated parts count fully, so

    O = coverage * (1 / (2R)) * int_{z_a}^{z_b} ramp(z) dz
      = coverage * E_Z[clamp((z_b - Z) / (2R), 0, 1)]       (the same number, by Fubini).

The second form is evaluated: the mean of a piecewise linear function over ``[mu - h,
mu + h]`` is the length-weighted mean of its value at the midpoints of its linear pieces,
which has no cancellation and gives the step function's value
``clamp((z_b - mu) / (2R), 0, 1)`` exactly when ``sigma -> 0`` (a flat camera-facing
footprint, where the slide's ``a = -1/(2 sigma)`` divides by zero).

``spread``: a uniform distribution of standard deviation ``sigma`` has half-width
``sqrt(3) sigma``, not the slide's ``sigma``. Measured on the sushi bar (320 x 180, default
radius, RMSE against ``softrice.reference.exhaustive_obscurance``; a constant 0.5 scores
0.102): spread 1 gives 0.147, ``sqrt(3)`` 0.092 (float32 and float64 alike), so ``SPREAD`` is
``sqrt(3)``. (Modelling ``log z`` or ``-1/z`` as uniform, with the chord's ramp taken linear in the
warped depth, measured worse, 0.095 and 0.099, and was dropped.)

Footprint statistics (shared with ``mbvo``): ``footprint_means`` looks up any set of channels
in their box mip pyramid (``softrice.filtering.generate_mipmaps``) at level
``L = log2(2 r_px) + level_bias`` (a texel of level ``log2(2 r_px)`` is as wide as the disk),
clamped to the pyramid, bilinear within a level, linear between levels ``floor(L)`` and
``floor(L) + 1``. The lookup point is the pixel centre. Box plus bilinear tent of texel width
``T`` has variance ``T^2 / 4`` per axis; the disk with each line weighted by its chord
``v`` has ``0.2 r_px^2``, so ``LEVEL_BIAS = log2(sqrt(0.2)) = -1.16`` matches the two
(``T = 0.89 r_px``). Measured RMSE (as above, spread ``sqrt(3)``): bias 0 -> 0.123, -1 ->
0.096, -1.16 -> 0.092, -2 -> 0.075 (a sharper footprint wins further on this scene; the
default keeps the derived value). A disk narrower than about one pixel reads level 0 at the
pixel's own texel centre: the pixel itself, ``sigma = 0``. A disk wider than the screen
reads the top (1 x 1) level.

Empty texels are open space: depth ``+inf``, behind every chord. A depth of infinity cannot
go into a mipmap, so it is kept out of the moments exactly: every channel is multiplied by a
coverage ``c`` (1 covered, 0 empty) and ``c`` itself is a channel. The lookup returns the
covered fraction and the moments of the covered depths; the empty fraction is a point mass at
``+inf`` with occupancy 0, hence the factor ``coverage`` above. Border texels are clamped
(clamp-to-edge), so a footprint reaching off-screen reuses the border texels (the exact
definition drops the off-screen part; both weight what is on screen).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from numpy.typing import ArrayLike

from softrice.filtering import generate_mipmaps
from softrice.obscurance._common import check_radius, check_view_depth, pixel_radius

#: Half-width of the uniform model in units of sigma: the slide's 1 or the moment-matched
#: sqrt(3). Default: the moment-matched value (measured closer, module docstring).
SPREAD_SLIDE = 1.0
SPREAD_MATCHED = math.sqrt(3.0)
SPREAD = SPREAD_MATCHED
#: Mip level offset: texel width 2 sqrt(0.2) r_px, so the box + bilinear-tent footprint has
#: the variance of the chord-weighted disk (module docstring).
LEVEL_BIAS = math.log2(math.sqrt(0.2))


def _check_level_bias(level_bias: float) -> float:
    b = float(level_bias)
    if not (math.isfinite(b) and -8.0 <= b <= 8.0):
        raise ValueError(f"level_bias must be a number of mip levels in [-8, 8], got {level_bias}")
    return b


def _check_dtype(dtype) -> np.dtype:
    dt = np.dtype(dtype)
    if dt not in (np.float32, np.float64):
        raise ValueError(f"dtype must be float32 or float64, got {dt}")
    return dt


# --------------------------------------------------------------------------- footprint lookup


def mip_level(r_px: np.ndarray, n_levels: int, level_bias: float = 0.0) -> np.ndarray:
    """The fractional mip level ``log2(2 r_px) + level_bias`` clamped to
    ``[0, n_levels - 1]`` (NaN stays)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        level = np.log2(2.0 * np.asarray(r_px, dtype=np.float64)) + level_bias
    return np.where(np.isnan(level), np.nan, np.clip(level, 0.0, n_levels - 1.0))


def _pack(levels: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Levels (h_l, w_l, C) as one (sum h_l w_l, C) array and a table (offset, h_l, w_l)."""
    table = np.zeros((len(levels), 3), np.int64)
    offset = 0
    for k, lv in enumerate(levels):
        table[k] = (offset, lv.shape[0], lv.shape[1])
        offset += lv.shape[0] * lv.shape[1]
    flat = np.concatenate([lv.reshape(-1, lv.shape[2]) for lv in levels], axis=0)
    return np.ascontiguousarray(flat), table


@njit(cache=True, inline="always")
def _bilinear_add(flat, table, k, x, y, weight, acc):
    """acc += weight * bilinear sample of level k at texel coordinates (x, y), clamp to edge."""
    off, h, w = table[k, 0], table[k, 1], table[k, 2]
    x = min(max(x, 0.0), w - 1.0)
    y = min(max(y, 0.0), h - 1.0)
    x0 = min(int(math.floor(x)), w - 1)
    y0 = min(int(math.floor(y)), h - 1)
    x1 = min(x0 + 1, w - 1)
    y1 = min(y0 + 1, h - 1)
    fx = x - x0
    fy = y - y0
    for c in range(flat.shape[1]):
        top = (1.0 - fx) * flat[off + y0 * w + x0, c] + fx * flat[off + y0 * w + x1, c]
        bot = (1.0 - fx) * flat[off + y1 * w + x0, c] + fx * flat[off + y1 * w + x1, c]
        acc[c] += weight * ((1.0 - fy) * top + fy * bot)


@njit(cache=True, parallel=True)
def _lookup_kernel(flat, table, level, out):
    height, width = level.shape
    n_ch = flat.shape[1]
    for i in prange(height):
        acc = np.empty(n_ch, np.float64)
        for j in range(width):
            lv = level[i, j]
            if not (lv == lv):
                for c in range(n_ch):
                    out[i, j, c] = np.nan
                continue
            k0 = int(math.floor(lv))
            t = lv - k0
            for c in range(n_ch):
                acc[c] = 0.0
            for k, wk in ((k0, 1.0 - t), (k0 + 1, t)):
                if wk > 0.0:
                    # pixel centre (j + 0.5, i + 0.5) in level k's texel coordinates
                    x = (j + 0.5) * table[k, 2] / width - 0.5
                    y = (i + 0.5) * table[k, 1] / height - 0.5
                    _bilinear_add(flat, table, k, x, y, wk, acc)
            for c in range(n_ch):
                out[i, j, c] = acc[c]


def footprint_means(
    channels: np.ndarray, r_px: np.ndarray, dtype=np.float64, level_bias: float = LEVEL_BIAS
) -> tuple[np.ndarray, np.ndarray]:
    """Trilinear mipmap lookup of ``channels`` (H, W, C) over disks of radius ``r_px`` (H, W).

    The pyramid is built with ``generate_mipmaps`` and stored in ``dtype`` (the precision a
    GPU texture would have); the interpolation is done in float64 and rounded to ``dtype``.
    Returns ``(means (H, W, C) dtype, level (H, W) float64)``; NaN where ``r_px`` is NaN.
    """
    dt = _check_dtype(dtype)
    ch = np.asarray(channels)
    r_px = np.asarray(r_px, dtype=np.float64)
    if ch.ndim != 3 or ch.shape[:2] != r_px.shape:
        raise ValueError(
            f"channels must be (H, W, C) matching r_px {r_px.shape}, got shape {ch.shape}"
        )
    levels = generate_mipmaps(np.ascontiguousarray(ch.astype(dt)))
    flat, table = _pack(levels)
    level = mip_level(r_px, len(levels), _check_level_bias(level_bias))
    out = np.empty(ch.shape, np.float64)
    _lookup_kernel(flat.astype(np.float64), table, np.ascontiguousarray(level), out)
    return out.astype(dt), level


#: Depth warps ``g(z)`` the statistics can be taken of (all increasing in z): the seed's
#: view depth, its logarithm, and ``-1/z``, which is affine in screen position on any plane.
WARPS = ("depth", "log", "reciprocal")


def warp_depth(z, warp: str):
    """``g(z)`` for ``warp`` in ``WARPS`` (float64): ``z``, ``log z`` or ``-1 / z``."""
    z = np.asarray(z, dtype=np.float64)
    if warp == "depth":
        return z
    if warp == "log":
        return np.log(z)
    if warp == "reciprocal":
        return -1.0 / z
    raise ValueError(f"warp must be one of {WARPS}, got {warp!r}")


def unwarp_depth(g, warp: str):
    """Inverse of :func:`warp_depth` for any real ``g`` (``reciprocal``: ``g >= 0`` is
    beyond infinity, returned as ``+inf``)."""
    g = np.asarray(g, dtype=np.float64)
    if warp == "depth":
        return g
    if warp == "log":
        with np.errstate(over="ignore"):
            return np.exp(g)
    if warp == "reciprocal":
        with np.errstate(divide="ignore"):
            return np.where(g < 0, -1.0 / np.minimum(g, -np.finfo(np.float64).tiny), np.inf)
    raise ValueError(f"warp must be one of {WARPS}, got {warp!r}")


@dataclass
class FootprintStats:
    """Per-pixel statistics of the warped depths ``g(z)`` under the sphere's footprint."""

    mu: np.ndarray  #: mean of g(z) over the covered texels (metres for warp="depth")
    sigma: np.ndarray  #: their standard deviation (>= 0)
    coverage: np.ndarray  #: covered fraction of the footprint, in (0, 1]
    level: np.ndarray  #: the fractional mip level read, log2(2 r_px) clamped (float64)


def footprint_stats(
    view_depth: ArrayLike,
    radius: float,
    fov_y: float,
    *,
    warp: str = "depth",
    level_bias: float = LEVEL_BIAS,
    dtype=np.float64,
) -> FootprintStats:
    """Mean, standard deviation and coverage of ``g(view depth)`` (``warp``) under each
    pixel's sphere footprint, from mipmaps of ``(c, c g, c g^2)`` (module docstring). NaN
    where empty. ``dtype`` is the storage and arithmetic precision (float32 loses ``sigma``
    to the cancellation in ``E g^2 - mu^2`` once ``sigma / |mu|`` is below about 1e-3)."""
    dt = _check_dtype(dtype)
    d = check_view_depth(view_depth)
    r_px = pixel_radius(d, check_radius(radius), fov_y)
    covered = ~np.isnan(d)
    # channels in dt arithmetic, so a one-texel footprint has E g^2 == mu * mu: sigma = 0
    g = np.where(covered, warp_depth(np.where(covered, d, 1.0), warp), 0.0).astype(dt)
    c = covered.astype(dt)
    m, level = footprint_means(np.stack([c, c * g, c * g * g], axis=-1), r_px, dt, level_bias)
    with np.errstate(divide="ignore", invalid="ignore"):
        mu = m[..., 1] / m[..., 0]
        var = m[..., 2] / m[..., 0] - mu * mu
    sigma = np.sqrt(np.maximum(var, 0)).astype(dt)
    empty = np.isnan(d)
    return FootprintStats(
        mu=np.where(empty, np.nan, mu).astype(dt),
        sigma=np.where(empty, np.nan, sigma).astype(dt),
        coverage=np.where(empty, np.nan, m[..., 0]).astype(dt),
        level=level,
    )


# --------------------------------------------------------------------------- the V_c term


def uniform_ramp_mean(d, radius, lo, hi):
    """``E[clamp((d - Z) / (2 R) + 1/2, 0, 1)]`` for ``Z`` uniform on ``[lo, hi]`` (arrays):
    the occupied fraction of the chord ``[d - R, d + R]`` behind a surface at depth ``Z``.

    The ramp is linear on three pieces (1 before ``d - R``, falling, 0 after ``d + R``); its
    mean over ``[lo, hi]`` is the length-weighted mean of its values at the midpoints of the
    parts of ``[lo, hi]`` on each piece. ``hi == lo`` gives the ramp at ``lo``. Written around
    ``d`` so that a radius below the rounding of ``d`` (float32) still gives 1/2 at ``Z = d``.
    """
    one = np.ones((), dtype=np.result_type(d, lo))
    two_r = 2 * radius
    z_a = d - radius
    z_b = d + radius
    width = hi - lo
    total = np.zeros_like(width)
    point = width <= 0
    safe = np.where(point, one, width)
    for a, b in ((-np.inf, z_a), (z_a, z_b), (z_b, np.inf)):
        p0 = np.clip(lo, a, b)
        p1 = np.clip(hi, a, b)
        mid = 0.5 * (p0 + p1)
        total = total + (p1 - p0) / safe * np.clip((d - mid) / two_r + 0.5, 0, 1)
    at_point = np.clip((d - lo) / two_r + 0.5, 0, 1)
    return np.where(point, at_point, total)


def area_sampling(
    view_depth: ArrayLike,
    radius: float,
    fov_y: float,
    *,
    spread: float = SPREAD,
    level_bias: float = LEVEL_BIAS,
    dtype=np.float64,
) -> np.ndarray:
    """Area-sampled volumetric obscurance (H, W) float32 in [0, 1], NaN where empty.

    ``spread``: half-width of the uniform model in units of ``sigma`` (default ``SPREAD``).
    ``level_bias``: added to the mip level ``log2(2 r_px)`` (default ``LEVEL_BIAS``).
    ``dtype``: precision of the mipmaps and of the arithmetic.
    """
    spread = float(spread)
    if not (math.isfinite(spread) and spread >= 0):
        raise ValueError(f"spread must be a finite number >= 0 (sigmas), got {spread}")
    dt = _check_dtype(dtype)
    d = check_view_depth(view_depth)
    r = check_radius(radius)
    st = footprint_stats(d, r, fov_y, level_bias=level_bias, dtype=dt)
    h = (dt.type(spread) * st.sigma).astype(dt)
    with np.errstate(invalid="ignore"):
        o = st.coverage * uniform_ramp_mean(d.astype(dt), dt.type(r), st.mu - h, st.mu + h)
        o = np.clip(o, 0, 1)
    return np.where(np.isnan(d), np.nan, o).astype(np.float32)
