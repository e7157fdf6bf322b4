"""Variance shadow maps: two moments, the one-sided Chebyshev bound, light-bleeding reduction.

Donnelly and Lauritzen, "Variance Shadow Maps", I3D 2006. Instead of a depth, each shadow-map
texel stores the first two moments of the light-space depth ``z`` of the occluders it sees,
``b = (E[z], E[z**2])`` (``moments``). Moments can be filtered like colours (Gaussian blur,
mipmaps, MSAA resolve: ``filtering.py``): the filtered texel holds the moments of the depth
distribution under the filter footprint. A fragment at depth ``z_f`` is lit by the fraction
``P(z >= z_f)`` of that distribution that is not in front of it, and the one-sided Chebyshev
(Cantelli) inequality bounds that fraction from above (the paper's equation 5)::

    mu = b1,  sigma2 = max(b2 - b1**2, min_variance)
    p_max = sigma2 / (sigma2 + (z_f - mu)**2)   if z_f > mu,   1 otherwise

``chebyshev`` computes ``p_max``. The bound is exact for a single occluder depth (one depth in
the footprint: ``p_max`` is 1 in front of it and falls to ``min_variance / (min_variance + d**2)``
a distance ``d`` behind), and never below the true visibility, so errors are light, never
shadow. ``min_variance`` keeps ``sigma2`` positive where the float subtraction
``b2 - b1**2`` cancels (it is the catastrophic cancellation of lesson 12_precision).

Light bleeding: with two occluders at ``z1 < z2`` in one footprint over a receiver at
``z3 > z2``, the receiver is fully shadowed, but ``mu`` lies between ``z1`` and ``z2`` and
``sigma2`` is large, so ``p_max`` at ``z3`` is well above 0: light leaks through the nearer
occluder's penumbra. ``reduce_light_bleeding`` (Lauritzen, "Summed-Area Variance Shadow
Maps", GPU Gems 3, chapter 8) maps ``[0, amount]`` to 0 and rescales ``[amount, 1]`` to
``[0, 1]``: leaks below ``amount`` vanish, at the price of darker, harder penumbrae.
``vsm_visibility`` is the two in a row.

Depth convention: window depth of the light's view, in [0, 1], larger is farther from the light
(empty shadow-map texels are cleared to 1.0). Visibility 1 is lit, 0 is shadowed.

NaN: a texel whose moments hold NaN or an infinity, or a fragment whose ``z_f`` is NaN or
infinite, gives NaN visibility (an empty G-buffer pixel stays NaN, as ``frame.visibility``).
``moments`` maps a NaN depth to NaN moments.

Lesson 09_vsm shows the moments, the bound, the leak and its reduction; lesson 12_precision the
float32 cancellation.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from softrice import validation

__all__ = ["chebyshev", "moments", "reduce_light_bleeding", "vsm_visibility"]

_FLOATS = (np.float32, np.float64)


def moments(depth: np.ndarray, dtype=np.float32) -> np.ndarray:
    """The VSM moments ``(z, z**2)`` of a depth buffer: ``(...)`` -> ``(..., 2)`` in ``dtype``.

    ``z**2`` is computed in float64 from the depth and rounded once to ``dtype`` (float32, what a
    RG32F render target holds, or float64). NaN depths give NaN moments.

    Parameters
    ----------
    depth : numpy.ndarray
        Window depths of the light's view in [0, 1], any shape (a shadow map (S, S), or
        (samples, S, S) with MSAA).
    dtype : {numpy.float32, numpy.float64}, optional
        The storage precision of the moments.

    Returns
    -------
    numpy.ndarray
        ``depth.shape + (2,)`` moments ``(z, z**2)`` in ``dtype``.

    References
    ----------
    .. [1] W. Donnelly and A. Lauritzen, I3D 2006 (the moments): see :func:`chebyshev`.

    Examples
    --------
    >>> moments(np.array([0.5, 1.0]), dtype=np.float64).tolist()
    [[0.5, 0.25], [1.0, 1.0]]
    """
    dt = validation.float_type(dtype)
    z = np.asarray(depth)
    if not (np.issubdtype(z.dtype, np.floating) or np.issubdtype(z.dtype, np.integer)):
        raise ValueError(f"depth must be a float array of depths in [0, 1], got {z.dtype}")
    z = z.astype(np.float64)
    out = np.empty((*z.shape, 2), dt)
    out[..., 0] = z
    out[..., 1] = z * z
    return out


@njit(cache=True, parallel=True)
def _chebyshev(b1, b2, z_f, min_variance, out):
    for i in prange(out.shape[0]):
        m, m2, z = b1[i], b2[i], z_f[i]
        if not (np.isfinite(m) and np.isfinite(m2) and np.isfinite(z)):
            out[i] = np.nan
        elif z <= m:
            out[i] = 1.0
        else:
            var = max(m2 - m * m, min_variance[i])
            d = z - m
            out[i] = var / (var + d * d)


def chebyshev(
    b: np.ndarray, z_f: np.ndarray | float, min_variance: float | np.ndarray = 1e-5, dtype=None
) -> np.ndarray:
    """The one-sided Chebyshev upper bound ``p_max`` on the visibility ``P(z >= z_f)``.

    ``b``: ``(..., 2)`` moments ``(E[z], E[z**2])``; ``z_f``: fragment depths broadcastable to
    ``b.shape[:-1]``. ``sigma2 = max(b2 - b1**2, min_variance)``; ``p_max = sigma2 / (sigma2 +
    (z_f - b1)**2)`` for ``z_f > b1``, exactly 1 for ``z_f <= b1``. Values in ``(0, 1]``
    (NaN where an input is not finite, see the module docstring). ``dtype``: the precision of
    the arithmetic and of the result; default the dtype of ``b`` when it is float32 or
    float64, else float64. ``min_variance >= 0``, one number or one per fragment (an array
    broadcastable like ``z_f``: EVSM scales it per fragment, ``evsm.py``); with 0 a
    single-depth texel gives exactly 0 behind it (``sigma2`` may then be 0, but
    ``z_f - b1 > 0`` there, so no 0/0).

    Parameters
    ----------
    b : numpy.ndarray
        ``(..., 2)`` (filtered) moments ``(E[z], E[z**2])`` of window depths.
    z_f : numpy.ndarray or float
        Fragment window depths, broadcastable to ``b.shape[:-1]``.
    min_variance : float or numpy.ndarray, optional
        Lower bound of the variance, ``>= 0`` (an array: broadcastable to ``b.shape[:-1]``).
    dtype : {None, numpy.float32, numpy.float64}, optional
        Precision of the arithmetic and of the result (None: see above).

    Returns
    -------
    numpy.ndarray
        ``p_max`` of shape ``broadcast(b.shape[:-1], z_f.shape, min_variance.shape)``.

    References
    ----------
    .. [1] W. Donnelly and A. Lauritzen, "Variance Shadow Maps", I3D 2006 (the one-tailed
       Chebyshev bound). https://doi.org/10.1145/1111411.1111440

    Examples
    --------
    Mean 0.5 and variance 0.26 - 0.25 = 0.01: a fragment 0.1 behind the mean gets
    ``0.01 / (0.01 + 0.1**2) = 0.5``; one in front of the mean is lit.

    >>> chebyshev(np.array([[0.5, 0.26], [0.5, 0.26]]), np.array([0.6, 0.4])).round(9).tolist()
    [0.5, 1.0]
    """
    b = np.asarray(b)
    if b.ndim < 1 or b.shape[-1] != 2:
        raise ValueError(f"b must be an (..., 2) array of moments (z, z**2), got shape {b.shape}")
    if dtype is None:
        dtype = b.dtype if b.dtype in _FLOATS else np.float64
    dt = validation.float_type(dtype)
    mv = _min_variance(min_variance)
    zf = np.asarray(z_f)
    try:
        shape = np.broadcast_shapes(b.shape[:-1], zf.shape, mv.shape)
    except ValueError:
        raise ValueError(
            f"z_f and min_variance must broadcast to b.shape[:-1] = {b.shape[:-1]}, got "
            f"shapes {zf.shape} and {mv.shape}"
        ) from None
    b1 = np.ascontiguousarray(np.broadcast_to(b[..., 0], shape), dtype=dt).ravel()
    b2 = np.ascontiguousarray(np.broadcast_to(b[..., 1], shape), dtype=dt).ravel()
    zz = np.ascontiguousarray(np.broadcast_to(zf, shape), dtype=dt).ravel()
    floor = np.ascontiguousarray(np.broadcast_to(mv, shape), dtype=dt).ravel()
    out = np.empty(b1.shape, dt)
    _chebyshev(b1, b2, zz, floor, out)
    return out.reshape(shape)


def _min_variance(min_variance) -> np.ndarray:
    """``min_variance`` checked: one number or an array of numbers, all finite and >= 0."""
    if np.ndim(min_variance) == 0:
        return np.asarray(validation.number(min_variance, "min_variance", 0.0))
    mv = validation.real_array(min_variance, "min_variance").astype(np.float64)
    if not np.all(np.isfinite(mv) & (mv >= 0)):
        raise ValueError("min_variance must hold finite numbers >= 0")
    return mv


def reduce_light_bleeding(p: np.ndarray | float, amount: float) -> np.ndarray:
    """Lauritzen's light-bleeding reduction: ``clamp((p - amount) / (1 - amount), 0, 1)``.

    ``amount`` in ``[0, 1)``: visibilities up to ``amount`` become 0, 1 stays 1, the rest is
    rescaled linearly. ``amount = 0`` only clamps to [0, 1]. NaN stays NaN. The result has
    ``p``'s dtype when it is float32 or float64, else float64.

    Parameters
    ----------
    p : numpy.ndarray or float
        Visibilities, typically :func:`chebyshev` bounds.
    amount : float
        The visibility mapped to 0, in [0, 1).

    Returns
    -------
    numpy.ndarray
        The rescaled visibilities in [0, 1], ``p``'s shape.

    References
    ----------
    .. [1] A. Lauritzen, "Summed-Area Variance Shadow Maps", GPU Gems 3, chapter 8 (light
       bleeding).
       https://developer.nvidia.com/gpugems/gpugems3/part-ii-light-and-shadows/chapter-8-summed-area-variance-shadow-maps

    Examples
    --------
    >>> reduce_light_bleeding(np.array([0.1, 0.55, 1.0]), 0.1).round(9).tolist()
    [0.0, 0.5, 1.0]
    """
    a = validation.number(
        amount, "amount", 0.0, 1.0, hi_open=True, what="a number in [0, 1) (0 = off)"
    )
    p = np.asarray(p)
    dt = p.dtype if p.dtype in _FLOATS else np.dtype(np.float64)
    p = p.astype(dt, copy=False)
    out = (p - dt.type(a)) / dt.type(1.0 - a)
    return np.clip(out, dt.type(0.0), dt.type(1.0))


def vsm_visibility(
    b: np.ndarray,
    z_f: np.ndarray | float,
    min_variance: float = 1e-5,
    bleeding: float = 0.0,
    dtype=None,
) -> np.ndarray:
    """VSM light visibility in [0, 1]: ``reduce_light_bleeding(chebyshev(b, z_f), bleeding)``.

    Parameters
    ----------
    b, z_f, min_variance
        As in :func:`chebyshev`.
    bleeding : float, optional
        The light-bleeding reduction amount in [0, 1) (0 = the plain bound).
    dtype : {None, numpy.float32, numpy.float64}, optional
        Precision of the arithmetic, as in :func:`chebyshev`.

    Returns
    -------
    numpy.ndarray
        Visibility in [0, 1] (1 = lit), shape ``broadcast(b.shape[:-1], z_f.shape)``.

    References
    ----------
    .. [1] W. Donnelly and A. Lauritzen, "Variance Shadow Maps", I3D 2006 (the one-tailed
       Chebyshev bound). https://doi.org/10.1145/1111411.1111440
    .. [2] A. Lauritzen, "Summed-Area Variance Shadow Maps", GPU Gems 3, chapter 8 (light
       bleeding).
       https://developer.nvidia.com/gpugems/gpugems3/part-ii-light-and-shadows/chapter-8-summed-area-variance-shadow-maps

    Examples
    --------
    The bound 0.5 of the :func:`chebyshev` example, with bleeding 0.2: ``(0.5 - 0.2) / 0.8``.

    >>> float(vsm_visibility(np.array([0.5, 0.26]), 0.6, bleeding=0.2).round(9))
    0.375
    """
    return reduce_light_bleeding(chebyshev(b, z_f, min_variance, dtype), bleeding)
