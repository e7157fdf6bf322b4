"""Volumetric obscurance on the camera's depth buffer: one module per technique.

* ``line_sampling``: the seed's line samples of the sphere (Loos and Sloan 2010), lesson 13;
* ``area_sampling``: mean and standard deviation of the footprint's depths (from summed-area
  tables by default, from the seed's mipmaps with ``footprint="mip"``), the seed's ``V_c``
  term, lesson 14;
* ``mbvo``: moment-based volumetric obscurance, four depth moments and their canonical
  three-point representation (``softrice.shadows.msm``), lesson 15;
* ``hemisphere``: any technique's centred sphere remapped to the half ball above the surface
  (open ground unoccluded), ``render``'s default;
* ``bilateral``: a depth-aware blur of line sampling's noise.

``softrice.reference.exhaustive_obscurance`` is the ground truth they converge to (line
sampling) or approximate (area sampling, MBVO). Shared conventions: ``_common.py``.
"""

from __future__ import annotations

from softrice.obscurance._common import default_radius, focal_pixels, pixel_radius

METHODS = ("ls", "as", "mbvo")

__all__ = ["METHODS", "default_radius", "focal_pixels", "pixel_radius"]
