"""G-buffer interpolation against analytic surfaces (a plane and a sphere)."""

from __future__ import annotations

import numpy as np

import softrice as sr
from softrice.gbuffer import build_gbuffer
from softrice.scenes import primitives
from softrice.transforms import to_clip


def _gbuffer(scene, width=96, height=64, samples=1):
    camera = scene.camera
    geometry = scene.merged()
    clip = to_clip(geometry.positions, camera.view_projection(width / height))
    raster = sr.rasterize(clip, geometry.faces, width, height, samples=samples)
    return build_gbuffer(raster, geometry, camera.view, eye=camera.position)


def _pixel_rays(camera, width, height):
    """World-space origin and unit directions through every pixel centre."""
    inv = np.linalg.inv(camera.view_projection(width / height))
    rows, cols = np.mgrid[0:height, 0:width]
    ndc = np.stack([2 * (cols + 0.5) / width - 1, 1 - 2 * (rows + 0.5) / height], -1)
    far = np.concatenate([ndc, np.ones(ndc.shape[:2] + (2,))], -1) @ inv.T
    d = far[..., :3] / far[..., 3:] - camera.position
    return camera.position, d / np.linalg.norm(d, axis=-1, keepdims=True)


def _plane_scene(eye, albedo=(0.2, 0.4, 0.6)):
    ground = primitives.plane(size=40.0, subdivisions=3, albedo=albedo)
    camera = sr.Camera.look_at(eye, (0.0, 0.0, -2.0), fov_y=60.0, near=0.1, far=100.0)
    return sr.Scene(meshes=[ground], camera=camera, light=sr.DirectionalLight((0, -1, 0)))


def test_plane_positions_normals_and_depth_are_analytic():
    scene = _plane_scene((0.3, 1.5, 2.0))
    g = _gbuffer(scene)
    origin, d = _pixel_rays(scene.camera, 96, 64)
    with np.errstate(divide="ignore"):
        t = -origin[1] / d[..., 1]  # ray meets y = 0
    expected = origin + t[..., None] * d
    extent = np.max(np.abs(expected[..., [0, 2]]), axis=-1)
    mask = g.mask
    assert mask.sum() > 1000
    assert np.all(mask[(t > 0) & (extent < 19.9)])  # the plane is 40 m wide
    assert not np.any(mask[(t < 0) | (extent > 20.1)])
    err = np.linalg.norm(g.position[mask] - expected[mask], axis=1)
    assert np.max(err / t[mask]) < 1e-3  # snapping moves points by a tiny angle
    np.testing.assert_allclose(g.normal[mask], np.broadcast_to([0, 1, 0], (mask.sum(), 3)))
    np.testing.assert_allclose(g.albedo[mask][0], [0.2, 0.4, 0.6], rtol=1e-6)
    forward = scene.camera.forward
    view_depth = (expected - origin) @ forward
    np.testing.assert_allclose(g.view_depth[mask], view_depth[mask], rtol=2e-3)
    for buffer in (g.position, g.normal, g.albedo):
        assert np.all(np.isnan(buffer[~mask]))
    assert np.all(np.isnan(g.view_depth[~mask])) and np.all(g.mesh[~mask] == -1)


def test_normals_face_the_camera_from_below():
    scene = _plane_scene((0.0, -1.5, 2.0))  # under the plane: we see its back
    g = _gbuffer(scene)
    assert g.mask.sum() > 1000
    np.testing.assert_allclose(g.normal[g.mask][:, 1], -1.0)


def test_smooth_sphere_normals_approximate_the_true_normal():
    ball = primitives.sphere(radius=1.0, subdivisions=4)
    camera = sr.Camera.look_at((0.4, 0.8, 3.5), (0, 0, 0), fov_y=45.0, near=0.5, far=10.0)
    scene = sr.Scene(meshes=[ball], camera=camera, light=sr.DirectionalLight((0, -1, 0)))
    g = _gbuffer(scene, 120, 120)
    mask = g.mask
    assert mask.sum() > 3000
    p = g.position[mask].astype(np.float64)
    radius = np.linalg.norm(p, axis=1)
    assert radius.max() <= 1.0 + 1e-5 and radius.min() > 0.99  # on the inscribed mesh
    true_normal = p / radius[:, None]
    cos = np.sum(g.normal[mask] * true_normal, axis=1)
    assert cos.min() > 0.9995  # interpolated vertex normals, not flat faces
    np.testing.assert_allclose(np.linalg.norm(g.normal[mask], axis=1), 1.0, atol=1e-5)


def test_mesh_ids_and_albedo_per_mesh():
    a = primitives.box(1.0, albedo=(1.0, 0.0, 0.0)).transformed(np.diag([1, 1, 1, 1.0]))
    b = primitives.plane(10.0, albedo=(0.0, 0.0, 1.0))
    camera = sr.Camera.look_at((2.0, 2.5, 3.0), (0, 0, 0), near=0.1, far=30.0)
    scene = sr.Scene(meshes=[a, b], camera=camera, light=sr.DirectionalLight((0, -1, 0)))
    g = _gbuffer(scene)
    for k, colour in ((0, (1.0, 0.0, 0.0)), (1, (0.0, 0.0, 1.0))):
        sel = g.mesh == k
        assert sel.sum() > 50
        np.testing.assert_array_equal(g.albedo[sel], np.broadcast_to(colour, (sel.sum(), 3)))


def test_msaa_gbuffer_is_sample_zero():
    scene = _plane_scene((0.3, 1.5, 2.0))
    g = _gbuffer(scene, samples=4)
    assert g.position.shape == (64, 96, 3) and g.depth.shape == (64, 96)
    assert g.mask.sum() > 1000


def test_silhouette_normals_follow_the_face_not_the_interpolated_normal():
    # a coarse sphere: at its silhouette the interpolated vertex normals turn away from the
    # camera while the faces seen still face it
    ball = primitives.sphere(radius=1.0, subdivisions=1)
    camera = sr.Camera.look_at((0.3, 0.5, 3.0), (0, 0, 0), fov_y=50.0, near=0.5, far=10.0)
    scene = sr.Scene(meshes=[ball], camera=camera, light=sr.DirectionalLight((0, -1, 0)))
    geometry = scene.merged()
    clip = to_clip(geometry.positions, camera.view_projection(1.0))
    raster = sr.rasterize(clip, geometry.faces, 151, 151)
    g = build_gbuffer(raster, geometry, camera.view, eye=camera.position)
    mask = g.mask
    p = g.position[mask].astype(np.float64)
    to_eye = camera.position - p
    to_eye /= np.linalg.norm(to_eye, axis=1, keepdims=True)
    face = geometry.face_normals[g.triangle[mask]]
    assert np.all(np.sum(face * to_eye, axis=1) > 0)  # a closed mesh: we see front faces
    # the reference: the interpolated vertex normal, in float64 from the barycentrics
    corners = geometry.faces[g.triangle[mask]]
    smooth = np.einsum("kc,kcd->kd", raster.bary[mask], geometry.vertex_normals[corners])
    smooth /= np.linalg.norm(smooth, axis=1, keepdims=True)
    cos_eye = np.sum(smooth * to_eye, axis=1)
    away = cos_eye < 0
    assert away.sum() > 20  # the case exists: smooth normals facing away from the eye
    n = g.normal[mask].astype(np.float64)
    assert np.all(np.sum(n * face, axis=1) > 0)  # never into the visible face
    assert np.all(np.sum(n * to_eye, axis=1) >= 0)  # never away from the camera
    seen = cos_eye > 1e-3
    np.testing.assert_allclose(n[seen], smooth[seen], atol=2e-5)  # the smooth normal
    # where it faced away: turned toward the eye, in the plane of n and the view ray
    np.testing.assert_allclose(np.sum(n[away] * to_eye[away], axis=1), 1e-3, atol=1e-4)
    plane = np.cross(smooth[away], to_eye[away])
    assert np.abs(np.sum(n[away] * plane, axis=1)).max() < 1e-4
