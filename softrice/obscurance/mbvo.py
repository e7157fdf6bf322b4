"""Moment-based volumetric obscurance (MBVO): four depth moments per footprint, one lookup.

Seed notes, end of section 4; lesson 15. Area sampling (``area_sampling``) models the depths
under the sphere's footprint as *uniform* between ``mu -+ h``. MBVO keeps four moments
instead and replaces the uniform model by the *canonical three-point representation* of
moment shadow mapping (Peters and Klein 2015; ``softrice.msm.canonical_representation``): the
three-point distribution with the footprint's moments that has a support point at a chosen
depth (the *pin*). The obscurance is that distribution's expectation of the occupied fraction
``f`` of the central chord ``[z_a, z_b] = [d - R, d + R]``::

    O = coverage * E_S(f) = coverage * sum_i w_i f(z_i).

Steps per pixel:

1. Normalised depth ``u`` in [0, 1] (``warp``): ``u`` is affine in ``g(z)``, with ``g`` one
   of ``area_sampling.WARPS``: ``"depth"`` (``z``, the default), ``"log"`` or
   ``"reciprocal"`` (``-1/z``), mapped so the frame's covered depths span
   ``[MARGIN, 1 - MARGIN]`` (``MARGIN = 1/16``: depths of exactly 0 or 1 keep the biased
   Hankel matrix singular, msm docstring). The sushi bar spans 0.5 .. 180 m at 320 x 180
   while the sphere radius is 0.116 m: linearly a chord is ~1e-3 of the range, under the log
   warp ~1e-2. Measured, the log and reciprocal warps lose in float32 (their support depths
   map back through ``exp`` / ``1/g``, which amplifies the moment errors far away) and the
   linear one does not (float32 footprints whose Hankel matrix is numerically singular fall
   back to the exact two-point / one-point answers, which are good here).
2. The moments ``b_j = E[u^j]``, j = 1..4, of the covered texels of the footprint: mipmaps of
   ``(c, c u, c u^2, c u^3, c u^4)`` looked up like area sampling's
   (``area_sampling.footprint_means``; ``c`` = coverage, empty texels are depth +inf, a
   point mass behind every chord, hence the factor ``coverage``).
3. ``msm.canonical_representation(b, u_pin, alpha)`` (biased as MSM does) gives supports
   ``u_i`` and weights ``w_i`` (summing to 1); the supports are mapped back to metres by
   the inverse warp (a Hamburger support may fall outside [0, 1]; every ramp is defined on
   the whole line, and ``-1/z`` maps ``g >= 0`` to ``+inf``).
4. ``f`` (``ramp``):

   * ``"continuous"`` (default): ``f(z) = clamp((z_b - z) / (z_b - z_a), 0, 1)``, the
     occupied fraction of the chord behind a surface at depth ``z``;
   * ``"slide"``: the slide's literal ``f``: 1 for ``z < z_a``, ``(z - z_a) / (z_b - z_a)``
     on ``[z_a, z_b]``, 0 beyond; it jumps at both chord ends (the slide's "cel-shading-like
     effect with wrong values"; lesson 15 shows it);
   * ``"sphere"``: the sphere volume fraction behind depth ``z``,
     ``(1 - t)^2 (2 + t) / 4`` with ``t = (z - d) / R`` (clamped to [-1, 1]): exact if the
     depth did not depend on the position in the footprint.

``pin``: ``"pixel"`` pins the pixel's own depth ``d`` (which is also the chord's middle for a
sphere centred on the surface point, so the issue's two candidates coincide); ``"mean"`` pins
the footprint mean ``b1``.

Measured (sushi bar 320 x 180, default radius, RMSE against
``softrice.reference.exhaustive_obscurance``; constant 0.5: 0.102, area sampling 0.092):

    ramp        pin    warp         float64  float32
    continuous  pixel  depth        0.0741   0.0734
    slide       pixel  depth        0.0759   0.0751
    sphere      pixel  depth        0.0740   0.0734
    continuous  pixel  log          0.0812   0.1014
    continuous  pixel  reciprocal   0.0808   0.1355
    continuous  mean   depth        0.2271   0.2432
    continuous  mean   log          0.1187   0.1651

so the defaults are ``ramp="continuous"`` (the sphere weighting is not clearly better),
``pin="pixel"`` (pinning the mean measured 1.5 to 3 times worse) and ``warp="depth"``.
Lesson 15 prints the full table.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from softrice import msm
from softrice.obscurance._common import check_radius, check_view_depth, pixel_radius
from softrice.obscurance.area_sampling import (
    LEVEL_BIAS,
    WARPS,
    _check_dtype,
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
WARP = "depth"
#: Moment bias per compute dtype (msm docstring: ~1e-6 .. 3e-6 for float32).
ALPHA = {np.dtype(np.float32): 3e-6, np.dtype(np.float64): 1e-9}


def _choice(value: str, options: tuple[str, ...], name: str) -> str:
    if value not in options:
        raise ValueError(f"{name} must be one of {options}, got {value!r}")
    return value


class Warp:
    """``u = scale * g(z) + offset`` (``g`` = ``area_sampling.warp_depth``) and back, with the
    frame's covered depths mapped onto ``[MARGIN, 1 - MARGIN]``."""

    def __init__(self, view_depth: np.ndarray, kind: str = "depth"):
        self.kind = _choice(kind, WARPS, "warp")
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


def footprint_moments(
    view_depth: ArrayLike,
    radius: float,
    fov_y: float,
    *,
    warp: str = WARP,
    level_bias: float = LEVEL_BIAS,
    dtype=np.float64,
) -> tuple[np.ndarray, np.ndarray, Warp, np.ndarray]:
    """The footprint's moments of ``u``: ``(b (H, W, 4), coverage (H, W), warp, level)``.

    ``b`` are the moments of the covered texels (NaN where the pixel is empty), in ``dtype``
    (the mipmaps' storage precision)."""
    dt = _check_dtype(dtype)
    d = check_view_depth(view_depth)
    r_px = pixel_radius(d, check_radius(radius), fov_y)
    w = Warp(d, warp)
    covered = ~np.isnan(d)
    u = np.where(covered, w.to_u(np.where(covered, d, 1.0)), 0.0).astype(dt)
    c = covered.astype(dt)
    u2 = u * u
    chans = np.stack([c, c * u, c * u2, c * u2 * u, c * u2 * u2], axis=-1)
    m, level = footprint_means(chans, r_px, dt, level_bias)
    with np.errstate(divide="ignore", invalid="ignore"):
        b = m[..., 1:] / m[..., :1]
    b = np.where(covered[..., None], b, np.nan).astype(dt)
    coverage = np.where(covered, m[..., 0], np.nan).astype(dt)
    return b, coverage, w, level


def occupancy(z: np.ndarray, d: np.ndarray, radius: float, ramp: str = "continuous"):
    """The occupied fraction ``f`` (``ramp``, module docstring) of the chord ``[d - R, d + R]``
    behind a surface at depth ``z`` (arrays broadcasting together; float64)."""
    _choice(ramp, RAMPS, "ramp")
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


def mbvo_terms(
    view_depth: ArrayLike,
    radius: float,
    fov_y: float,
    *,
    pin: str = PIN,
    warp: str = WARP,
    alpha: float | None = None,
    level_bias: float = LEVEL_BIAS,
    dtype=np.float64,
) -> dict[str, np.ndarray]:
    """Intermediate buffers for lessons: ``b``, ``coverage``, ``level``, supports ``z``
    (H, W, 3, metres) and weights ``w`` (H, W, 3); and the ``warp`` used."""
    _choice(pin, PINS, "pin")
    dt = _check_dtype(dtype)
    d = check_view_depth(view_depth)
    b, coverage, wp, level = footprint_moments(
        d, radius, fov_y, warp=warp, level_bias=level_bias, dtype=dt
    )
    if pin == "pixel":
        u_pin = np.where(np.isnan(d), np.nan, wp.to_u(np.where(np.isnan(d), 1.0, d)))
    else:
        u_pin = b[..., 0]
    a = ALPHA[dt] if alpha is None else float(alpha)
    u_s, w_s = msm.canonical_representation(b, u_pin.astype(dt), alpha=a, dtype=dt)
    z_s = wp.to_depth(u_s)
    return {"b": b, "coverage": coverage, "level": level, "z": z_s, "w": w_s, "warp": wp}


def mbvo(
    view_depth: ArrayLike,
    radius: float,
    fov_y: float,
    *,
    ramp: str = RAMP,
    pin: str = PIN,
    warp: str = WARP,
    alpha: float | None = None,
    level_bias: float = LEVEL_BIAS,
    dtype=np.float64,
) -> np.ndarray:
    """Moment-based volumetric obscurance (H, W) float32 in [0, 1], NaN where empty.

    ``ramp`` in ``RAMPS``, ``pin`` in ``PINS``, ``warp`` in ``WARPS`` (module docstring);
    ``alpha``: moment bias (default ``ALPHA[dtype]``); ``dtype``: precision of the moment
    mipmaps and of the canonical representation."""
    _choice(ramp, RAMPS, "ramp")
    r = check_radius(radius)
    if alpha is not None and not (math.isfinite(float(alpha)) and 0 <= float(alpha) <= 1):
        raise ValueError(f"alpha (moment bias) must be in [0, 1], got {alpha}")
    d = check_view_depth(view_depth)
    t = mbvo_terms(d, r, fov_y, pin=pin, warp=warp, alpha=alpha, level_bias=level_bias, dtype=dtype)
    f = occupancy(t["z"], d[..., None], r, ramp)
    with np.errstate(invalid="ignore"):
        o = np.clip(t["coverage"] * (t["w"].astype(np.float64) * f).sum(axis=-1), 0.0, 1.0)
    return np.where(np.isnan(d), np.nan, o).astype(np.float32)
