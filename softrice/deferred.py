"""Deferred shading: the G-buffer, the light and the per-pixel terms become a colour.

    colour = albedo * (ambient * (1 - obscurance) + sun * max(N . L, 0) * visibility)

in linear light, with L = -light.direction (toward the sun). ``visibility`` is the shadow
term in [0, 1] (1 = fully lit) and ``obscurance`` the volumetric obscurance in [0, 1]
(0 = open); either may be None (no shadows / no obscurance). The result is linear; PNG
output applies exposure and the sRGB curve (``to_display``). This is the Lambertian model of
the seed's deferred renderer; lesson 02 shows it on the G-buffer, lesson 16 term by term on
the sushi bar with shadows and obscurance on and off. The debug views of a frame (cascade
colours, shadow-texel density, visibility only, obscurance only, normals, depth) are
``Frame.views()`` in ``pipeline.py``; ``softrice render`` writes them all.

Note that a flat, open surface has obscurance 0.5 (half of its sphere is below it), so with
obscurance on, the ambient term of open ground is ``ambient / 2``.
"""

from __future__ import annotations

import numpy as np

from softrice.gbuffer import GBuffer
from softrice.images import linear_to_srgb
from softrice.scene import DirectionalLight


def shade(
    gbuffer: GBuffer,
    light: DirectionalLight,
    visibility: np.ndarray | None = None,
    obscurance: np.ndarray | None = None,
    ambient: float = 0.25,
    sky_color=(1.0, 1.0, 1.0),
) -> np.ndarray:
    """Linear colour (H, W, 3) float32; NaN where the G-buffer is empty.

    The sun's radiance is ``light.color * light.intensity``; ``ambient`` scales the sky.
    """
    sun_color = np.asarray(light.color, dtype=np.float64) * light.intensity
    n_dot_l = np.clip(gbuffer.normal.astype(np.float64) @ light.to_light, 0.0, None)
    direct = n_dot_l
    if visibility is not None:
        direct = direct * visibility
    indirect = np.full_like(direct, ambient)
    if obscurance is not None:
        indirect = indirect * (1.0 - obscurance)
    light = indirect[..., None] * np.asarray(sky_color) + direct[..., None] * sun_color
    return (gbuffer.albedo * light).astype(np.float32)


def to_display(image: np.ndarray, exposure: float = 1.0, background=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Exposure, clamp and sRGB encoding of a linear image; NaN pixels get ``background``."""
    out = np.clip(np.asarray(image, dtype=np.float32) * exposure, 0.0, 1.0)
    empty = np.isnan(out).any(axis=-1)
    out = linear_to_srgb(np.nan_to_num(out))
    out[empty] = background
    return out
