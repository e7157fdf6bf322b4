"""Moment-based volumetric obscurance (MBVO): four depth moments per footprint, one lookup.

The seed talk, docs/techniques.md; lesson 15. Area sampling (``area_sampling``) models the depths
under the sphere's footprint as *uniform* between ``mu -+ h``. MBVO keeps four moments
instead and replaces the uniform model by the *canonical three-point representation* of
moment shadow mapping (Peters and Klein 2015;
``softrice.shadows.msm.canonical_representation``): the
three-point distribution with the footprint's moments that has a support point at a chosen
depth (the *pin*). The obscurance is that distribution's expectation of the occupied fraction
``f`` of the central chord ``[z_a, z_b] = [d - R, d + R]``::

    O = coverage * E_S(f) = coverage * sum_i w_i f(z_i).

Steps per pixel:

1. Normalised depth ``u`` in [0, 1] (``warp``): ``u`` is affine in ``g(z)``, with ``g`` one
   of ``area_sampling.WARPS``: ``"depth"`` (``z``; the default for float32), ``"log"`` (the
   default for float64) or ``"reciprocal"`` (``-1/z``), mapped so the frame's covered depths span
   ``[MARGIN, 1 - MARGIN]`` (``MARGIN = 1/16``: depths of exactly 0 or 1 keep the biased
   Hankel matrix singular, msm docstring). On a scene spanning 0.5 .. 180 m with a sphere
   radius of 0.116 m (the sushi bar), a chord is ~1e-3 of the range linearly and ~1e-2 under
   the log warp. In float32 the log and reciprocal warps lose (their support depths map back
   through ``exp`` / ``1/g``, which amplifies the moment errors far away) and the linear one
   does not (float32 footprints whose Hankel matrix is numerically singular fall back to the
   exact two-point / one-point answers).
2. The moments ``b_j = E[u^j]``, j = 1..4, of the covered texels of the footprint: box
   means of ``(c, c u, c u^2, c u^3, c u^4)`` over the footprint, as area sampling's
   (``area_sampling.footprint_means``: by default the exact mean over a square centred on the
   pixel from int64 fixed-point summed-area tables, ``footprint="sat"``, ``sums="fixed"``
   (each channel rounded to within ``2^-41`` of its peak at 1280 x 720: MBVO moves by at
   most 1.6e-4 from double-double tables on the sushi bar, ``sums="double-double"``,
   ``python benchmarks/mbvo_sums.py``), or a trilinear mipmap
   lookup, ``"mip"``; ``c`` = coverage, empty texels are depth +inf, a point mass behind
   every chord, hence the factor ``coverage``).
3. ``msm.canonical_representation(b, u_pin, alpha)`` (biased as MSM does) gives supports
   ``u_i`` and weights ``w_i`` (summing to 1); the supports are mapped back to metres by
   the inverse warp (a Hamburger support may fall outside [0, 1]; every ramp is defined on
   the whole line, and ``-1/z`` maps ``g >= 0`` to ``+inf``).
4. ``f`` (``ramp``):

   * ``"continuous"`` (default): ``f(z) = clamp((z_b - z) / (z_b - z_a), 0, 1)``, the
     occupied fraction of the chord behind a surface at depth ``z``;
   * ``"slide"``: the slide's literal ``f``: 1 for ``z < z_a``, ``(z - z_a) / (z_b - z_a)``
     on ``[z_a, z_b]``, 0 beyond; it jumps at both chord ends (the slide's "cel-shading-like
     effect with wrong values");
   * ``"sphere"``: the sphere volume fraction behind depth ``z``,
     ``(1 - t)^2 (2 + t) / 4`` with ``t = (z - d) / R`` (clamped to [-1, 1]): exact if the
     depth did not depend on the position in the footprint.

``pin``: ``"pixel"`` pins the pixel's own depth ``d`` (which is also the chord's middle for a
sphere centred on the surface point, so the two readings coincide); ``"mean"`` pins
the footprint mean ``b1``.

The defaults are the options that measure best against the exact integral on the sushi bar
(``benchmarks/RESULTS.md``, ``python benchmarks/obscurance.py --sweep``):
``footprint="sat"`` (the exact centred square; the mip footprint's bands and asymmetric
shape, ``area_sampling`` docstring, cost MBVO relatively more than area sampling),
``ramp="continuous"`` (the sphere weighting is not clearly better; the slide's ramp jumps at
the chord ends), ``pin="pixel"`` (pinning the mean is worse with every warp and footprint)
and ``warp=None``, which picks by precision: ``"log"`` for float64 and ``"depth"`` for
float32, where the log and reciprocal warps lose.

References: Peters and Klein, "Moment shadow mapping", I3D 2015 (the canonical
representation, the moment bias); Loos and Sloan, "Volumetric obscurance", I3D 2010 (the
obscurance integral); ``docs/techniques.md``, "Moment-based volumetric obscurance".
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from softrice import msm, validation
from softrice.obscurance._common import check_radius, check_view_depth, pixel_radius
from softrice.obscurance.area_sampling import (
    FOOTPRINT,
    LEVEL_BIAS,
    SAT_HALF_WIDTH,
    WARPS,
    _fixed_box_means,
    footprint_means,
    unwarp_depth,
    warp_depth,
)

RAMPS = ("continuous", "slide", "sphere")
PINS = ("pixel", "mean")
MARGIN = 1.0 / 16.0
#: Defaults, the measured best on the sushi bar (module docstring).
RAMP = "continuous"
PIN = "pixel"
WARP = None  # by dtype: WARP_BY_DTYPE
WARP_BY_DTYPE = {np.dtype(np.float32): "depth", np.dtype(np.float64): "log"}
#: Moment bias per compute dtype (msm docstring: ~1e-6 .. 3e-6 for float32).
ALPHA = {np.dtype(np.float32): 3e-6, np.dtype(np.float64): 1e-9}
ALPHA_16BIT = 3e-5  # with storage="msm16", as for 16-bit moment shadow maps
STORAGES = ("float", "msm16")
#: How the summed-area tables sum: int64 fixed point (the moments' channels lie in [0, 1]).
SUMS = "fixed"


class Warp:
    """The normalised depth ``u = scale * g(z) + offset`` of a frame, and back.

    ``g`` is ``area_sampling.warp_depth``; ``scale`` and ``offset`` map the frame's covered
    depths onto ``[MARGIN, 1 - MARGIN]`` (a frame of one depth puts it at ``u = 1/2``).

    Parameters
    ----------
    view_depth : numpy.ndarray
        The frame's view depths (metres, NaN where empty).
    kind : {"depth", "log", "reciprocal"}
        The warp ``g`` (``WARPS``).

    References
    ----------
    Peters and Klein, "Moment shadow mapping", I3D 2015 (moments of depths in [0, 1]).

    Examples
    --------
    >>> w = Warp(np.array([[1.0, 3.0]]))
    >>> w.to_u(np.array([1.0, 2.0, 3.0])).tolist(), float(w.to_depth(0.5))
    ([0.0625, 0.5, 0.9375], 2.0)
    """

    def __init__(self, view_depth: np.ndarray, kind: str = "depth"):
        self.kind = validation.choice(kind, "warp", WARPS)
        g = warp_depth(view_depth[~np.isnan(view_depth)], self.kind)
        lo, hi = (float(g.min()), float(g.max())) if g.size else (0.0, 0.0)
        if hi - lo <= 1e-12 * max(abs(lo), abs(hi), 1.0):  # one depth: put it at u = 1/2
            lo, hi = lo - 1.0, hi + 1.0
        self.scale = (1.0 - 2.0 * MARGIN) / (hi - lo)
        self.offset = MARGIN - lo * self.scale

    def to_u(self, z: np.ndarray) -> np.ndarray:
        """View depth (metres, > 0) to normalised depth ``u`` (float64)."""
        return warp_depth(z, self.kind) * self.scale + self.offset

    def to_depth(self, u: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_u` (float64), for any real ``u`` (may be +inf)."""
        return unwarp_depth((np.asarray(u, dtype=np.float64) - self.offset) / self.scale, self.kind)


@njit(cache=True)
def _moment_channels(u, c, out, peak):
    """``out[i, j] = (c, c u, c u^2, c u^3, c u^4)`` as float64, each product rounded in
    ``u``'s dtype (``u^2`` once, then ``u^2 u`` and ``u^2 u^2``); ``peak`` gets each
    channel's largest magnitude."""
    height, width = u.shape
    for k in range(5):
        peak[k] = 0.0
    for i in range(height):
        for j in range(width):
            x, cx = u[i, j], c[i, j]
            x2 = x * x
            out[i, j, 0] = cx
            out[i, j, 1] = cx * x
            out[i, j, 2] = cx * x2
            out[i, j, 3] = cx * (x2 * x)
            out[i, j, 4] = cx * (x2 * x2)
            for k in range(5):
                peak[k] = max(peak[k], abs(out[i, j, k]))


@njit(cache=True, error_model="numpy")
def _moments_of_means(m, covered, b, coverage):
    """``coverage = m_0`` and ``b_k = m_k / m_0`` (k = 1..4) in ``b``'s dtype, the means
    rounded to it first; NaN where not covered."""
    height, width = covered.shape
    for i in range(height):
        for j in range(width):
            if not covered[i, j]:
                coverage[i, j] = np.nan
                for k in range(4):
                    b[i, j, k] = np.nan
                continue
            coverage[i, j] = m[i, j, 0]
            for k in range(4):
                b[i, j, k] = m[i, j, k + 1]  # rounded to b's dtype
                b[i, j, k] = b[i, j, k] / coverage[i, j]


def footprint_moments(
    view_depth: ArrayLike,
    radius: float,
    fov_y: float,
    *,
    warp: str | None = WARP,
    footprint: str = FOOTPRINT,
    level_bias: float = LEVEL_BIAS,
    dtype=np.float64,
    storage: str = "float",
    sums: str = SUMS,
) -> tuple[np.ndarray, np.ndarray, Warp, np.ndarray]:
    """The moments ``b_j = E[u^j]``, j = 1..4, of the normalised depths under each footprint.

    Box means of ``(c, c u, c u^2, c u^3, c u^4)`` (``c`` = coverage) over the footprint
    (``area_sampling.footprint_means``), divided by the covered fraction.

    Parameters
    ----------
    view_depth, radius, fov_y, warp, footprint, level_bias
        As for ``mbvo``.
    dtype : numpy dtype
        float32 or float64: the storage precision of the moments.
    storage : {"float", "msm16"}
        ``"msm16"`` first rounds every texel's moments to 16 bits with moment shadow
        mapping's optimized quantization (``msm.quantize`` / ``msm.dequantize``), as a
        16-bit moment texture would hold them.
    sums : {"fixed", "double-double"}
        How the ``"sat"`` tables sum (``area_sampling.box_means``): int64 fixed point
        (default, faster; the channels lie in [0, 1], to within ``2^-41`` at 1280 x 720)
        or double-double.

    Returns
    -------
    b : numpy.ndarray
        (H, W, 4) moments of the covered texels in ``dtype``, NaN where the pixel is empty.
    coverage : numpy.ndarray
        (H, W) covered fraction of the footprint, NaN where empty.
    warp : Warp
        The normalisation used.
    size : numpy.ndarray
        (H, W) float64 mip level or square half-width (``footprint_means``).

    References
    ----------
    Peters and Klein, "Moment shadow mapping", I3D 2015 (the four moments, the 16-bit
    quantization).

    Examples
    --------
    >>> b, coverage, w, size = footprint_moments(np.full((9, 16), 3.0), 0.2, 60.0)
    >>> b[4, 8].round(12).tolist(), float(coverage[4, 8])
    ([0.5, 0.25, 0.125, 0.0625], 1.0)
    """
    validation.choice(storage, "storage", STORAGES)
    dt = validation.float_type(dtype)
    d = check_view_depth(view_depth)
    b, coverage, w, size, _ = _moments(d, radius, fov_y, warp, footprint, level_bias, dt,
                                       storage, sums)  # fmt: skip
    return b, coverage, w, size


def _moments(d, radius, fov_y, warp, footprint, level_bias, dt, storage, sums):
    """``footprint_moments`` of checked depths ``d`` and dtype ``dt``, and the normalised
    depths ``u`` (in ``dt``, 0 where empty) it took the moments of."""
    r_px = pixel_radius(d, check_radius(radius), fov_y)
    w = Warp(d, WARP_BY_DTYPE[dt] if warp is None else warp)
    covered = ~np.isnan(d)
    u = np.where(covered, w.to_u(np.where(covered, d, 1.0)), 0.0).astype(dt)
    c = covered.astype(dt)
    if storage == "msm16":
        q = msm.dequantize(msm.quantize(msm.moments(u, np.float64)), dt)
        chans = np.concatenate([c[..., None], c[..., None] * q], axis=-1)
    else:
        chans, peak = np.empty((*u.shape, 5)), np.empty(5)
        _moment_channels(u, c, chans, peak)
    if storage == "float" and footprint == "sat" and sums == "fixed":
        validation.number(level_bias, "level_bias", -8.0, 8.0, unit="mip levels")
        size = SAT_HALF_WIDTH * r_px  # footprint_means' "sat" branch without the copies
        m = _fixed_box_means(chans, size, peak)
    else:
        m, size = footprint_means(chans, r_px, dt, level_bias, footprint, sums)
    b, coverage = np.empty((*u.shape, 4), dt), np.empty(u.shape, dt)
    _moments_of_means(m, covered, b, coverage)
    return b, coverage, w, size, u


def occupancy(z: np.ndarray, d: np.ndarray, radius: float, ramp: str = "continuous"):
    """The occupied fraction ``f`` of the chord ``[d - R, d + R]`` behind a surface at ``z``.

    Parameters
    ----------
    z : numpy.ndarray
        Surface depths (metres; may be ``+inf``).
    d : numpy.ndarray
        The pixels' view depths (the chord's middle), broadcasting with ``z``.
    radius : float
        Sphere radius ``R`` in metres.
    ramp : {"continuous", "slide", "sphere"}
        ``RAMPS``, module docstring: the linear fall across the chord, the slide's literal
        ramp, or the sphere's volume fraction behind ``z``.

    Returns
    -------
    numpy.ndarray
        float64 fractions in [0, 1].

    References
    ----------
    Loos and Sloan, "Volumetric obscurance", I3D 2010 (the occupied fraction of a line);
    ``docs/techniques.md``, "Moment-based volumetric obscurance" (the slide's ramp).

    Examples
    --------
    >>> occupancy(np.array([2.5, 3.25, 3.5]), np.array(3.0), 0.5).tolist()
    [1.0, 0.25, 0.0]
    >>> float(occupancy(np.array(3.0), np.array(3.0), 0.1, "sphere"))
    0.5
    """
    validation.choice(ramp, "ramp", RAMPS)
    z = np.asarray(z, dtype=np.float64)
    d = np.asarray(d, dtype=np.float64)
    z_a = d - radius
    if ramp == "continuous":
        return np.clip((d + radius - z) / (2.0 * radius), 0.0, 1.0)
    if ramp == "slide":
        inside = (z - z_a) / (2.0 * radius)
        return np.where(z < z_a, 1.0, np.where(z <= d + radius, inside, 0.0))
    with np.errstate(over="ignore"):
        t = np.clip((z - d) / radius, -1.0, 1.0)
    return (1.0 - t) ** 2 * (2.0 + t) / 4.0


@njit(cache=True, inline="always")
def _clip(x, lo, hi):
    """``np.clip`` of a scalar: NaN stays NaN."""
    return lo if x < lo else (hi if x > hi else x)


@njit(cache=True, error_model="numpy")
def _expectation(z, w, d, coverage, radius, ramp, out):
    """``out = clip(coverage * sum_k w_k occupancy(z_k), 0, 1)`` as float32, NaN where ``d``
    is NaN: ``occupancy``'s arithmetic per pixel (``ramp`` indexes ``RAMPS``), the three
    terms summed in order."""
    height, width = d.shape
    two_r = 2.0 * radius
    for i in range(height):
        for j in range(width):
            dij = float(d[i, j])
            if dij != dij:
                out[i, j] = np.nan
                continue
            total = 0.0
            for k in range(3):
                zk = z[i, j, k]
                if ramp == 0:  # continuous
                    f = _clip((dij + radius - zk) / two_r, 0.0, 1.0)
                elif ramp == 1:  # slide
                    z_a = dij - radius
                    f = 1.0 if zk < z_a else ((zk - z_a) / two_r if zk <= dij + radius else 0.0)
                else:  # sphere
                    t = _clip((zk - dij) / radius, -1.0, 1.0)
                    f = (1.0 - t) ** 2 * (2.0 + t) / 4.0
                total += float(w[i, j, k]) * f
            out[i, j] = _clip(coverage[i, j] * total, 0.0, 1.0)


def mbvo_terms(
    view_depth: ArrayLike,
    radius: float,
    fov_y: float,
    *,
    pin: str = PIN,
    warp: str | None = WARP,
    alpha: float | None = None,
    footprint: str = FOOTPRINT,
    level_bias: float = LEVEL_BIAS,
    dtype=np.float64,
    storage: str = "float",
    sums: str = SUMS,
) -> dict[str, np.ndarray]:
    """The intermediate buffers of ``mbvo``: moments, coverage and the three-point fit.

    Parameters
    ----------
    view_depth, radius, fov_y, warp, footprint, level_bias, dtype, storage, sums
        As for ``mbvo``.
    pin : {"pixel", "mean"}
        The canonical representation's pinned support: the pixel's depth or the
        footprint's mean.
    alpha : float or None
        Moment bias; None picks ``ALPHA[dtype]`` (``ALPHA_16BIT`` with ``"msm16"``).

    Returns
    -------
    dict
        ``"b"`` (H, W, 4) moments, ``"coverage"`` (H, W), ``"size"`` (H, W), ``"z"``
        (H, W, 3) support depths in metres (may be ``+inf``), ``"w"`` (H, W, 3) weights
        summing to 1, and ``"warp"`` (the ``Warp``).

    References
    ----------
    Peters and Klein, "Moment shadow mapping", I3D 2015 (the canonical representation,
    their Algorithm 2, and the moment bias).

    Examples
    --------
    >>> t = mbvo_terms(np.full((9, 16), 3.0), 0.2, 60.0)
    >>> float(t["w"][4, 8].sum().round(12))
    1.0
    """
    validation.choice(pin, "pin", PINS)
    dt = validation.float_type(dtype)
    d = check_view_depth(view_depth)
    validation.choice(storage, "storage", STORAGES)
    b, coverage, wp, size, u = _moments(d, radius, fov_y, warp, footprint, level_bias, dt,
                                        storage, sums)  # fmt: skip
    if pin == "pixel":  # the pixel's own u (rounded to dt as the canonical kernel takes it)
        u_pin = np.where(np.isnan(d), np.nan, u)
    else:
        u_pin = b[..., 0]
    if alpha is None:
        a = ALPHA_16BIT if storage == "msm16" else ALPHA[dt]
    else:
        a = float(alpha)
    u_s, w_s = msm.canonical_representation(b, u_pin.astype(dt), alpha=a, dtype=dt)
    z_s = wp.to_depth(u_s)
    return {"b": b, "coverage": coverage, "size": size, "z": z_s, "w": w_s, "warp": wp}


def mbvo(
    view_depth: ArrayLike,
    radius: float,
    fov_y: float,
    *,
    ramp: str = RAMP,
    pin: str = PIN,
    warp: str | None = WARP,
    alpha: float | None = None,
    footprint: str = FOOTPRINT,
    level_bias: float = LEVEL_BIAS,
    dtype=np.float64,
    storage: str = "float",
    sums: str = SUMS,
) -> np.ndarray:
    """Moment-based volumetric obscurance: ``O = coverage * sum_i w_i f(z_i)``.

    Parameters
    ----------
    view_depth, radius, fov_y
        As in :func:`softrice.obscurance.area_sampling.area_sampling`: depths (H, W), NaN
        where empty, the sphere's radius in metres and the vertical field of view in degrees.
    ramp : {"continuous", "slide", "sphere"}
        The occupancy ``f`` (``occupancy``).
    pin : {"pixel", "mean"}
        The pinned support of the canonical representation.
    warp : {"depth", "log", "reciprocal"} or None
        The depth warp; None picks the better one for ``dtype`` (``WARP_BY_DTYPE``).
    alpha : float or None
        Moment bias in [0, 1]; None picks ``ALPHA[dtype]`` (``ALPHA_16BIT`` with 16-bit
        storage).
    footprint : {"sat", "mip"}
        ``"sat"`` (default, the summed-area square) or ``"mip"`` (the seed's mipmaps).
    level_bias : float
        Mip level offset (``"mip"`` only).
    dtype : numpy dtype
        float32 or float64: precision of the stored moments and of the canonical
        representation.
    storage : {"float", "msm16"}
        Moments kept in ``dtype`` or rounded to 16 bits per texel first
        (``footprint_moments``).
    sums : {"fixed", "double-double"}
        How the ``"sat"`` footprint's tables sum (``footprint_moments``).

    Returns
    -------
    numpy.ndarray
        (H, W) float32 obscurance in [0, 1] (0.5 on a flat open surface), NaN where empty.

    References
    ----------
    Peters and Klein, "Moment shadow mapping", I3D 2015; Loos and Sloan, "Volumetric
    obscurance", I3D 2010; ``docs/techniques.md``, "Moment-based volumetric
    obscurance".

    Examples
    --------
    >>> z = np.full((9, 16), 3.0)
    >>> z[:, 8:] = 4.0  # a step back: the near side opens, the far side is occluded
    >>> o = mbvo(z, 0.5, 60.0)
    >>> round(float(o[4, 2]), 6), bool(o[4, 7] < 0.5 < o[4, 8])
    (0.5, True)
    """
    validation.choice(ramp, "ramp", RAMPS)
    r = check_radius(radius)
    if alpha is not None:
        validation.number(alpha, "alpha (moment bias)", 0.0, 1.0)
    d = check_view_depth(view_depth)
    t = mbvo_terms(
        d, r, fov_y, pin=pin, warp=warp, alpha=alpha, footprint=footprint,
        level_bias=level_bias, dtype=dtype, storage=storage, sums=sums,
    )  # fmt: skip
    o = np.empty(d.shape, np.float32)
    _expectation(t["z"], t["w"], d, t["coverage"], r, RAMPS.index(ramp), o)
    return o
