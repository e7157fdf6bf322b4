"""What the three obscurance techniques share: input checks and the sphere's screen footprint.

Volumetric obscurance (Loos and Sloan, I3D 2010; docs/techniques.md) at a pixel is the
fraction of a sphere of world radius ``R``, centred on the pixel's surface point, that lies
behind the depth buffer (is "occupied"). All three techniques here work on the camera's
*view depth* buffer (``GBuffer.view_depth``: positive metres along the camera's forward axis,
NaN where the pixel sees nothing) and approximate the sphere by lines parallel to the view
axis through its screen-space projection, a disk of radius

    r_px = R * f / d,      f = (H / 2) / tan(fov_y / 2)   (pixels per metre at depth 1)

around the pixel centre ``(j + 0.5, i + 0.5)`` (square pixels: the camera's aspect is W / H).
A line at unit-disk offset ``p`` crosses the sphere on the chord ``[d - v R, d + v R]`` of
half-length ``v R``, ``v = sqrt(1 - |p|^2)``.

Conventions all three follow (and the reference in ``softrice.reference``):

* an empty pixel (NaN view depth) gets obscurance NaN; an empty texel inside a footprint is
  open space (it occupies nothing);
* samples of the disk that fall outside the screen are dropped (they carry no weight);
* results are float32 in [0, 1], 0 = open, 0.5 for a flat open surface (the centred sphere;
  ``render``'s default ``obscurance_remap="hemisphere"`` maps it to 0: ``hemisphere.py``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from softrice import validation


def check_view_depth(view_depth: ArrayLike, name: str = "view_depth") -> np.ndarray:
    """(H, W) float32/float64 view depths, positive or NaN (empty); else ValueError."""
    d = np.asarray(view_depth)
    if d.ndim != 2 or d.shape[0] < 1 or d.shape[1] < 1:
        raise ValueError(
            f"{name} must be an (H, W) array of view depths (GBuffer.view_depth), "
            f"got shape {d.shape}"
        )
    validation.float_dtype(d, name, "NaN where empty")
    with np.errstate(invalid="ignore"):
        bad = ~np.isnan(d) & ~(d > 0.0)
    if bad.any() or np.isinf(d).any():
        raise ValueError(
            f"{name} must be positive finite depths or NaN (empty); "
            f"found {int(bad.sum() + np.isinf(d).sum())} other values"
        )
    return d


def check_radius(radius: float, name: str = "radius") -> float:
    """A positive finite world-space sphere radius."""
    return validation.number(radius, name, 0.0, lo_open=True, what="a positive number of metres")


def check_fov(fov_y: float) -> float:
    """The camera's vertical field of view in degrees, in (0, 180)."""
    what = "degrees in (0, 180) (Camera.fov_y)"
    return validation.number(fov_y, "fov_y", 0.0, 180.0, lo_open=True, hi_open=True, what=what)


def focal_pixels(height: int, fov_y: float) -> float:
    """Pixels per metre at view depth 1: ``(H / 2) / tan(fov_y / 2)``."""
    return 0.5 * height / math.tan(math.radians(check_fov(fov_y)) / 2.0)


def pixel_radius(view_depth: np.ndarray, radius: float, fov_y: float) -> np.ndarray:
    """(H, W) float64 radius in pixels of the sphere's projected disk (NaN where empty)."""
    d = check_view_depth(view_depth).astype(np.float64)
    return check_radius(radius) * focal_pixels(d.shape[0], fov_y) / d


def default_radius(view_depth: np.ndarray) -> float:
    """``render``'s default sphere radius: 5 % of the median view depth of the covered
    pixels (so the footprint is tens of pixels wide whatever the scene's units)."""
    d = check_view_depth(view_depth)
    covered = d[~np.isnan(d)]
    if covered.size == 0:
        return 1.0
    return 0.05 * float(np.median(covered))
