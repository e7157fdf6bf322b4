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
two-sided: the face (geometric) normal decides which side the camera sees, and the normal
is flipped to that side, so a plane seen from below is lit from below. At the silhouette of
a coarse smooth mesh the interpolated normal can face away from the camera while its face
does not; it is then turned until it just faces the camera (``GRAZING``), never into the
face. Lesson 02 (``lessons/02_visibility_buffer.py``) builds this step by step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from softrice.raster import RasterResult

if TYPE_CHECKING:
    from softrice.scene import MergedGeometry

#: cos of the angle between a bent silhouette normal and the view ray (``_bend_toward_eye``):
#: just inside the camera's hemisphere, so float32 rounding keeps it there.
GRAZING = 1e-3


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
    return gbuffer_at(triangle, raster.bary, depth, geometry, view, eye)


def gbuffer_at(
    triangle: np.ndarray,
    bary: np.ndarray,
    depth: np.ndarray,
    geometry: MergedGeometry,
    view: np.ndarray,
    eye: np.ndarray | None = None,
) -> GBuffer:
    """A G-buffer of any surface points given by triangle and barycentrics.

    :func:`build_gbuffer` calls it with the pixel centres of a visibility buffer; the
    anti-aliased resolve (``softrice/antialias.py``) with the MSAA samples of edge pixels.

    Parameters
    ----------
    triangle : numpy.ndarray
        (H, W) int face index into ``geometry.faces``, -1 where empty.
    bary : numpy.ndarray
        (H, W, 3) perspective-correct barycentrics of the points on their triangles.
    depth : numpy.ndarray
        (H, W) window depth of the points (kept as the G-buffer's ``depth``).
    geometry, view, eye
        As in :func:`build_gbuffer`.

    Returns
    -------
    GBuffer
        The points' attributes, shape (H, W).

    Examples
    --------
    The centroid of the first face of a 10 m plane (its corners at y = 0), seen from above:

    >>> from softrice.scene import merge_meshes
    >>> from softrice.scenes.primitives import plane
    >>> geometry = merge_meshes([plane(10.0)])
    >>> view = np.eye(4); view[1, 3] = -2.0  # the camera at (0, 2, 0)
    >>> g = gbuffer_at(np.zeros((1, 1), np.int32), np.full((1, 1, 3), 1 / 3, np.float32),
    ...                np.full((1, 1), 0.5, np.float32), geometry, view)
    >>> (g.normal[0, 0] + 0.0).tolist(), float(g.position[0, 0, 1])
    ([0.0, 1.0, 0.0], 0.0)
    """
    height, width = triangle.shape
    view = np.ascontiguousarray(view, dtype=np.float64)
    eye = np.linalg.inv(view)[:3, 3] if eye is None else np.asarray(eye, dtype=np.float64)
    position = np.empty((height, width, 3), np.float32)
    normal = np.empty((height, width, 3), np.float32)
    albedo = np.empty((height, width, 3), np.float32)
    view_depth = np.empty((height, width), np.float32)
    mesh = np.empty((height, width), np.int32)
    _interpolate(
        np.ascontiguousarray(triangle, dtype=np.int32),
        np.ascontiguousarray(bary, dtype=np.float32),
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


@njit(cache=True)
def _interpolate(
    triangle, bary, positions, faces, face_normals, vertex_normals, smooth, face_mesh,
    mesh_albedo, view, eye, position, normal, albedo, view_depth, mesh,
):  # fmt: skip
    height, width = triangle.shape
    for row in range(height):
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
            px = _blend(b0, b1, b2, positions, i0, i1, i2, 0)
            py = _blend(b0, b1, b2, positions, i0, i1, i2, 1)
            pz = _blend(b0, b1, b2, positions, i0, i1, i2, 2)
            fx, fy, fz = face_normals[t, 0], face_normals[t, 1], face_normals[t, 2]
            nx, ny, nz = fx, fy, fz
            if smooth[t]:
                sx = _blend(b0, b1, b2, vertex_normals, i0, i1, i2, 0)
                sy = _blend(b0, b1, b2, vertex_normals, i0, i1, i2, 1)
                sz = _blend(b0, b1, b2, vertex_normals, i0, i1, i2, 2)
                length = np.sqrt(sx**2 + sy**2 + sz**2)
                if length > 1e-12:  # opposite normals can cancel: keep the face normal
                    nx, ny, nz = sx / length, sy / length, sz / length
            # two-sided surfaces: the face (geometric) normal decides which side the camera
            # sees, the interpolated normal would flip at silhouettes
            facing = fx * (eye[0] - px) + fy * (eye[1] - py) + fz * (eye[2] - pz)
            sign = -1.0 if facing < 0.0 else 1.0
            nx, ny, nz = nx * sign, ny * sign, nz * sign
            if smooth[t]:
                nx, ny, nz = _bend_toward_eye(nx, ny, nz, px, py, pz, eye, sign, fx, fy, fz)
            k = face_mesh[t]
            position[row, col, 0] = px
            position[row, col, 1] = py
            position[row, col, 2] = pz
            normal[row, col, 0] = nx
            normal[row, col, 1] = ny
            normal[row, col, 2] = nz
            for c in range(3):
                albedo[row, col, c] = mesh_albedo[k, c]
            view_depth[row, col] = -(view[2, 0] * px + view[2, 1] * py + view[2, 2] * pz
                                     + view[2, 3])  # fmt: skip
            mesh[row, col] = k


@njit(cache=True, inline="always")
def _blend(b0, b1, b2, values, i0, i1, i2, c):
    """Component ``c`` of the barycentric blend of the vertex values ``i0, i1, i2``."""
    return b0 * values[i0, c] + b1 * values[i1, c] + b2 * values[i2, c]


@njit(cache=True, inline="always")
def _bend_toward_eye(nx, ny, nz, px, py, pz, eye, sign, fx, fy, fz):
    """A smooth normal that faces away from the eye (a coarse silhouette) is turned until it
    just faces it, ``n - (n . v) v + GRAZING v`` normalised (v toward the eye): the nearest
    normal that is seen; where that vanishes, the face normal."""
    vx, vy, vz = eye[0] - px, eye[1] - py, eye[2] - pz
    length = np.sqrt(vx**2 + vy**2 + vz**2)
    if length <= 0.0:
        return nx, ny, nz
    vx, vy, vz = vx / length, vy / length, vz / length
    n_dot_v = nx * vx + ny * vy + nz * vz
    if n_dot_v >= 0.0:
        return nx, ny, nz
    nx += (GRAZING - n_dot_v) * vx
    ny += (GRAZING - n_dot_v) * vy
    nz += (GRAZING - n_dot_v) * vz
    length = np.sqrt(nx**2 + ny**2 + nz**2)
    if length > 1e-6:
        return nx / length, ny / length, nz / length
    return sign * fx, sign * fy, sign * fz
