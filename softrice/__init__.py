"""softrice: a NumPy + Numba software rasterizer and teaching kit for real-time shadows.

The package follows the pipeline of a frame: ``raster`` (the visibility buffer) ->
``gbuffer`` -> ``shadows/`` (light space, splits, cascades, filters, moment maps) ->
``obscurance/`` -> ``deferred`` (shading), tied together by ``pipeline.render``. Ground
truth is in ``reference/``, scenes in ``scene`` and ``scenes/``, and what is not a
technique (the command line, the speed/accuracy sweeps) in ``tools/``. See README.md for a
tour and ``lessons/`` for step-through tutorials.
"""

import importlib
import importlib.abc
import importlib.util
import sys

# first: BLAS threads, NumPy's huge pages and Numba's idle OpenMP threads, set before NumPy
# starts (softrice/_environment.py says why)
from softrice import (
    _environment,  # noqa: F401
    images,
    motion,
    reference,
    transforms,
)
from softrice.gbuffer import GBuffer, build_gbuffer
from softrice.motion import CameraPath, camera_path, render_path
from softrice.pipeline import Frame, render
from softrice.raster import RasterResult, coverage_count, rasterize
from softrice.scene import Camera, DirectionalLight, Mesh, Scene
from softrice.scenes import builtin_scene, builtin_scenes, load_scene
from softrice.shadows import (
    cascades,
    filterable,
    filtering,
    lightspace,
    msm,
    pcf,
    reduce,
    splits,
    vsm,
)

# A frame's large temporaries (MBVO's 37 MB table at 720p) reuse freed heap pages instead of
# fresh, page-faulted mappings: the balanced 720p frame 0.54-0.57 -> 0.50 s, no higher peak
# memory (`SOFTRICE_MALLOC_REUSE=0` turns it off; benchmarks/RESULTS.md, "Issue 15, second
# pass").
images.reuse_freed_memory()

# Modules that moved keep their old import path: ``import softrice.msm`` is
# ``softrice.shadows.msm`` (the same module object), loaded only when asked for.
_MOVED = {
    **{f"softrice.{m}": f"softrice.shadows.{m}" for m in sys.modules["softrice.shadows"].__all__},
    **{f"softrice.{m}": f"softrice.tools.{m}" for m in ("cli", "tradeoff", "llvmpipe")},
}


class _MovedModule(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Import finder and loader that hands out a moved module under its old name."""

    def find_spec(self, name, path=None, target=None):
        if name not in _MOVED:
            return None
        return importlib.util.spec_from_loader(name, self)

    def create_module(self, spec):
        module = importlib.import_module(_MOVED[spec.name])
        self._spec = module.__spec__  # the import system overwrites it with the alias's
        return module

    def exec_module(self, module):
        module.__spec__ = self._spec


if not any(isinstance(f, _MovedModule) for f in sys.meta_path):
    sys.meta_path.append(_MovedModule())

__all__ = [
    "Camera",
    "CameraPath",
    "DirectionalLight",
    "Frame",
    "GBuffer",
    "Mesh",
    "RasterResult",
    "Scene",
    "build_gbuffer",
    "builtin_scene",
    "builtin_scenes",
    "camera_path",
    "cascades",
    "coverage_count",
    "filterable",
    "filtering",
    "images",
    "lightspace",
    "load_scene",
    "motion",
    "msm",
    "pcf",
    "rasterize",
    "reduce",
    "reference",
    "render",
    "render_path",
    "splits",
    "transforms",
    "vsm",
]
__version__ = "0.1.0"
