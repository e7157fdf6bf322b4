"""Open ground unoccluded: the centred sphere's obscurance remapped to the upper hemisphere.

Loos and Sloan's volumetric obscurance (I3D 2010; ``_common.py``) measures the share ``O`` of
a ball of radius ``R`` *centred* on the surface point. The talk keeps that sphere
(``obscurance_remap="sphere"``): a flat open surface has half of its ball below it and gets
``O = 1/2``, so the ambient term ``ambient (1 - O)`` of open ground is halved and most of
what obscurance does to an image is a global dimming. Later ambient occlusion counts only the
half ball on the side of the surface normal (the hemisphere above the tangent plane); open
ground is then unoccluded (the hemisphere of Zhukov, Iones and Kronin's obscurances,
Eurographics Rendering Workshop 1998, and of screen-space AO since, e.g. Bavoil, Sainz and
Dimitrov's horizon-based AO, SIGGRAPH 2008 talks).

The depth-buffer techniques have no normal, but they need none for a remap. Where the half
ball below the tangent plane is solid (a point on the surface of a solid thicker than
``R``), the sphere's share is ``O = (1 + O_h) / 2`` with ``O_h`` the occupied share of the
upper half ball, so

    O_h = clip(2 O - 1, 0, 1),     accessibility A = 1 - O_h = clip(2 (1 - O), 0, 1)

(``obscurance_remap="hemisphere"``, ``render()``'s default). It is exact for a flat open
floor (0), a floor at the foot of a wall (a quarter ball of the half ball: 1/2) and every
crease between flat solids; where the lower half is not solid it is too open: on a convex
edge (``O < 1/2``, clipped to 0) and on zero-thickness sheets. The centred sphere, the
remap and its world-space truth, ``softrice.reference.world_obscurance(..., hemisphere=True)``
(the half ball on the side of the face normal that faces the camera), are compared in
``benchmarks/obscurance_contact.py`` (``benchmarks/RESULTS.md``). Lesson 16 shows the ambient
term before and after.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from softrice import validation

REMAPS = ("sphere", "hemisphere")


def hemisphere_remap(obscurance: ArrayLike) -> np.ndarray:
    """The upper half ball's occupied share ``clip(2 O - 1, 0, 1)`` of a centred ball's ``O``.

    Parameters
    ----------
    obscurance : array_like
        Obscurance of the centred ball in [0, 1] (any technique's output; NaN = empty).

    Returns
    -------
    numpy.ndarray
        Same shape, float32 in [0, 1] (0 = open, also on open ground), NaN where empty.

    Examples
    --------
    Open ground, a floor at the foot of a wall (3/4 of the ball solid), a convex edge:

    >>> hemisphere_remap([0.5, 0.75, 0.3, np.nan]).tolist()
    [0.0, 0.5, 0.0, nan]
    """
    o = np.asarray(obscurance)
    if o.dtype.kind not in "fiub":
        raise ValueError(f"obscurance must be an array of numbers in [0, 1], got {o.dtype}")
    o = o.astype(np.float64)
    return np.clip(2.0 * o - 1.0, 0.0, 1.0).astype(np.float32)


def apply_remap(obscurance: ArrayLike, remap: str) -> np.ndarray:
    """``obscurance`` as ``remap`` asks (``render``'s ``obscurance_remap``).

    Parameters
    ----------
    obscurance : array_like
        Obscurance of the centred ball in [0, 1] (NaN = empty).
    remap : {"sphere", "hemisphere"}
        ``"sphere"``: unchanged (float32); ``"hemisphere"``: :func:`hemisphere_remap`.

    Returns
    -------
    numpy.ndarray
        Same shape, float32.

    Examples
    --------
    >>> apply_remap(np.array([0.5, 0.75]), "sphere").tolist()
    [0.5, 0.75]
    >>> apply_remap(np.array([0.5, 0.75]), "hemisphere").tolist()
    [0.0, 0.5]
    """
    remap = validation.choice(remap, "obscurance_remap", REMAPS)
    if remap == "sphere":
        return np.asarray(obscurance, np.float32)
    return hemisphere_remap(obscurance)
