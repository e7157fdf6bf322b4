"""Area sampling: volumetric obscurance from the mean and spread of the footprint's depths.

Loos and Sloan, I3D 2010, "area sampling" (docs/techniques.md); lesson 14. Line sampling
reads many depths per pixel. Area sampling reads one *statistical description* of the depths
under the sphere's screen footprint instead, as variance shadow maps do: box means of the
view depth ``z`` and of ``z^2`` over the footprint, read in constant time per pixel from
summed-area tables (or mipmaps, ``footprint``, below), give its mean ``mu`` and standard
deviation ``sigma``. The depths are then assumed uniform on ``[mu - h, mu + h]``,
``h = spread * sigma``.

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
``sqrt(3) sigma``, not the slide's ``sigma``; ``SPREAD`` is the moment-matched ``sqrt(3)``,
which measures closer to the exact integral with either footprint (``benchmarks/RESULTS.md``,
``python benchmarks/obscurance.py --sweep``).

Footprint statistics (shared with ``mbvo``): ``footprint_means`` averages any set of channels
over a footprint of the sphere's disk, in one of two ways (``footprint``):

``"sat"`` (default): the exact mean over a *square centred on the pixel centre* of
half-width ``a = SAT_HALF_WIDTH * r_px``, clipped to the screen (the off-screen part is
dropped, as in the exact definition), from summed-area tables (Crow, SIGGRAPH 1984; Hensley
et al., "Fast summed-area table generation and its applications", Eurographics 2005;
Lauritzen, "Summed-area variance shadow maps", GPU Gems 3 ch. 8). A table entry ``S[y, x]``
is the sum of the texels above and left of ``(x, y)``; a rectangle of whole texels is the
sum of four entries ``S[y1, x1] - S[y0, x1] - S[y1, x0] + S[y0, x0]``. A fractional ``a`` is
exact too: the square is cut into 3 x 3 rectangles (the whole texels, the partly covered
edge rows and columns, the corner texels), each weighted by the fraction of its texels the
square covers (``box_means``). The half-width is derived like the mip bias below: a square of
half-width ``a`` has per-axis variance ``a^2 / 3``, the disk with each line weighted by its
chord ``v`` has ``0.2 r_px^2``, so ``a = sqrt(0.6) r_px = 0.775 r_px``. ``a <= 1/2`` (a disk
narrower than about 0.65 px) reads the pixel's own texel: ``sigma = 0``.

Precision: a table entry sums up to ``H W`` texels (for ``z^2`` on a frame reaching 1000 m,
~3e9), and the difference of four float64 entries keeps only ``eps * 3e9 ~ 7e-7`` absolute,
more than the variance of a nearly flat footprint at 100 m (1e-8 m^2 for 0.1 mm bumps). So the
tables are built in float64 whatever ``dtype`` and stored as double-double numbers (``hi +
lo``, each sum kept exact by Knuth's TwoSum, ~106 bits), and what is rounded to float64 is
each rectangle's sum minus ``n v`` (``n`` texels times the pixel's own value ``v``, exact
by Dekker's TwoProduct): the deviations from the pixel, which are small where the footprint
is nearly flat and exactly 0 where it is flat (so a camera-facing plane still gets
``sigma = 0`` and ``O = 0.5`` exactly). A test holds ``sigma`` of 1e-4 m bumps at 100 m,
next to a 1000 m wall, to 1e-3 of a float64 two-pass sum, which plain float64 tables (with or
without a global offset) miss. The channels are rounded to ``dtype`` before (the precision of
the texture they would be rendered to) and the means after.

``sums="fixed"`` (``box_means``; MBVO's default, whose channels lie in [0, 1]) builds the
tables in int64 fixed point instead: each channel is scaled by a power of two (exact) so its
peak magnitude is below ``2^F``, ``F = fixed_point_bits(H, W)`` (41 at 1280 x 720), and
rounded to an integer; sums and box differences of integers are exact, and ``F`` is small
enough that no sum leaves int64. Each rectangle's deviation from the pixel is again exact
(0 on a flat footprint) and rounded to float64 once, so a mean is off by at most half a step,
``2^(e-F-1)`` for a peak below ``2^e``, i.e. at most ``2^-F`` of the channel's peak
(``2^-41`` at 1280 x 720; a peak of exactly 1 has ``e = 1``), plus float64 rounding (tests
hold the means to that against exact rational box means at odd sizes, and a texel read alone
to half a step exactly). A channel whose peak is below ``2^(F - 1023)``, whose scale would
leave float64, is summed in double-double. Half the table's bytes of the double-double pair,
and integer adds: the box lookups, which are bound by reading 16 table entries per pixel,
take about half the time (``python benchmarks/mbvo_sums.py``). Area sampling keeps
double-double: its ``z^2`` channel in square metres spans a far wider range than MBVO's
channels in [0, 1], and a step of its peak would swamp the variance of a nearly flat
footprint far away (the test of 1e-4 m bumps at 100 m above).

``"mip"`` (the seed's method): one trilinear lookup in the channels' box mip pyramid
(``softrice.shadows.filtering.generate_mipmaps``, stored in ``dtype``; Williams, "Pyramidal
parametrics", SIGGRAPH 1983) at level ``L = log2(2 r_px) + level_bias`` (a texel of level
``log2(2 r_px)`` is as wide as the disk), clamped to the pyramid, bilinear within a level,
linear between levels ``floor(L)`` and ``floor(L) + 1``, at the pixel centre. Box plus
bilinear tent of texel width ``T`` has variance ``T^2 / 4`` per axis, so ``LEVEL_BIAS =
log2(sqrt(0.2)) = -1.16`` matches the disk (``T = 0.89 r_px``; the linear blend of two levels
widens it further between integer levels, which this derivation ignores). A disk narrower
than about one pixel reads level 0 (the pixel itself, ``sigma = 0``); one wider than the
screen the top (1 x 1) level; beyond the first and last texel centres the border texel is
held (clamp-to-edge).

*Where a mip texel is.* A level of odd size folds its leftover row or column into its last
texel (``generate_mipmaps``), so level ``k``'s texels are ``2^k`` pixels wide except the last,
which is wider, and the level does not cover the screen in equal steps. Bilinear filtering
must interpolate between where the texels really are: the *centre* of a texel is the mean
position of the pixels it averages (the mean of a linear ramp over the texel is the ramp
there), which is the mipmap of the pixel coordinate itself (``mip_texel_centres``). The lookup
interpolates between the two centres around the pixel centre, so it returns a linear ramp's
value at the pixel at any frame size. (A GPU sampler places level ``k``'s texels uniformly,
``w_k`` per screen width, which is right only where ``2^k`` divides the size: of 720 rows,
level 5 has 21 texels of 32 rows and a last one of 48, and uniform steps of 720 / 22 rows
drift from the true centres by most of half a texel. The tests check the ramp and a
brute-force lookup at odd and even sizes.)

The mip footprint's own artefact, at any size: the bilinear interpolation of block means adds
the variance *between* the blocks, ``t (1 - t) (mu_1 - mu_0)^2`` for weight ``t``, which is 0
where the pixel sits on a coarse texel centre and largest half-way, so ``sigma`` varies
periodically with the pixel's position in the level's texel grid (bands of period ``2^L`` on
grazing floors), and the footprint is symmetric about the pixel only on a texel centre. The
summed-area square is centred on every pixel and grows smoothly with ``r_px``. The tests
check it: on a plane seen at an angle the largest second difference of ``O`` down the screen
stays below 4 x that of the exact integral for sat and exceeds it for mip. Error and time of
both footprints on the sushi bar: ``benchmarks/RESULTS.md``.

Empty texels are open space: depth ``+inf``, behind every chord. A depth of infinity cannot
be averaged, so it is kept out of the moments exactly: every channel is multiplied by a
coverage ``c`` (1 covered, 0 empty) and ``c`` itself is a channel. The lookup returns the
covered fraction and the moments of the covered depths; the empty fraction is a point mass at
``+inf`` with occupancy 0, hence the factor ``coverage`` above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from numpy.typing import ArrayLike

from softrice import parallel, validation
from softrice.obscurance._common import check_radius, check_view_depth, pixel_radius
from softrice.parallel import borrow, claim
from softrice.shadows.filtering import generate_mipmaps

#: Half-width of the uniform model in units of sigma: the slide's 1 or the moment-matched
#: sqrt(3). Default: the moment-matched value (measured closer, module docstring).
SPREAD_SLIDE = 1.0
SPREAD_MATCHED = math.sqrt(3.0)
SPREAD = SPREAD_MATCHED
#: Mip level offset: texel width 2 sqrt(0.2) r_px, so the box + bilinear-tent footprint has
#: the variance of the chord-weighted disk (module docstring).
LEVEL_BIAS = math.log2(math.sqrt(0.2))
#: How the footprint is looked up: box mip pyramid (trilinear) or summed-area tables.
FOOTPRINTS = ("mip", "sat")
FOOTPRINT = "sat"
#: How the summed-area tables sum (``box_means``): double-double floats or int64 fixed point.
SUMS = ("double-double", "fixed")
#: Half-width of the summed-area square in units of r_px: a square of half-width a has the
#: per-axis variance a^2 / 3 of the chord-weighted disk's 0.2 r_px^2 (module docstring).
SAT_HALF_WIDTH = math.sqrt(0.6)


# --------------------------------------------------------------------------- footprint lookup


def mip_level(r_px: ArrayLike, n_levels: int, level_bias: float = 0.0) -> np.ndarray:
    """The fractional mip level a disk of radius ``r_px`` reads: ``log2(2 r_px) + level_bias``.

    Parameters
    ----------
    r_px : array_like
        Disk radii in pixels (NaN where the pixel is empty).
    n_levels : int
        Levels of the pyramid; the level is clamped to ``[0, n_levels - 1]``.
    level_bias : float
        Added to ``log2(2 r_px)``, the level whose texels are as wide as the disk
        (``LEVEL_BIAS`` matches the footprint's variance to the disk's, module docstring).

    Returns
    -------
    numpy.ndarray
        float64 levels of ``r_px``'s shape, NaN where ``r_px`` is NaN.

    References
    ----------
    Williams, "Pyramidal parametrics", SIGGRAPH 1983 (level = log2 of the footprint's
    width in texels).

    Examples
    --------
    >>> mip_level([0.25, 4.0, 1e6], n_levels=8).tolist()
    [0.0, 3.0, 7.0]
    """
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


def mip_texel_centres(n: int, n_levels: int) -> list[np.ndarray]:
    """Where each mip texel sits along one screen axis: its centre in pixels, per level.

    A texel of ``generate_mipmaps`` is a weighted mean of level-0 pixels, so the mean of a
    linear ramp over it is the ramp at the weighted mean position of its pixels: its
    *centre*. The centres are therefore the mipmap of the pixel coordinate itself,
    ``x = j + 1/2``, each axis on its own (the pyramid's blocks are products of a row range
    and a column range): a texel's centre is the mean of the centres of the 2 texels below
    it, or of 3 for the last texel of an odd-sized level, which also takes the row (column)
    left over; a level of 1 texel stays 1. A block of ``2^k`` pixels has its centre in the
    middle; a last texel that folded a leftover in lies further out. (Computed with NumPy;
    a test checks it against ``generate_mipmaps`` of the coordinate.)

    Parameters
    ----------
    n : int
        Pixels along the axis (the image's width or height), >= 1.
    n_levels : int
        Levels of the image's pyramid (``len(generate_mipmaps(image))``), at least
        ``1 + floor(log2(n))``: the axis keeps one texel once it has reached 1 while the
        other axis is still halving.

    Returns
    -------
    list of numpy.ndarray
        ``n_levels`` increasing float64 arrays, the ``k``-th of length ``w_k`` (the level's
        size along this axis), in pixels from the screen's edge.

    References
    ----------
    Williams, "Pyramidal parametrics", SIGGRAPH 1983 (the mip pyramid); the OpenGL 4.6
    specification, section 8.14.4 (level sizes ``max(1, floor(w / 2))``).

    Examples
    --------
    >>> [c.tolist() for c in mip_texel_centres(5, 3)]
    [[0.5, 1.5, 2.5, 3.5, 4.5], [1.0, 3.5], [2.25]]
    """
    validation.integer(n, "n", 1)
    if n_levels < int(n).bit_length():
        raise ValueError(
            f"n_levels must be >= {int(n).bit_length()} (1 + floor(log2 n)) for {n} pixels, "
            f"got {n_levels!r}"
        )
    centres = [np.arange(n, dtype=np.float64) + 0.5]
    while len(centres) < n_levels:
        c = centres[-1]
        m = max(1, c.size // 2)
        nxt = 0.5 * (c[0 : 2 * m : 2] + c[1 : 2 * m : 2]) if c.size > 1 else c.copy()
        if c.size > 1 and c.size % 2:  # the leftover joins the last block: 3 equal weights
            nxt[-1] = c[-3:].mean()
        centres.append(nxt)
    return centres


def _interpolation_weights(centres: list[np.ndarray], n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per level ``k`` and pixel ``j``: the texel ``t[k, j]`` and weight ``f[k, j]`` such that
    ``(1 - f) texel[t] + f texel[t + 1]`` interpolates linearly between the texel centres
    around the pixel centre ``j + 1/2`` (clamped to the first and last texel: clamp-to-edge).
    """
    p = np.arange(n) + 0.5
    t = np.zeros((len(centres), n), np.int64)
    f = np.zeros((len(centres), n))
    for k, c in enumerate(centres):
        if c.size == 1:
            continue
        t[k] = np.clip(np.searchsorted(c, p, side="right") - 1, 0, c.size - 2)
        f[k] = np.clip((p - c[t[k]]) / (c[t[k] + 1] - c[t[k]]), 0.0, 1.0)
    return t, f


@njit(cache=True, inline="always")
def _bilinear_add(flat, table, k, x0, fx, y0, fy, weight, acc):
    """acc += weight * (bilinear weights (fx, fy) of texels x0, x0 + 1 and y0, y0 + 1 of
    level k), the second texel clamped to the level's last."""
    off, h, w = table[k, 0], table[k, 1], table[k, 2]
    x1 = min(x0 + 1, w - 1)
    y1 = min(y0 + 1, h - 1)
    for c in range(flat.shape[1]):
        top = (1.0 - fx) * flat[off + y0 * w + x0, c] + fx * flat[off + y0 * w + x1, c]
        bot = (1.0 - fx) * flat[off + y1 * w + x0, c] + fx * flat[off + y1 * w + x1, c]
        acc[c] += weight * ((1.0 - fy) * top + fy * bot)


@njit(**parallel.KERNEL)
def _lookup_kernel(queue, flat, table, level, tx, fx, ty, fy, out):
    """The trilinear lookup of every pixel into ``out``, rows claimed from ``queue``."""
    flat, table, level = borrow(flat), borrow(table), borrow(level)
    tx, fx, ty = borrow(tx), borrow(fx), borrow(ty)
    fy, out = borrow(fy), borrow(out)
    height, width = level.shape
    n_ch = flat.shape[1]
    acc = np.empty(n_ch, np.float64)
    while True:  # a block is one row of pixels
        i = claim(queue)
        if i >= height:
            return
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
                    _bilinear_add(flat, table, k, tx[k, j], fx[k, j], ty[k, i], fy[k, i], wk, acc)
            for c in range(n_ch):
                out[i, j, c] = acc[c]


def _mip_means(ch: np.ndarray, r_px: np.ndarray, bias: float) -> tuple[np.ndarray, np.ndarray]:
    """Trilinear lookup (float64) of the channels' pyramid at the level ``mip_level(r_px)``,
    at each pixel centre, between the true texel centres (``mip_texel_centres``); and the
    level read."""
    levels = generate_mipmaps(np.ascontiguousarray(ch))
    flat, table = _pack(levels)
    level = mip_level(r_px, len(levels), bias)
    h, w = ch.shape[:2]
    tx, fx = _interpolation_weights(mip_texel_centres(w, len(levels)), w)
    ty, fy = _interpolation_weights(mip_texel_centres(h, len(levels)), h)
    out = np.empty(ch.shape, np.float64)
    parallel.run(_lookup_kernel, flat.astype(np.float64), table, np.ascontiguousarray(level),
                 tx, fx, ty, fy, out)  # fmt: skip
    return out, level


# --------------------------------------------------------------------------- summed-area table


@njit(cache=True, inline="always")
def _two_sum(a, b):
    """``a + b`` as the float64 ``s`` and its exact rounding error ``e`` (Knuth's TwoSum)."""
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


@njit(cache=True, inline="always")
def _split(a):
    """``a`` as ``a_hi + a_lo``, each half with at most 26 significant bits (Veltkamp's
    split by ``2^27 + 1``)."""
    t = 134217729.0 * a
    a_hi = t - (t - a)
    return a_hi, a - a_hi


@njit(cache=True, inline="always")
def _two_prod(a, a_hi, a_lo, b, b_hi, b_lo):
    """``a * b`` as the float64 ``p`` and its exact rounding error ``e`` (Dekker's product),
    from the factors' halves by :func:`_split` (a factor used many times is split once)."""
    p = a * b
    return p, ((a_hi * b_hi - p) + a_hi * b_lo + a_lo * b_hi) + a_lo * b_lo


@njit(cache=True, inline="always")
def _dd_add(a_hi, a_lo, b_hi, b_lo):
    """Double-double sum ``(a_hi + a_lo) + (b_hi + b_lo)``, renormalised (``|lo| <= ulp/2``)."""
    s, e = _two_sum(a_hi, b_hi)
    e += a_lo + b_lo
    hi = s + e
    return hi, e - (hi - s)


#: Columns per block of the SAT's column pass: a block walks down its columns a row at a
#: time, so it reads memory in order (a block per column would stride by a row).
_SAT_BLOCK = 32


def _sat(channels: np.ndarray, hi: np.ndarray, lo: np.ndarray) -> None:
    """Summed-area table of ``channels`` (H, W, C) into ``hi + lo`` (H + 1, W + 1, C, zeros
    on entry), whose entry ``[y, x]`` is the sum over ``[:y, :x]``, as double-double numbers:
    first the prefix sums of each row (rows in parallel), then those summed down each column
    (blocks of columns in parallel). Each entry is one fixed sequence of operations, whatever
    the thread count."""
    parallel.run(_sat_rows, channels, hi, lo)
    parallel.run(_sat_columns, hi, lo)


@njit(**parallel.KERNEL)
def _sat_rows(queue, channels, hi, lo):
    """The double-double prefix sums along each row claimed from ``queue`` (``_sat``)."""
    channels, hi, lo = borrow(channels), borrow(hi), borrow(lo)
    height, width, n_ch = channels.shape
    while True:
        i = claim(queue)
        if i >= height:
            return
        for j in range(width):  # the channels' running sums side by side (hi[i + 1, 0] = 0)
            for c in range(n_ch):
                hi[i + 1, j + 1, c], lo[i + 1, j + 1, c] = _dd_add(
                    hi[i + 1, j, c], lo[i + 1, j, c], channels[i, j, c], 0.0
                )


@njit(**parallel.KERNEL)
def _sat_columns(queue, hi, lo):
    """The double-double sums down the ``_SAT_BLOCK`` columns of each block claimed from
    ``queue`` (``_sat``)."""
    hi, lo = borrow(hi), borrow(lo)
    rows, columns, n_ch = hi.shape
    while True:
        j0 = 1 + claim(queue) * _SAT_BLOCK
        if j0 >= columns:
            return
        j1 = min(j0 + _SAT_BLOCK, columns)
        for i in range(1, rows):
            for j in range(j0, j1):
                for c in range(n_ch):
                    h, w = _dd_add(hi[i - 1, j, c], lo[i - 1, j, c], hi[i, j, c], lo[i, j, c])
                    hi[i, j, c] = h
                    lo[i, j, c] = w


@njit(cache=True, inline="always")
def _axis_pieces(lo, hi, nodes, weights):
    """Split ``[lo, hi]`` (``hi - lo > 1``, texel units) into the partial texel at ``lo``, the
    whole texels and the partial texel at ``hi``: texel ranges ``[nodes[p], nodes[p + 1])``,
    ``weights[p]`` the covered length of each texel of range ``p``."""
    nodes[0] = math.floor(lo)
    nodes[1] = nodes[0] + 1
    nodes[3] = math.ceil(hi)
    nodes[2] = nodes[3] - 1
    weights[0] = nodes[1] - lo
    weights[1] = 1.0
    weights[2] = hi - nodes[2]


@njit(cache=True, inline="always")
def _square_pieces(i, j, a, height, width, nx, wx, ny, wy):
    """The square of half-width ``a`` around pixel ``(i, j)``'s centre, clipped to the screen,
    as ``_axis_pieces`` along x and y; returns its area."""
    x0, x1 = max(j + 0.5 - a, 0.0), min(j + 0.5 + a, float(width))
    y0, y1 = max(i + 0.5 - a, 0.0), min(i + 0.5 + a, float(height))
    _axis_pieces(x0, x1, nx, wx)
    _axis_pieces(y0, y1, ny, wy)
    return (x1 - x0) * (y1 - y0)


@njit(cache=True, parallel=True)
def _box_kernel(channels, hi, lo, half, out):
    """Mean of ``channels`` over the square ``[j + 1/2 -+ a] x [i + 1/2 -+ a]``
    (``a = half[i, j]``) clipped to the screen, each texel weighted by its covered area;
    ``hi + lo`` is the double-double SAT of ``channels``. The square is cut into 3 x 3
    rectangles of whole texels (corners and edges weighted by their covered fraction); each
    rectangle's sum ``B`` comes from four SAT entries, and what is rounded to float64 is
    ``B - n v`` (``n`` texels, ``v`` the pixel's own value, ``n v`` exact by TwoProd): sums of
    deviations from the pixel, small where the footprint is nearly flat and exactly 0 where
    it is flat. A ``prange`` loop over rows, not a claim kernel (``softrice.parallel``): its
    scratch arrays are read and written for every pixel, and only a prange body's arrays are
    known not to overlap; as a claim kernel it took 1.6x the time (214 against 134 ms at one
    thread on 1280 x 720 x 4 channels, 2026-12-18). Area sampling's double-double sums are
    not in the default frame, whose MBVO uses the fixed-point kernel below."""
    height, width, n_ch = channels.shape
    for i in prange(height):
        nx = np.empty(4, np.int64)
        ny = np.empty(4, np.int64)
        wx = np.empty(3)
        wy = np.empty(3)
        # SAT differences along x at the 4 y nodes (double-double), every channel at once:
        # the channels of a table entry are adjacent in memory
        x_hi = np.empty((4, 3, n_ch))
        x_lo = np.empty((4, 3, n_ch))
        v_hi = np.empty(n_ch)  # the pixel's values, split once for TwoProd
        v_lo = np.empty(n_ch)
        deviation = np.empty(n_ch)
        for j in range(width):
            a = half[i, j]
            if not (a == a):
                for c in range(n_ch):
                    out[i, j, c] = np.nan
                continue
            if a <= 0.5:  # the square lies inside the pixel's own texel
                for c in range(n_ch):
                    out[i, j, c] = channels[i, j, c]
                continue
            area = _square_pieces(i, j, a, height, width, nx, wx, ny, wy)
            for c in range(n_ch):
                v_hi[c], v_lo[c] = _split(channels[i, j, c])
                deviation[c] = 0.0
            for q in range(4):
                for p in range(3):
                    y, x_a, x_b = ny[q], nx[p], nx[p + 1]
                    for c in range(n_ch):
                        x_hi[q, p, c], x_lo[q, p, c] = _dd_add(
                            hi[y, x_b, c], lo[y, x_b, c], -hi[y, x_a, c], -lo[y, x_a, c]
                        )
            for q in range(3):
                for p in range(3):
                    n = float((nx[p + 1] - nx[p]) * (ny[q + 1] - ny[q]))
                    n_hi, n_lo = _split(n)
                    for c in range(n_ch):
                        b_hi, b_lo = _dd_add(
                            x_hi[q + 1, p, c], x_lo[q + 1, p, c], -x_hi[q, p, c], -x_lo[q, p, c]
                        )  # fmt: skip
                        v = channels[i, j, c]
                        nv_hi, nv_lo = _two_prod(n, n_hi, n_lo, v, v_hi[c], v_lo[c])
                        d_hi, d_lo = _dd_add(b_hi, b_lo, -nv_hi, -nv_lo)
                        deviation[c] += wx[p] * wy[q] * (d_hi + d_lo)
            for c in range(n_ch):
                out[i, j, c] = channels[i, j, c] + deviation[c] / area


def fixed_point_bits(height: int, width: int) -> int:
    """Fractional bits ``F`` of the fixed-point tables of an ``height x width`` frame.

    Each channel is scaled by a power of two so its largest magnitude is below ``2^F``
    and rounded to an integer; a table entry then sums at most ``H W < 2^n`` of them
    (``n = (H W).bit_length()``), so with ``F <= 61 - n`` every entry, every rectangle's
    sum ``B`` and every deviation ``B - n v`` stays below ``2^62`` in magnitude: int64 holds
    them all exactly. ``F <= 52`` keeps each texel's integer exact in float64 too.

    Parameters
    ----------
    height, width : int
        The frame's size in pixels, >= 1.

    Returns
    -------
    int
        ``min(52, 61 - (height * width).bit_length())``.

    Examples
    --------
    >>> fixed_point_bits(720, 1280), fixed_point_bits(3, 5)
    (41, 52)
    """
    validation.integer(height, "height", 1)
    validation.integer(width, "width", 1)
    bits = min(52, 61 - (int(height) * int(width)).bit_length())
    if bits < 1:
        raise ValueError(
            f"height * width must be below 2^60 texels for int64 tables, got {height} x {width}"
        )
    return bits


def fixed_point_scales(channels: ArrayLike) -> np.ndarray:
    """The power of two each channel is multiplied by before it is rounded to an integer.

    Parameters
    ----------
    channels : array_like
        (H, W, C) finite real values.

    Returns
    -------
    numpy.ndarray
        (C,) float64 ``2^(F - e_c)``, ``2^e_c`` the smallest power of two above channel
        ``c``'s largest magnitude and ``F = fixed_point_bits(H, W)``: ``x * scale`` is exact
        and below ``2^F`` in magnitude; an all-zero channel gets ``2^F``. A channel whose
        peak is below ``2^(F - 1023)`` would need a scale above float64's range: it gets
        ``inf`` here, and ``box_means(..., sums="fixed")`` sums it in double-double.

    Examples
    --------
    >>> ch = np.zeros((3, 5, 3))
    >>> ch[0, 0] = (1.0, 0.75, -3.0)
    >>> np.log2(fixed_point_scales(ch)).tolist()  # F = 52 for 3 x 5
    [51.0, 52.0, 50.0]
    """
    ch = validation.shaped(validation.real_array(channels, "channels"), "channels", "(H, W, C)")
    if not np.isfinite(ch).all():
        raise ValueError("channels must be finite (H, W, C) values, got NaN or infinity")
    h, w, _ = ch.shape
    with np.errstate(over="ignore"):
        return _scales_of_peaks(np.abs(ch).max(axis=(0, 1)), h, w)


def _scales_of_peaks(peak: np.ndarray, height: int, width: int) -> np.ndarray:
    """``fixed_point_scales`` from the channels' largest magnitudes ``peak`` (C,)."""
    exponent = np.where(peak > 0, np.frexp(peak)[1], 0)  # peak < 2^exponent
    return np.ldexp(1.0, fixed_point_bits(height, width) - exponent)


def _fixed_box_means(channels: np.ndarray, half_width: np.ndarray, peak: np.ndarray) -> np.ndarray:
    """``box_means(channels, half_width, sums="fixed")`` without the input checks, for
    callers that built the channels themselves: (H, W, C) finite float64, C-contiguous;
    ``peak`` (C,) their largest magnitudes (``np.abs(channels).max(axis=(0, 1))``).
    Channels too small for a float64 scale (``fixed_point_scales``) are summed in
    double-double instead."""
    h, w, n_ch = channels.shape
    with np.errstate(over="ignore"):
        scale = _scales_of_peaks(np.asarray(peak, np.float64), h, w)
    tiny = np.isinf(scale)
    scale[tiny] = 1.0  # placeholder: those channels are replaced below
    table = np.zeros((h + 1, w + 1, n_ch), np.int64)
    out = np.empty(channels.shape)
    _fixed_sat(channels, scale, table)
    parallel.run(_fixed_box_kernel, channels, scale, table, half_width, out)
    if tiny.any():
        out[..., tiny] = _double_double_box_means(
            np.ascontiguousarray(channels[..., tiny]), half_width
        )
    return out


def _double_double_box_means(channels: np.ndarray, half_width: np.ndarray) -> np.ndarray:
    """``box_means(channels, half_width)`` without the input checks (as above)."""
    h, w, n_ch = channels.shape
    out = np.empty(channels.shape)
    hi = np.zeros((h + 1, w + 1, n_ch))
    lo = np.zeros((h + 1, w + 1, n_ch))
    _sat(channels, hi, lo)
    _box_kernel(channels, hi, lo, half_width, out)
    return out


@njit(cache=True, inline="always")
def _to_fixed(x, scale):
    """``x * scale`` (exact: a power of two) rounded to the nearest integer, halves up.

    ``y - floor(y)`` is exact, so the comparison with 1/2 is too (``floor(y + 1/2)`` is
    not: ``y + 1/2`` rounds 0.49999999999999994 up to 1)."""
    y = x * scale
    r = math.floor(y)
    if y - r >= 0.5:
        r += 1
    return np.int64(r)


def _fixed_sat(channels: np.ndarray, scale: np.ndarray, table: np.ndarray) -> None:
    """Summed-area table ``table`` (H + 1, W + 1, C, zeros on entry) of the fixed-point
    channels ``_to_fixed(channels, scale)`` in int64: exact integer sums
    (``fixed_point_bits``), so any order of additions gives the same table; rows in
    parallel, then blocks of columns."""
    parallel.run(_fixed_sat_rows, channels, scale, table)
    parallel.run(_fixed_sat_columns, table)


@njit(**parallel.KERNEL)
def _fixed_sat_rows(queue, channels, scale, table):
    """The fixed-point prefix sums along each row claimed from ``queue`` (``_fixed_sat``)."""
    channels, scale, table = borrow(channels), borrow(scale), borrow(table)
    height, width, n_ch = channels.shape
    while True:
        i = claim(queue)
        if i >= height:
            return
        for j in range(width):
            for c in range(n_ch):
                table[i + 1, j + 1, c] = table[i + 1, j, c] + _to_fixed(channels[i, j, c], scale[c])


@njit(**parallel.KERNEL)
def _fixed_sat_columns(queue, table):
    """The sums down the ``_SAT_BLOCK`` columns of each block claimed from ``queue``
    (``_fixed_sat``)."""
    table = borrow(table)
    rows, columns, n_ch = table.shape
    while True:
        j0 = 1 + claim(queue) * _SAT_BLOCK
        if j0 >= columns:
            return
        j1 = min(j0 + _SAT_BLOCK, columns)
        for i in range(1, rows):
            for j in range(j0, j1):
                for c in range(n_ch):
                    table[i, j, c] += table[i - 1, j, c]


@njit(**parallel.KERNEL)
def _fixed_box_kernel(queue, channels, scale, table, half, out):
    """As :func:`_box_kernel` from the int64 table of :func:`_fixed_sat`: each of the
    3 x 3 rectangles' deviation ``B - n v`` from the pixel's fixed-point value ``v`` is an
    exact integer (0 where the footprint is flat), rounded once to float64 and weighted; the
    mean is ``(v + sum of weighted deviations / area) / scale``. Rows of pixels are the
    blocks claimed from ``queue``. One channel at a time, the sums in scalars: scratch
    arrays written in the loop would be reloaded after every store (a serial kernel's
    arrays may alias), which cost a quarter of its time."""
    channels, scale, table = borrow(channels), borrow(scale), borrow(table)
    half, out = borrow(half), borrow(out)
    height, width, n_ch = channels.shape
    nx = np.empty(4, np.int64)
    ny = np.empty(4, np.int64)
    wx = np.empty(3)
    wy = np.empty(3)
    while True:
        i = claim(queue)
        if i >= height:
            return
        for j in range(width):
            a = half[i, j]
            if not (a == a):
                for c in range(n_ch):
                    out[i, j, c] = np.nan
                continue
            if a <= 0.5:  # the square lies inside the pixel's own texel
                for c in range(n_ch):
                    out[i, j, c] = _to_fixed(channels[i, j, c], scale[c]) / scale[c]
                continue
            area = _square_pieces(i, j, a, height, width, nx, wx, ny, wy)
            x0, x1, x2, x3 = nx[0], nx[1], nx[2], nx[3]
            for c in range(n_ch):
                v = _to_fixed(channels[i, j, c], scale[c])
                deviation = 0.0
                for q in range(3):
                    y0, y1 = ny[q], ny[q + 1]
                    for p in range(3):
                        x_a, x_b = (x0, x1) if p == 0 else ((x1, x2) if p == 1 else (x2, x3))
                        rectangle = (table[y1, x_b, c] - table[y1, x_a, c]) - (
                            table[y0, x_b, c] - table[y0, x_a, c]
                        )
                        n = (x_b - x_a) * (y1 - y0)
                        deviation += wx[p] * wy[q] * float(rectangle - n * v)
                out[i, j, c] = (v + deviation / area) / scale[c]


def box_means(
    channels: np.ndarray, half_width: np.ndarray, sums: str = "double-double"
) -> np.ndarray:
    """Exact means of ``channels`` over squares centred on each pixel centre.

    The square of pixel ``(i, j)`` is ``[j + 1/2 - a, j + 1/2 + a] x [i + 1/2 - a,
    i + 1/2 + a]`` with ``a = half_width[i, j]``, clipped to the screen; each texel counts
    with the area of it that the square covers (texel values are constant over the texel,
    as the line sampler's nearest lookups see them). A square that stays inside the pixel's
    own texel (``a <= 1/2``) returns the texel. Computed from summed-area tables, each
    rectangle's sum taken relative to the pixel's value (module docstring).

    Parameters
    ----------
    channels : numpy.ndarray
        (H, W, C) finite values (store empty texels as coverage 0, not as infinity).
    half_width : numpy.ndarray
        (H, W) half-widths in pixels, finite and >= 0, or NaN.
    sums : {"double-double", "fixed"}
        ``"double-double"``: float64 channels summed in double-double (~106 bits, exact
        to the float64 rounding of each deviation). ``"fixed"``: each channel rounded to
        ``fixed_point_bits(H, W)`` bits below its largest magnitude (41 at 1280 x 720) and
        summed exactly in int64, faster; each mean is within half a step, at most ``2^-F``
        of the largest magnitude (plus float64 rounding), of the exact mean (module
        docstring).

    Returns
    -------
    numpy.ndarray
        (H, W, C) float64 means, NaN where ``half_width`` is NaN.

    References
    ----------
    Crow, "Summed-area tables for texture mapping", SIGGRAPH 1984 (a rectangle's sum from
    four table entries); Knuth, TAOCP vol. 2, 4.2.2 (TwoSum); Dekker, "A floating-point
    technique for extending the available precision", 1971 (TwoProduct).

    Examples
    --------
    >>> ramp = np.arange(5.0)[None, :, None].repeat(3, axis=0)  # 3 x 5, value = column
    >>> box_means(ramp, np.full((3, 5), 1.0))[1, :, 0].tolist()  # 2 x 2 squares, clipped
    [0.3333333333333333, 1.0, 2.0, 3.0, 3.6666666666666665]
    >>> box_means(ramp, np.full((3, 5), 1.0), sums="fixed")[1, :, 0].tolist()
    [0.3333333333333333, 1.0, 2.0, 3.0, 3.6666666666666665]
    """
    validation.choice(sums, "sums", SUMS)
    ch = np.ascontiguousarray(channels, dtype=np.float64)
    a = np.ascontiguousarray(half_width, dtype=np.float64)
    if ch.ndim != 3 or ch.shape[:2] != a.shape:
        raise ValueError(
            f"channels must be (H, W, C) matching half_width {a.shape}, got shape {ch.shape}"
        )
    if (a < 0).any() or np.isinf(a).any():
        raise ValueError("half_width must be finite pixels >= 0 (or NaN)")
    if not np.isfinite(ch).all():
        raise ValueError("channels must be finite (store empty texels as coverage 0)")
    if sums == "fixed":
        return _fixed_box_means(ch, a, np.abs(ch).max(axis=(0, 1)))
    return _double_double_box_means(ch, a)


# --------------------------------------------------------------------------- shared entry


def footprint_means(
    channels: np.ndarray,
    r_px: np.ndarray,
    dtype=np.float64,
    level_bias: float = LEVEL_BIAS,
    footprint: str = FOOTPRINT,
    sums: str = "double-double",
) -> tuple[np.ndarray, np.ndarray]:
    """Means of ``channels`` over the footprints of disks of radius ``r_px``.

    Parameters
    ----------
    channels : numpy.ndarray
        (H, W, C) values to average (finite; empty texels as coverage 0).
    r_px : numpy.ndarray
        (H, W) disk radii in pixels, NaN where empty.
    dtype : numpy dtype
        float32 or float64: the channels are rounded to it (the precision a GPU texture
        would have), the sums are float64 and the means are rounded to it.
    level_bias : float
        Mip level offset, ``"mip"`` only (``mip_level``), in [-8, 8].
    footprint : {"sat", "mip"}
        ``"sat"``: the exact mean over the square of half-width ``SAT_HALF_WIDTH * r_px``
        centred on the pixel (``box_means``). ``"mip"``: the trilinear lookup in the box
        mip pyramid (``generate_mipmaps``) between the true texel centres
        (``mip_texel_centres``), at level ``mip_level(r_px, ..., level_bias)``.
    sums : {"double-double", "fixed"}
        How the ``"sat"`` tables sum (``box_means``); ignored by ``"mip"``.

    Returns
    -------
    means : numpy.ndarray
        (H, W, C) in ``dtype``, NaN where ``r_px`` is NaN.
    size : numpy.ndarray
        (H, W) float64: the fractional mip level read (``"mip"``) or the square's
        half-width in pixels (``"sat"``).

    References
    ----------
    Crow, SIGGRAPH 1984 (summed-area tables); Williams, SIGGRAPH 1983 (mip pyramids and
    the trilinear lookup); Loos and Sloan, "Volumetric obscurance", I3D 2010 (the
    footprint's box means).

    Examples
    --------
    >>> y, x = np.mgrid[0:61, 0:97] + 0.5
    >>> ramp = (2.0 * x + y)[..., None]
    >>> means, level = footprint_means(ramp, np.full(x.shape, 6.0), footprint="mip")
    >>> round(float(means[30, 48, 0]), 9), round(float(ramp[30, 48, 0]), 9)
    (127.5, 127.5)
    """
    dt = validation.float_type(dtype)
    validation.choice(footprint, "footprint", FOOTPRINTS)
    validation.choice(sums, "sums", SUMS)
    ch = np.asarray(channels)
    r_px = np.asarray(r_px, dtype=np.float64)
    if ch.ndim != 3 or ch.shape[:2] != r_px.shape:
        raise ValueError(
            f"channels must be (H, W, C) matching r_px {r_px.shape}, got shape {ch.shape}"
        )
    bias = validation.number(level_bias, "level_bias", -8.0, 8.0, unit="mip levels")
    if footprint == "sat":
        half = SAT_HALF_WIDTH * r_px
        return box_means(ch.astype(dt), half, sums).astype(dt), half
    means, level = _mip_means(ch.astype(dt), r_px, bias)
    return means.astype(dt), level


#: Depth warps ``g(z)`` the statistics can be taken of (all increasing in z): the seed's
#: view depth, its logarithm, and ``-1/z``, which is affine in screen position on any plane.
WARPS = ("depth", "log", "reciprocal")


def warp_depth(z: ArrayLike, warp: str) -> np.ndarray:
    """The warped depth ``g(z)``: ``z``, ``log z`` or ``-1 / z``.

    Parameters
    ----------
    z : array_like
        View depths in metres (> 0).
    warp : {"depth", "log", "reciprocal"}
        One of ``WARPS``.

    Returns
    -------
    numpy.ndarray
        float64 ``g(z)``, increasing in ``z``.

    References
    ----------
    Heckbert and Moreton, "Interpolation for polygon texture mapping and shading", 1991
    (``1/z`` is affine in screen position on a plane, hence ``-1/z``).

    Examples
    --------
    >>> warp_depth([0.5, 2.0], "reciprocal").tolist()
    [-2.0, -0.5]
    """
    z = np.asarray(z, dtype=np.float64)
    if warp == "depth":
        return z
    if warp == "log":
        return np.log(z)
    if warp == "reciprocal":
        return -1.0 / z
    raise ValueError(f"warp must be one of {WARPS}, got {warp!r}")


def unwarp_depth(g: ArrayLike, warp: str) -> np.ndarray:
    """The inverse of :func:`warp_depth`, for any real ``g``.

    Parameters
    ----------
    g : array_like
        Warped depths (any real; a moment fit's supports may leave the frame's range).
    warp : {"depth", "log", "reciprocal"}
        One of ``WARPS``.

    Returns
    -------
    numpy.ndarray
        float64 view depths; for ``"reciprocal"``, ``g >= 0`` (beyond infinity) is ``+inf``.

    References
    ----------
    Heckbert and Moreton, "Interpolation for polygon texture mapping and shading", 1991.

    Examples
    --------
    >>> unwarp_depth([-2.0, 0.0], "reciprocal").tolist()
    [0.5, inf]
    """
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
    footprint: str  #: "mip" or "sat"
    #: footprint size (float64): the fractional mip level read (mip, log2(2 r_px) + bias,
    #: clamped) or the half-width of the square in pixels (sat, SAT_HALF_WIDTH r_px)
    size: np.ndarray


def footprint_stats(
    view_depth: ArrayLike,
    radius: float,
    fov_y: float,
    *,
    warp: str = "depth",
    footprint: str = FOOTPRINT,
    level_bias: float = LEVEL_BIAS,
    dtype=np.float64,
) -> FootprintStats:
    """Mean, standard deviation and coverage of the warped depths under each footprint.

    Box means of ``(c, c g, c g^2)`` (``c`` = coverage, ``g = warp_depth(z)``) over the
    footprint of each pixel's sphere give ``mu = E g``, ``sigma^2 = E g^2 - mu^2`` of the
    covered texels and the covered fraction (module docstring).

    Parameters
    ----------
    view_depth, radius, fov_y
        As for ``area_sampling``.
    warp : {"depth", "log", "reciprocal"}
        The depth warp ``g`` (``WARPS``).
    footprint : {"sat", "mip"}
        How the footprint is averaged (``footprint_means``).
    level_bias : float
        Mip level offset (``"mip"`` only).
    dtype : numpy dtype
        float32 or float64, storage and arithmetic precision (float32 loses ``sigma`` to
        the cancellation in ``E g^2 - mu^2`` once ``sigma / |mu|`` is below about 1e-3).

    Returns
    -------
    FootprintStats
        ``mu``, ``sigma``, ``coverage`` (H, W) in ``dtype``, NaN where empty; ``size``.

    References
    ----------
    Loos and Sloan, "Volumetric obscurance", I3D 2010 (area sampling);
    Donnelly and Lauritzen, "Variance shadow maps", I3D 2006 (mean and variance from
    filtered ``z`` and ``z^2``).

    Examples
    --------
    >>> st = footprint_stats(np.full((9, 16), 3.0), 0.2, 60.0)
    >>> float(st.mu[4, 8]), float(st.sigma[4, 8]), float(st.coverage[4, 8])
    (3.0, 0.0, 1.0)
    """
    dt = validation.float_type(dtype)
    d = check_view_depth(view_depth)
    r_px = pixel_radius(d, check_radius(radius), fov_y)
    covered = ~np.isnan(d)
    # channels in dt arithmetic, so a one-texel footprint has E g^2 == mu * mu: sigma = 0
    g = np.where(covered, warp_depth(np.where(covered, d, 1.0), warp), 0.0).astype(dt)
    c = covered.astype(dt)
    chans = np.stack([c, c * g, c * g * g], axis=-1)
    m, size = footprint_means(chans, r_px, dt, level_bias, footprint)
    with np.errstate(divide="ignore", invalid="ignore"):
        mu = m[..., 1] / m[..., 0]
        var = m[..., 2] / m[..., 0] - mu * mu
    sigma = np.sqrt(np.maximum(var, 0)).astype(dt)
    empty = np.isnan(d)
    return FootprintStats(
        mu=np.where(empty, np.nan, mu).astype(dt),
        sigma=np.where(empty, np.nan, sigma).astype(dt),
        coverage=np.where(empty, np.nan, m[..., 0]).astype(dt),
        footprint=footprint,
        size=size,
    )


# --------------------------------------------------------------------------- the V_c term


def uniform_ramp_mean(d: ArrayLike, radius: float, lo: ArrayLike, hi: ArrayLike) -> np.ndarray:
    """The seed's ``V_c`` term: the expected occupied fraction of the sphere's chord.

    ``E[clamp((d - Z) / (2 R) + 1/2, 0, 1)]`` for ``Z`` uniform on ``[lo, hi]``: the
    occupied fraction of the chord ``[d - R, d + R]`` behind a surface at depth ``Z``,
    equal to ``V_c / (2 R)`` (module docstring). The ramp is linear on three pieces (1
    before ``d - R``, falling, 0 after ``d + R``); its mean over ``[lo, hi]`` is the
    length-weighted mean of its values at the midpoints of the parts of ``[lo, hi]`` on each
    piece, which stays exact as ``hi - lo -> 0``. Written around ``d`` so that a radius
    below the rounding of ``d`` (float32) still gives 1/2 at ``Z = d``.

    Parameters
    ----------
    d : array_like
        The pixels' view depths (the chord's middle), metres.
    radius : float
        Sphere radius ``R`` in metres.
    lo, hi : array_like
        The uniform model's support ``[mu - h, mu + h]``, broadcasting with ``d``;
        ``hi == lo`` gives the ramp at ``lo`` (the ``sigma -> 0`` limit).

    Returns
    -------
    numpy.ndarray
        The occupied fractions in [0, 1], in the inputs' result dtype.

    References
    ----------
    Loos and Sloan, "Volumetric obscurance", I3D 2010; ``docs/techniques.md``, "Area sampling"
    (``V_c(z0, z1, a, b) = a (z1^2 - z0^2) / 2 + b (z1 - z0)``).

    Examples
    --------
    >>> float(uniform_ramp_mean(3.0, 0.1, 2.0, 4.0))  # symmetric about d: one half
    0.5
    >>> float(uniform_ramp_mean(3.0, 0.1, 3.2, 3.2))  # a surface behind the chord
    0.0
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
    footprint: str = FOOTPRINT,
    level_bias: float = LEVEL_BIAS,
    dtype=np.float64,
) -> np.ndarray:
    """Area-sampled volumetric obscurance: the uniform depth model of each footprint.

    ``O = coverage * uniform_ramp_mean(d, R, mu - h, mu + h)`` with ``h = spread * sigma``
    and ``mu``, ``sigma``, ``coverage`` from ``footprint_stats`` (module docstring).

    Parameters
    ----------
    view_depth : array_like
        (H, W) positive view depths in metres, NaN where empty (``GBuffer.view_depth``).
    radius : float
        Sphere radius in metres.
    fov_y : float
        The camera's vertical field of view in degrees.
    spread : float
        Half-width of the uniform model in units of ``sigma``, >= 0: ``SPREAD`` (the
        moment-matched ``sqrt(3)``, default) or the slide's ``SPREAD_SLIDE`` (1).
    footprint : {"sat", "mip"}
        ``"sat"`` (default, the summed-area square) or ``"mip"`` (the seed's mipmaps).
    level_bias : float
        Added to the mip level ``log2(2 r_px)`` (default ``LEVEL_BIAS``; ``"mip"`` only).
    dtype : numpy dtype
        float32 or float64: precision of the stored channels and of the arithmetic.

    Returns
    -------
    numpy.ndarray
        (H, W) float32 obscurance in [0, 1] (0.5 on a flat open surface), NaN where empty.

    References
    ----------
    Loos and Sloan, "Volumetric obscurance", I3D 2010 (area sampling);
    ``docs/techniques.md``, "Area sampling" (the ``V_c`` term).

    Examples
    --------
    >>> z = np.full((9, 16), 3.0)
    >>> z[:, 8:] = 4.0  # a step back: the near side opens, the far side is occluded
    >>> o = area_sampling(z, 0.5, 60.0)
    >>> float(o[4, 2]), bool(o[4, 7] < 0.5 < o[4, 8])
    (0.5, True)
    """
    spread = validation.number(spread, "spread", 0.0, unit="sigmas")
    dt = validation.float_type(dtype)
    d = check_view_depth(view_depth)
    r = check_radius(radius)
    st = footprint_stats(d, r, fov_y, footprint=footprint, level_bias=level_bias, dtype=dt)
    h = (dt.type(spread) * st.sigma).astype(dt)
    with np.errstate(invalid="ignore"):
        o = st.coverage * uniform_ramp_mean(d.astype(dt), dt.type(r), st.mu - h, st.mu + h)
        o = np.clip(o, 0, 1)
    return np.where(np.isnan(d), np.nan, o).astype(np.float32)
