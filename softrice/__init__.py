"""softrice: a NumPy + Numba software rasterizer and teaching kit for real-time shadows.

See README.md for a tour and ``lessons/`` for step-through tutorials.
"""

from softrice import (
    cascades,
    filterable,
    filtering,
    images,
    lightspace,
    msm,
    pcf,
    reduce,
    reference,
    splits,
    transforms,
    vsm,
)
from softrice.gbuffer import GBuffer, build_gbuffer
from softrice.pipeline import Frame, render
from softrice.raster import RasterResult, coverage_count, rasterize
from softrice.scene import Camera, DirectionalLight, Mesh, Scene, load_scene
from softrice.scenes import builtin_scene, builtin_scenes

__all__ = [
    "Camera",
    "DirectionalLight",
    "Frame",
    "GBuffer",
    "Mesh",
    "RasterResult",
    "Scene",
    "build_gbuffer",
    "cascades",
    "filterable",
    "filtering",
    "builtin_scene",
    "builtin_scenes",
    "coverage_count",
    "images",
    "lightspace",
    "load_scene",
    "msm",
    "pcf",
    "rasterize",
    "reduce",
    "reference",
    "render",
    "splits",
    "transforms",
    "vsm",
]
__version__ = "0.1.0"
