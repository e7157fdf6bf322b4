"""Scenes and small tools the lessons share (no lesson imports another lesson)."""

from __future__ import annotations

import numpy as np

import softrice as sr
from softrice.scenes import primitives
from softrice.shadows import filtering


def _lifted(mesh, y: float):
    m = np.eye(4)
    m[1, 3] = y
    return mesh.transformed(m)


def overlapping_casters() -> sr.Scene:
    """A table top (y = 0.6 m) over the ground and a small slab high above it (y = 2 m),
    under a vertical sun, seen from under the table: the classic light-bleeding set-up of
    variance shadow maps (lessons 09 and 10)."""
    ground = primitives.plane(size=10.0, subdivisions=2)
    table = _lifted(primitives.box((3.0, 0.05, 3.0)), 0.6)
    high = _lifted(primitives.box((1.2, 0.1, 1.2)), 2.0)
    camera = sr.Camera.look_at((0.0, 0.3, 2.2), (0.0, 0.0, -1.0), near=0.05, far=30.0)
    light = sr.DirectionalLight((0.0, -1.0, 0.0))
    return sr.Scene([ground, table, high], camera, light, name="overlapping casters")


def footprint(depth: np.ndarray, i: int, j: int, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """The depth distribution a Gaussian-blurred texel (i, j) holds the moments of.

    The depths of the (S, S) map under the taps of ``filtering.gaussian_kernel(sigma)``
    (edges clamped, as ``gaussian_blur`` does), equal depths merged. Returns (depths,
    weights) sorted by depth, the weights summing to 1 (lessons 09 and 10).
    """
    k = filtering.gaussian_kernel(sigma)
    r = len(k) // 2
    rows = np.clip(np.arange(i - r, i + r + 1), 0, depth.shape[0] - 1)
    cols = np.clip(np.arange(j - r, j + r + 1), 0, depth.shape[1] - 1)
    depths, where = np.unique(depth[np.ix_(rows, cols)].astype(np.float64), return_inverse=True)
    return depths, np.bincount(where.ravel(), weights=np.outer(k, k).ravel())
