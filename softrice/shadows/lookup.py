"""The shadow lookup: light visibility of surface points from built cascades.

One entry point for every filter, so the pipeline and anything that looks up shadows at
other points (``softrice.motion`` evaluates fixed surface points under each frame's
cascades) dispatch the same way: ``"hard"`` and ``"pcf"`` compare depths
(``cascades.cascade_visibility`` with ``pcf.py``), ``"vsm"``, ``"msm"``, ``"msm16"``,
``"evsm2"`` and ``"evsm4"`` read the filtered moment maps (``filterable.moment_visibility``;
the maps must have been built with ``filterable.render_moment_maps``).
"""

from __future__ import annotations

import functools
import inspect
from dataclasses import fields

import numpy as np

from softrice.shadows.cascades import CascadeSet, cascade_visibility
from softrice.shadows.filterable import EVSM_EXPONENTS, TECHNIQUES, moment_visibility


def lookup_options(shadows, moments) -> dict:
    """The keyword arguments of :func:`shadow_lookup` from a frame's stage settings
    (``softrice.settings.ShadowSettings`` and ``MomentSettings``): every keyword-only
    parameter of ``shadow_lookup`` is the settings field of the same name, except ``bias``
    and ``evsm_exponents``, which the settings assemble from their parts."""
    values = {f.name: getattr(part, f.name) for part in (shadows, moments) for f in fields(part)}
    values |= {"bias": shadows.bias, "evsm_exponents": moments.evsm_exponents}
    return {name: values[name] for name in _keyword_only(shadow_lookup)}


@functools.cache
def _keyword_only(fn) -> tuple[str, ...]:
    params = inspect.signature(fn).parameters.values()
    return tuple(p.name for p in params if p.kind is inspect.Parameter.KEYWORD_ONLY)


def shadow_lookup(
    gbuffer,
    shadows: CascadeSet,
    light_direction: np.ndarray,
    shadow_filter: str,
    *,
    blend: float = 0.0,
    pcf_kernel: str = "poisson",
    pcf_radius: float = 1.5,
    pcf_taps: int = 16,
    pcf_radius_m: float | None = None,
    pcf_tap: str = "point",
    bias=None,
    seed: int = 0,
    msm_alpha: float | None = None,
    moment_depth_bias: float = 1e-4,
    vsm_min_variance: float = 1e-5,
    vsm_bleeding: float = 0.0,
    msm_bound: str = "hamburger",
    msm_bleeding: float = 0.0,
    evsm_exponents: tuple[float, float] = EVSM_EXPONENTS,
    evsm_min_variance: float = 1e-8,
    evsm_bleeding: float = 0.0,
) -> np.ndarray:
    """Light visibility (H, W) float32 in [0, 1] of every G-buffer pixel (NaN where empty).

    Parameters
    ----------
    gbuffer : GBuffer
        Points to shade (``position``, ``normal``, ``view_depth``, ``mask``); any 2-D shape.
    shadows : CascadeSet
        Built cascades whose ``index`` gives each point's cascade.
    light_direction : (3,) array_like
        The way the light travels.
    shadow_filter : {"hard", "pcf", "vsm", "msm", "msm16", "evsm2", "evsm4"}
        The comparison or the moment technique.
    blend, pcf_kernel, pcf_radius, pcf_taps, pcf_radius_m, pcf_tap, bias, seed
        Depth-comparison options (``cascades.cascade_visibility``, ``pcf.py``;
        ``pcf_radius_m`` in metres, converted per cascade, wins over ``pcf_radius``).
    msm_alpha, moment_depth_bias, vsm_min_variance, vsm_bleeding, msm_bound, msm_bleeding
        Moment options (``filterable.moment_visibility``).
    evsm_exponents, evsm_min_variance, evsm_bleeding
        EVSM's options (``filterable.moment_visibility``; the exponents of its maps).

    Returns
    -------
    (H, W) float32 ndarray
        1 lit, 0 shadowed.
    """
    if shadow_filter in TECHNIQUES:
        return moment_visibility(
            gbuffer, shadows, light_direction, shadow_filter, alpha=msm_alpha,
            depth_bias=moment_depth_bias, min_variance=vsm_min_variance, bleeding=vsm_bleeding,
            blend=blend, msm_bound=msm_bound, msm_bleeding=msm_bleeding,
            evsm_exponents=evsm_exponents, evsm_min_variance=evsm_min_variance,
            evsm_bleeding=evsm_bleeding,
        )  # fmt: skip
    if shadow_filter not in ("hard", "pcf"):
        valid = ", ".join(("hard", "pcf", *TECHNIQUES))
        raise ValueError(f"shadow_filter must be one of {valid}, got {shadow_filter!r}")
    return cascade_visibility(
        gbuffer, shadows, light_direction, shadow_filter, blend=blend, kernel=pcf_kernel,
        radius=pcf_radius, taps=pcf_taps, bias=bias, seed=seed, tap=pcf_tap,
        radius_m=pcf_radius_m,
    )  # fmt: skip
