"""softrice: a NumPy + Numba software rasterizer and teaching kit for real-time shadows.

See README.md for a tour and ``lessons/`` for step-through tutorials.
"""

from softrice import transforms
from softrice.raster import RasterResult, coverage_count, rasterize

__all__ = ["RasterResult", "coverage_count", "rasterize", "transforms"]
__version__ = "0.1.0"
