"""Shared pieces of the area-sampling and MBVO tests: a float64 brute-force box mean and the
tilted-plane ("floor") case with its roughness measure."""

from __future__ import annotations

import numpy as np

from softrice.obscurance._common import focal_pixels, pixel_radius
from softrice.reference import exhaustive_obscurance

FOV = 60.0


def brute_box_mean(img: np.ndarray, i: int, j: int, a: float) -> np.ndarray:
    """Mean of ``img`` (H, W, C) over the square of half-width ``a`` around pixel centre
    (j + 1/2, i + 1/2), clipped to the screen, texels weighted by covered area (float64)."""
    h, w = img.shape[:2]
    if a <= 0.5:
        return img[i, j].astype(np.float64)
    x0, x1 = max(j + 0.5 - a, 0.0), min(j + 0.5 + a, float(w))
    y0, y1 = max(i + 0.5 - a, 0.0), min(i + 0.5 + a, float(h))
    k = np.arange(w)
    wx = np.clip(np.minimum(k + 1, x1) - np.maximum(k, x0), 0.0, None)
    k = np.arange(h)
    wy = np.clip(np.minimum(k + 1, y1) - np.maximum(k, y0), 0.0, None)
    weight = wy[:, None] * wx[None, :]
    return (weight[..., None] * img).sum(axis=(0, 1)) / weight.sum()


def perspective_floor(h=128, w=96, c0=8.0):
    """View depth of a plane seen at an angle: 1 / depth affine in the row (f / (i + c0))."""
    i = np.arange(h) + 0.5
    return np.repeat((focal_pixels(h, FOV) / (i + c0))[:, None], w, axis=1)


def roughness(o: np.ndarray, rows: np.ndarray) -> float:
    """Largest |second difference| down the middle column over ``rows`` (a boolean mask)."""
    col = o[:, o.shape[1] // 2].astype(np.float64)
    keep = rows[1:-1] & rows[:-2] & rows[2:]
    return float(np.abs(np.diff(col, 2))[keep].max())


def floor_case():
    """The tilted plane, the sphere radius (r_px 8 .. 45 on the kept rows), the rows whose disk
    stays on screen, and the roughness of the exact integral there."""
    z = perspective_floor()
    r = 0.5
    r_px = pixel_radius(z, r, FOV)[:, 0]
    i = np.arange(z.shape[0]) + 0.5
    rows = (i - r_px > 0) & (i + r_px < z.shape[0])
    return z, r, rows, roughness(exhaustive_obscurance(z, r, FOV), rows)
