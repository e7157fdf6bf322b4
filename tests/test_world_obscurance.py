"""World-space obscurance truth (softrice.reference.world_obscurance) against volumes derived
by hand: open ground (1/2), a ground point near a box wall (1/2 + half a spherical cap), a
point on a sphere (the lens of two spheres), touching boxes (coincident faces), open meshes
(zero thickness); its convergence in the ray count, determinism and input checks."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

import softrice as sr
from softrice.reference.world_obscurance import (
    fibonacci_directions,
    solid_report,
    solids,
    world_obscurance,
)
from softrice.scene import Camera, Mesh, Scene, default_light, transform_matrix
from softrice.scenes import primitives as prim

R = 0.3


def cap(t):
    """Volume share of a ball beyond a plane at t radii from its centre (0 <= t <= 1)."""
    return (1 - t) ** 2 * (2 + t) / 4


def scene_of(*meshes, eye=(0.0, 3.0, 4.0)):
    camera = Camera.look_at(eye, (0.0, 0.0, 0.0), fov_y=45.0, near=0.1, far=30.0)
    return Scene(list(meshes), camera, default_light())


def ground():
    return prim.plane(10.0, subdivisions=5, name="ground")


def points_on(scene, points, mesh_name):
    """A 1 x K 'G-buffer' of surface points that lie on the named mesh's triangles."""
    merged = scene.merged()
    k = [m.name for m in scene.meshes].index(mesh_name)
    face = int(np.flatnonzero(merged.face_mesh == k)[0])
    p = np.asarray(points, np.float64).reshape(1, -1, 3)
    tri = np.full(p.shape[:2], face, np.int32)
    return SimpleNamespace(position=p, normal=np.zeros_like(p), triangle=tri)


def wall_box(x_face=0.0, parts=1):
    """A 2 m tall, 4 m wide box standing on the ground beyond the plane x = x_face; with
    ``parts`` > 1, cut into that many boxes touching face to face (along z and stacked)."""
    boxes = []
    edges = np.linspace(-2.0, 2.0, parts + 1)
    for z0, z1 in zip(edges[:-1], edges[1:], strict=True):
        for y0, y1 in ((0.0, 1.0), (1.0, 2.0)) if parts > 1 else ((0.0, 2.0),):
            size = (1.0, y1 - y0, z1 - z0)
            at = transform_matrix(translate=(x_face + 0.5, (y0 + y1) / 2, (z0 + z1) / 2))
            boxes.append(prim.box(size, name="wall").transformed(at))
    return boxes


# ---------------------------------------------------------------- analytic cases


def test_open_ground_is_one_half():
    scene = scene_of(ground())
    x = np.linspace(-3.1, 2.9, 7)
    g = points_on(scene, np.stack([x, np.zeros(7), 0.3 * x], 1), "ground")
    o = world_obscurance(scene, g, R, samples=16, seed=3)
    # opposite rays split each diameter at the floor: exactly 1/2 but for the rays' start
    # 16 float32 steps above the floor (about 3e-5 R here)
    np.testing.assert_allclose(o, 0.5, atol=1e-4)


@pytest.mark.parametrize("parts", [1, 3])
def test_ground_point_near_a_wall_gets_half_a_cap_more(parts):
    scene = scene_of(ground(), *wall_box(parts=parts))
    t = np.linspace(0.05, 0.95, 9)  # distance to the wall in radii, odd count
    g = points_on(scene, np.stack([-t * R, np.zeros(9), np.full(9, 0.05)], 1), "ground")
    o = world_obscurance(scene, g, R, samples=1024, seed=1)
    # below the floor: 1/2; above it, the wall's solid fills the upper half of the cap
    # beyond the plane x = 0 (the cap is symmetric about the floor): cap / 2. With parts = 3
    # the wall is six boxes touching face to face, one seam at z = -2/3 ... the seams' faces
    # coincide, the truth must not see them.
    expected = 0.5 + cap(t) / 2
    np.testing.assert_allclose(o[0], expected, atol=4e-3)


def test_point_on_a_sphere_is_the_lens_of_two_spheres():
    r = 0.5
    sphere = prim.sphere(r, subdivisions=6, name="ball")
    scene = scene_of(sphere)
    merged = scene.merged()
    # triangle centroids facing the camera's side, pushed out onto the true sphere would
    # leave the mesh: keep them on the facets (the sagitta is ~5e-5 r)
    faces = np.asarray(merged.faces)[::4099][:9]
    p = np.asarray(merged.positions)[faces].mean(axis=1)
    g = SimpleNamespace(
        position=p[None], normal=np.zeros_like(p[None]), triangle=np.arange(0, 9 * 4099, 4099)[None]
    )
    for big_r in (0.2, 0.6):
        o = world_obscurance(scene, g, big_r, samples=1024, seed=2)
        # lens of spheres R (around p) and r at centre distance d = |p| ~ r:
        # V = pi (R + r - d)^2 (d^2 + 2 d r - 3 r^2 + 2 d R + 6 r R - 3 R^2) / (12 d)
        d = np.linalg.norm(p, axis=1)
        lens = (
            math.pi * (big_r + r - d) ** 2
            * (d * d + 2 * d * r - 3 * r * r + 2 * d * big_r + 6 * r * big_r - 3 * big_r**2)
            / (12 * d)
        )  # fmt: skip
        expected = lens / (4 / 3 * math.pi * big_r**3)  # = 1/2 - 3 R / (16 r) at d = r
        np.testing.assert_allclose(expected, 0.5 - 3 * big_r / (16 * r), atol=2e-3)
        np.testing.assert_allclose(o[0], expected, atol=4e-3)


def test_open_mesh_counts_as_zero_thickness():
    box = prim.box((1.0, 2.0, 4.0), name="open box")
    keep = np.ones(len(box.faces), bool)
    keep[:2] = False  # one face removed: the box is open
    opened = Mesh(box.positions, box.faces[keep], name="open box").transformed(
        transform_matrix(translate=(0.5, 1.0, 0.0))
    )
    scene = scene_of(ground(), opened)
    assert solid_report(scene)["open box"] == (0, 0, 10)
    g = points_on(scene, [[-0.1, 0.0, 0.0], [-0.2, 0.0, 0.1]], "ground")
    np.testing.assert_allclose(world_obscurance(scene, g, R, samples=64), 0.5, atol=1e-4)


def test_solids_sort_the_builtin_scenes():
    s = solids(sr.builtin_scene("box-on-plane"))
    ((lo, hi),) = s.slabs  # the ground: the half-space y < 0 below the 10 m square
    np.testing.assert_array_equal(lo, [-5.0, -np.inf, -5.0])
    np.testing.assert_array_equal(hi, [5.0, 0.0, 5.0])
    assert s.report == {"box": (12, 0, 0), "ground": (0, 200, 0)}
    # outward normals: every face normal points away from the box's centre (0, 0.5, 0)
    centres = s.positions[s.faces].mean(axis=1) - (0.0, 0.5, 0.0)
    assert np.all(np.einsum("ij,ij->i", s.normals, centres) > 0)
    inside_out = prim.sphere(1.0, 2, name="flipped")
    flipped = Mesh(inside_out.positions, inside_out.faces[:, ::-1], name="flipped")
    s = solids(scene_of(flipped))
    assert s.slabs == () and s.report["flipped"] == (320, 0, 0)
    assert np.all(np.einsum("ij,ij->i", s.normals, s.positions[s.faces].mean(axis=1)) > 0)


def test_hemisphere_open_ground_is_zero_and_a_wall_fills_a_cap():
    scene = scene_of(ground(), *wall_box())
    x = np.linspace(-3.1, -1.1, 5)
    far = points_on(scene, np.stack([x, np.zeros(5), 0.3 * x], 1), "ground")
    # every ray turned upward starts eps above the floor and meets nothing
    np.testing.assert_array_equal(world_obscurance(scene, far, R, samples=16, hemisphere=True), 0)
    t = np.linspace(0.05, 0.95, 9)
    g = points_on(scene, np.stack([-t * R, np.zeros(9), np.full(9, 0.05)], 1), "ground")
    o = world_obscurance(scene, g, R, samples=1024, seed=1, hemisphere=True)
    # the half ball above the floor: the wall fills the upper half of the cap beyond x = 0,
    # the cap's share of the whole ball, cap(t) / 2, is cap(t) of the half ball
    np.testing.assert_allclose(o[0], cap(t), atol=6e-3)
    # the whole ball's share on a floor is (1 + hemisphere share) / 2 (the lower half solid):
    # the identity softrice.obscurance.hemisphere's remap inverts
    whole = world_obscurance(scene, g, R, samples=1024, seed=1)
    np.testing.assert_allclose(2 * whole[0] - 1, o[0], atol=8e-3)


def test_hemisphere_of_a_sheet_counts_only_its_own_side():
    # a point on the top of a thin box floating in the air: its lower half ball is only
    # partly solid, so 2 O - 1 < 0 (the remap clips it to 0); the half ball above is empty
    slab = prim.box((4.0, 0.1 * R, 4.0), name="slab").transformed(
        transform_matrix(translate=(0.0, 1.0, 0.0)))  # fmt: skip
    scene = scene_of(slab)
    g = points_on(scene, [[0.1, 1.0 + 0.05 * R, 0.2]], "slab")
    g.triangle[:] = int(np.argmax(np.asarray(scene.merged().face_normals)[:, 1]))  # the top
    whole = world_obscurance(scene, g, R, samples=512, seed=4)
    half = world_obscurance(scene, g, R, samples=512, seed=4, hemisphere=True)
    # the ball's share inside the slab: the half ball minus the cap beyond the slab's
    # underside, 0.1 R below the point
    np.testing.assert_allclose(whole[0, 0], 0.5 - cap(0.1), atol=5e-3)
    assert half[0, 0] == 0.0


# ---------------------------------------------------------------- estimator


def test_fibonacci_directions_are_unit_and_spread():
    d = fibonacci_directions(500)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(d[500:], -d[:500])
    # area-uniform: a quarter of the sphere's area has y > 1/2
    assert abs(np.mean(d[:500, 1] > 0.5) - 0.25) <= 0.005


def test_error_falls_with_the_ray_count():
    scene = scene_of(ground(), *wall_box())
    t = np.linspace(0.1, 0.9, 5)
    g = points_on(scene, np.stack([-t * R, np.zeros(5), np.zeros(5)], 1), "ground")
    expected = 0.5 + cap(t) / 2

    def rmse(n):
        err = [world_obscurance(scene, g, R, samples=n, seed=s)[0] - expected for s in range(6)]
        return float(np.sqrt(np.mean(np.square(err))))

    coarse, fine = rmse(8), rmse(128)
    # 16x the rays: 1 / sqrt(N) would give 4x; the stratified, antithetic directions must
    # do better
    assert coarse >= 5 * fine, (coarse, fine)
    assert fine <= 1e-2


def test_rendered_frame_odd_size_nan_where_empty_and_deterministic():
    scene = sr.builtin_scene("box-on-plane")
    frame = sr.render(scene, 37, 23, shadow_filter=None, obscurance=None)
    a = world_obscurance(scene, frame.gbuffer, R, samples=16, seed=5)
    assert a.shape == (23, 37) and a.dtype == np.float64
    empty = frame.gbuffer.triangle < 0
    assert np.all(np.isnan(a) == empty)
    assert np.all((a[~empty] >= 0) & (a[~empty] <= 1))
    np.testing.assert_array_equal(a, world_obscurance(scene, frame.gbuffer, R, samples=16, seed=5))
    b = world_obscurance(scene, frame.gbuffer, R, samples=16, seed=6)
    ground_px = frame.gbuffer.mesh == 1
    pos = frame.gbuffer.position
    far = ground_px & (np.linalg.norm(pos, axis=2) > 1.5)  # the box's sphere reach: < 1.2 m
    edge = np.maximum(np.abs(pos[..., 0]), np.abs(pos[..., 2])) > 5.0 - 1.05 * R  # ground ends at 5
    # open ground, any seed: 1/2 but for the rays' start eps above the floor, which costs a
    # nearly level ray pointing down up to (eps / |u_y|)^3 of its share (mean 0.75 eps / R)
    open_ground = a[far & ~edge]
    assert abs(np.mean(open_ground) - 0.5) <= 1e-4 and np.max(np.abs(open_ground - 0.5)) <= 3e-3
    assert np.all(a[far & edge] < 0.5)  # the sphere reaches past the ground's footprint
    assert np.any(a[~ground_px & ~empty] != b[~ground_px & ~empty])


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"radius": 0.0}, "radius must be a positive"),
        ({"samples": 3}, "samples must be an even whole number"),
        ({"samples": 0}, "samples must be an even whole number"),
        ({"samples": 8.0}, "samples must be an even whole number"),
        ({"seed": -2}, "seed must be a whole number >= 0"),
        ({"gbuffer": object()}, "gbuffer must have .position"),
        ({"hemisphere": "yes"}, "hemisphere must be True or False"),
    ],
)
def test_rejects_bad_input(kwargs, match):
    scene = scene_of(ground())
    args = {"gbuffer": points_on(scene, [[0.0, 0.0, 0.0]], "ground"), "radius": R} | kwargs
    with pytest.raises(ValueError, match=match):
        world_obscurance(scene, **args)
