"""The G-buffer: per-pixel surface attributes interpolated from the visibility buffer.

A *visibility buffer* (Burns and Hunt, "The Visibility Buffer: A Cache-Friendly Approach to
Deferred Shading", JCGT 2013) stores only which triangle each pixel sees and where on it
(barycentrics). Every other attribute follows by interpolating the triangle's vertex data:

    position = b_0 p_0 + b_1 p_1 + b_2 p_2        (world space)
    normal   = normalize(b_0 n_0 + b_1 n_1 + b_2 n_2)   for smooth meshes,
               the face normal for flat ones
    view depth = -(V position).z                   (distance along the camera's forward axis)

The barycentrics are perspective-correct (see ``raster.py``), so interpolating world
positions gives the exact point on the triangle seen through the pixel. Normals are
two-sided: they are flipped to face the camera, so a plane seen from below is lit from
below. Lesson 02 (``lessons/02_visibility_buffer.py``) builds this step by step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numba import njit, prange

from softrice.raster import RasterResult

if TYPE_CHECKING:
    from softrice.scene import MergedGeometry


@dataclass
class GBuffer:
    """Per-pixel surface attributes; NaN (or -1 for ids) where no geometry was hit.

    position, normal, albedo: (H, W, 3) float32 world position, unit world normal (facing
    the camera) and linear albedo. view_depth: (H, W) float32 positive distance along the
    camera's forward axis. depth: (H, W) float32 window depth (1.0 where empty).
    triangle: (H, W) int32 index into the merged faces; mesh: (H, W) int32 mesh index.

    Attributes
    ----------
    position, normal, albedo : numpy.ndarray
        (H, W, 3) float32 world position (metres), unit world normal facing the camera,
        linear albedo; NaN where empty.
    view_depth : numpy.ndarray
        (H, W) float32 distance along the camera's forward axis in metres, NaN where empty.
    depth : numpy.ndarray
        (H, W) float32 window depth in [0, 1], 1.0 where empty.
    triangle, mesh : numpy.ndarray
        (H, W) int32 face index (into ``Scene.merged().faces``) and mesh index, -1 where
        empty.

    Examples
    --------
    A 1 x 2 G-buffer whose left pixel sees face 0 of mesh 0 and whose right pixel is empty
    (:func:`build_gbuffer` makes one from a visibility buffer):

    >>> empty = np.full((1, 2, 3), np.nan, np.float32)
    >>> ids = np.array([[0, -1]], np.int32)
    >>> depths = np.array([[2.0, np.nan]], np.float32), np.array([[0.8, 1.0]], np.float32)
    >>> g = GBuffer(empty, empty, empty, *depths, triangle=ids, mesh=ids)
    >>> g.shape, g.mask.tolist()
    ((1, 2), [[True, False]])
    """

    position: np.ndarray
    normal: np.ndarray
    albedo: np.ndarray
    view_depth: np.ndarray
    depth: np.ndarray
    triangle: np.ndarray
    mesh: np.ndarray

    @property
    def mask(self) -> np.ndarray:
        """(H, W) bool: True where a surface was hit."""
        return self.triangle >= 0

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W): the G-buffer's size in pixels."""
        return self.triangle.shape


def _sample0(raster: RasterResult) -> tuple[np.ndarray, np.ndarray]:
    if raster.samples > 1:
        return raster.triangle[0], raster.depth[0]
    return raster.triangle, raster.depth


def build_gbuffer(
    raster: RasterResult,
    geometry: MergedGeometry,
    view: np.ndarray,
    eye: np.ndarray | None = None,
) -> GBuffer:
    """Interpolate a G-buffer from a visibility buffer.

    ``geometry`` is the scene's merged geometry (``Scene.merged()``: positions, faces,
    face_mesh, albedo, face_normals, vertex_normals, smooth) that was rasterized;
    ``view`` the camera's 4x4 view matrix. With MSAA the G-buffer is that of sample 0.
    Lesson 02 (``lessons/02_visibility_buffer.py``) builds it step by step.

    Parameters
    ----------
    raster : RasterResult
        The visibility buffer, rasterized with ``bary=True``.
    geometry : MergedGeometry
        The merged geometry whose ``faces`` were rasterized.
    view : numpy.ndarray
        (4, 4) world -> view matrix of the camera.
    eye : numpy.ndarray or None, optional
        (3,) camera position in world (None: from ``view``), for two-sided normals.

    Returns
    -------
    GBuffer
        World position, normal, albedo, view depth, window depth, triangle and mesh ids.

    References
    ----------
    .. [1] C. A. Burns and W. A. Hunt, "The Visibility Buffer: A Cache-Friendly Approach to
       Deferred Shading", JCGT 2(2), 2013. https://jcgt.org/published/0002/02/04/

    Examples
    --------
    A camera 2 m above a plane, looking straight down: every pixel sees the plane at view
    depth 2 with the normal +y.

    >>> from softrice.raster import rasterize
    >>> from softrice.scene import Camera, merge_meshes
    >>> from softrice.scenes.primitives import plane
    >>> from softrice.transforms import to_clip
    >>> camera = Camera.look_at((0, 2, 0), (0, 0, 0), up=(0, 0, -1), near=0.5, far=10.0)
    >>> geometry = merge_meshes([plane(10.0)])
    >>> clip = to_clip(geometry.positions, camera.view_projection(1.0))
    >>> g = build_gbuffer(rasterize(clip, geometry.faces, 4, 4), geometry, camera.view)
    >>> g.view_depth.round(5).tolist()
    [[2.0, 2.0, 2.0, 2.0], [2.0, 2.0, 2.0, 2.0], [2.0, 2.0, 2.0, 2.0], [2.0, 2.0, 2.0, 2.0]]
    >>> (g.normal[0, 0] + 0.0).tolist()
    [0.0, 1.0, 0.0]
    """
    if raster.bary is None:
        raise ValueError("raster must carry barycentrics: rasterize(..., bary=True)")
    triangle, depth = _sample0(raster)
    height, width = triangle.shape
    view = np.ascontiguousarray(view, dtype=np.float64)
    eye = np.linalg.inv(view)[:3, 3] if eye is None else np.asarray(eye, dtype=np.float64)
    position = np.empty((height, width, 3), np.float32)
    normal = np.empty((height, width, 3), np.float32)
    albedo = np.empty((height, width, 3), np.float32)
    view_depth = np.empty((height, width), np.float32)
    mesh = np.empty((height, width), np.int32)
    _interpolate(
        np.ascontiguousarray(triangle, dtype=np.int32), raster.bary,
        np.ascontiguousarray(geometry.positions, dtype=np.float64),
        np.ascontiguousarray(geometry.faces, dtype=np.int64),
        np.ascontiguousarray(geometry.face_normals, dtype=np.float64),
        np.ascontiguousarray(geometry.vertex_normals, dtype=np.float64),
        np.ascontiguousarray(geometry.smooth, dtype=np.bool_),
        np.ascontiguousarray(geometry.face_mesh, dtype=np.int32),
        np.ascontiguousarray(geometry.albedo, dtype=np.float32),
        view, eye, position, normal, albedo, view_depth, mesh,
    )  # fmt: skip
    return GBuffer(
        position, normal, albedo, view_depth, np.array(depth, np.float32),
        np.array(triangle, np.int32), mesh,
    )  # fmt: skip


@njit(cache=True, parallel=True)
def _interpolate(
    triangle, bary, positions, faces, face_normals, vertex_normals, smooth, face_mesh,
    mesh_albedo, view, eye, position, normal, albedo, view_depth, mesh,
):  # fmt: skip
    height, width = triangle.shape
    for row in prange(height):
        for col in range(width):
            t = triangle[row, col]
            if t < 0:
                position[row, col, :] = np.nan
                normal[row, col, :] = np.nan
                albedo[row, col, :] = np.nan
                view_depth[row, col] = np.nan
                mesh[row, col] = -1
                continue
            b0, b1, b2 = bary[row, col, 0], bary[row, col, 1], bary[row, col, 2]
            i0, i1, i2 = faces[t, 0], faces[t, 1], faces[t, 2]
            p = np.empty(3)
            n = np.empty(3)
            for c in range(3):
                p[c] = b0 * positions[i0, c] + b1 * positions[i1, c] + b2 * positions[i2, c]
                n[c] = face_normals[t, c]
            if smooth[t]:
                ns = np.empty(3)
                for c in range(3):
                    ns[c] = (
                        b0 * vertex_normals[i0, c]
                        + b1 * vertex_normals[i1, c]
                        + b2 * vertex_normals[i2, c]
                    )
                length = np.sqrt(ns[0] ** 2 + ns[1] ** 2 + ns[2] ** 2)
                if length > 1e-12:  # opposite normals can cancel: keep the face normal
                    for c in range(3):
                        n[c] = ns[c] / length
            # two-sided surfaces: the normal of the side the camera sees
            facing = sum([n[c] * (eye[c] - p[c]) for c in range(3)])
            sign = -1.0 if facing < 0.0 else 1.0
            k = face_mesh[t]
            for c in range(3):
                position[row, col, c] = p[c]
                normal[row, col, c] = sign * n[c]
                albedo[row, col, c] = mesh_albedo[k, c]
            view_depth[row, col] = -(view[2, 0] * p[0] + view[2, 1] * p[1] + view[2, 2] * p[2]
                                     + view[2, 3])  # fmt: skip
            mesh[row, col] = k
