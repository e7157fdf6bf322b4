"""A depth-aware (bilateral) blur for line sampling's noise.

Line sampling (``line_sampling.py``) with few samples is noisy: each pixel's rotated pattern
gives it an independent error. Real-time renderers blur that noise away, but a plain blur
also carries the darkness of a crease across a silhouette onto the open background behind
it. A bilateral filter (Tomasi and Manduchi, ICCV 1998) weights each neighbour by its screen
distance *and* by how close its depth is; used on ambient occlusion with the depth buffer as
the guide (a "cross" or "joint" bilateral, as in the SSAO blurs of real-time engines), it
averages noise along a surface and stops at depth edges:

    O'(p) = sum_q w(p, q) O(q) / sum_q w(p, q),
    w(p, q) = exp(-|p - q|^2 / (2 sigma^2)) * exp(-(z_q - z_p)^2 / (2 (tau z_p)^2))

over the pixels ``q`` within ``ceil(3 sigma)`` pixels of ``p`` (a square window), ``sigma``
in pixels, ``z`` view depths and ``tau`` the depth tolerance *relative* to the pixel's depth
(a slanted floor's depth changes by a fixed share of the depth per pixel, whatever its
distance). Empty pixels (NaN depth) neither get nor give a value. The cost is
``(2 ceil(3 sigma) + 1)^2`` taps per pixel; the filter is not separable (the depth weight
depends on both pixels), so this is the exact 2D form. ``softrice tradeoff``'s obscurance
family scores ``ls`` with and without it against both truths; lesson 13 shows it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from numpy.typing import ArrayLike

from softrice import validation
from softrice.obscurance._common import check_view_depth

MAX_SIGMA = 32.0  # pixels


@njit(cache=True)
def _pixel(values, depth, i, j, reach, inv_2s2, tau):
    height, width = depth.shape
    z_p = depth[i, j]
    inv_2t2 = 0.5 / (tau * z_p) ** 2
    num = 0.0
    den = 0.0
    for y in range(max(i - reach, 0), min(i + reach + 1, height)):
        for x in range(max(j - reach, 0), min(j + reach + 1, width)):
            z_q = depth[y, x]
            o_q = values[y, x]
            if math.isnan(z_q) or math.isnan(o_q):
                continue
            d2 = float((y - i) ** 2 + (x - j) ** 2)
            w = math.exp(-d2 * inv_2s2 - (z_q - z_p) ** 2 * inv_2t2)
            num += w * o_q
            den += w
    return num / den if den > 0.0 else values[i, j]


@njit(cache=True, parallel=True)
def _kernel(values, depth, reach, inv_2s2, tau, out):
    height, width = depth.shape
    for i in prange(height):
        for j in range(width):
            if math.isnan(depth[i, j]) or math.isnan(values[i, j]):
                out[i, j] = np.nan
            else:
                out[i, j] = _pixel(values, depth, i, j, reach, inv_2s2, tau)


def bilateral_blur(
    obscurance: ArrayLike,
    view_depth: ArrayLike,
    sigma: float,
    depth_tolerance: float = 0.02,
) -> np.ndarray:
    """(H, W) float32 obscurance blurred along surfaces, not across depth edges.

    Parameters
    ----------
    obscurance : array_like
        (H, W) obscurance (any technique; NaN where empty).
    view_depth : array_like
        (H, W) view depths, the guide (``GBuffer.view_depth``; NaN = empty).
    sigma : float
        The spatial Gaussian's standard deviation in pixels (0 .. 32; 0 returns the input).
    depth_tolerance : float, optional
        ``tau``: the depth Gaussian's standard deviation as a share of the pixel's view depth.

    Returns
    -------
    numpy.ndarray
        (H, W) float32, NaN where either input is NaN.

    References
    ----------
    C. Tomasi and R. Manduchi, "Bilateral filtering for gray and color images", ICCV 1998.
    https://doi.org/10.1109/ICCV.1998.710815

    Examples
    --------
    Noise on one wall is averaged; the step to a wall twice as far stays sharp:

    >>> o = np.tile([0.4, 0.6, 0.4, 0.9, 0.9], (3, 1))
    >>> d = np.tile([1.0, 1.0, 1.0, 2.0, 2.0], (3, 1))
    >>> bilateral_blur(o, d, 1.0)[1].astype(float).round(2).tolist()
    [0.47, 0.49, 0.47, 0.9, 0.9]
    """
    depth = np.ascontiguousarray(check_view_depth(view_depth), dtype=np.float64)
    values = np.asarray(obscurance)
    if values.shape != depth.shape:
        raise ValueError(
            f"obscurance must have view_depth's shape {depth.shape}, got {values.shape}"
        )
    values = np.ascontiguousarray(values, dtype=np.float64)
    sigma = validation.number(sigma, "sigma", 0.0, MAX_SIGMA, unit="pixels")
    tau = validation.number(depth_tolerance, "depth_tolerance", 0.0, lo_open=True,
                            what="a positive share of the view depth")  # fmt: skip
    if sigma == 0.0:
        return np.where(np.isnan(depth), np.nan, values).astype(np.float32)
    out = np.empty(depth.shape, np.float64)
    _kernel(values, depth, int(math.ceil(3.0 * sigma)), 0.5 / sigma**2, tau, out)
    return out.astype(np.float32)
