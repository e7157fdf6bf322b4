"""Tests of the procedural sushi bar and the instancing it is built with."""

from __future__ import annotations

import time

import numpy as np
import pytest

from softrice import transforms
from softrice.scene import Mesh, Scene, face_normals, transform_matrix
from softrice.scenes import primitives as prim
from softrice.scenes.batching import MaterialBatcher, poses
from softrice.scenes.sushi_bar import COUNTER_TOP, sushi_bar


@pytest.fixture(scope="module")
def bar() -> Scene:
    return sushi_bar(seed=0)


def mesh_named(scene: Scene, name: str) -> Mesh:
    return next(m for m in scene.meshes if m.name == name)


def view_depth_in_frustum(scene: Scene) -> np.ndarray:
    """View depths of the vertices inside the camera's frustum."""
    p = scene.merged().positions
    clip = transforms.to_clip(p, scene.camera.view_projection())
    inside = (clip[:, 3] > 0) & np.all(np.abs(clip[:, :3]) <= clip[:, 3:], axis=1)
    return clip[inside, 3]  # w is the view depth


def ray_hits(origin: np.ndarray, direction: np.ndarray, mesh: Mesh) -> bool:
    """Does the ray origin + t * direction (t > 0) hit a triangle of mesh (Moller-Trumbore)?"""
    a, b, c = (mesh.positions[mesh.faces[:, k]] for k in range(3))
    e1, e2 = b - a, c - a
    pv = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    ok = np.abs(det) > 1e-15
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tv = origin - a
    u = np.einsum("ij,ij->i", tv, pv) * inv
    qv = np.cross(tv, e1)
    v = (qv @ direction) * inv
    t = np.einsum("ij,ij->i", e2, qv) * inv
    return bool(np.any(ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9)))


def test_same_seed_same_bits_and_other_seeds_differ(bar):
    again = sushi_bar(seed=0)
    assert [m.name for m in again.meshes] == [m.name for m in bar.meshes]
    for m, n in zip(bar.meshes, again.meshes, strict=True):
        assert m.albedo == n.albedo
        assert m.positions.tobytes() == n.positions.tobytes(), m.name
        assert m.faces.tobytes() == n.faces.tobytes(), m.name
        assert m.normals.tobytes() == n.normals.tobytes(), m.name
    other = sushi_bar(seed=1)
    differ = [
        m.name
        for m in bar.meshes
        for n in other.meshes
        if m.name == n.name and not np.array_equal(m.positions, n.positions)
    ]
    assert len(differ) > 5  # plates, sushi, cups, stools ... all move


def test_size_and_budget(bar):
    assert 100_000 <= bar.triangle_count <= 400_000
    lo, hi = bar.bounds()
    assert hi[2] - lo[2] > 150.0  # the bar runs far into the distance
    assert 2.5 < hi[1] < 4.0 and lo[1] == 0.0  # floor to roof, in metres
    names = [m.name for m in bar.meshes]
    assert len(names) == len(set(names))  # one mesh per material
    for needed in ("rice", "nori", "salmon", "tuna", "plate_white", "chopsticks", "hinoki"):
        assert needed in names


def test_generation_is_fast():
    start = time.perf_counter()
    sushi_bar(seed=5)
    assert time.perf_counter() - start < 2.0  # about 0.15 s; generous for slow CI machines


def test_camera_sits_at_a_seat_and_sees_near_and_far(bar):
    cam = bar.camera
    assert cam.eye[1] == pytest.approx(1.2)
    assert cam.near == pytest.approx(0.05) and cam.far > 200.0
    depth = view_depth_in_frustum(bar)
    assert len(depth) > 0.5 * len(bar.merged().positions)
    assert depth.min() < 1.0  # the diner's own chopsticks and cup
    assert depth.max() > 150.0  # the far end of the bar
    assert depth.max() - depth.min() > 100.0
    assert (depth < 2.0).sum() > 500 and (depth > 80.0).sum() > 10_000


def test_chopsticks_lie_on_the_counter_near_the_camera(bar):
    sticks = mesh_named(bar, "chopsticks").positions
    assert sticks[:, 1].min() >= COUNTER_TOP - 1e-9
    assert sticks[:, 1].max() < COUNTER_TOP + 0.03
    nearest = np.linalg.norm(sticks - bar.camera.eye, axis=1).min()
    assert 0.3 < nearest < 1.0
    # at the first seat (z = 0) the tips (+z) rest on the chopstick rest, 1 cm high
    rest = mesh_named(bar, "ceramic_blue").positions
    rest_top = rest[np.abs(rest[:, 2]) < 0.2, 1].max()
    assert rest_top == pytest.approx(COUNTER_TOP + 0.01)
    tips = sticks[(sticks[:, 2] > 0.1) & (sticks[:, 2] < 0.2)]
    assert len(np.unique(tips, axis=0)) == 8 and tips[:, 1].min() > rest_top  # 2 sticks x 4


def test_sun_is_inclined_and_cups_shadow_the_counter(bar):
    d = bar.light.direction
    assert d[1] < -0.5 and np.hypot(d[0], d[2]) > 0.3
    cups = mesh_named(bar, "cup")
    # vertex 0 is the first cup's bottom centre (the lathe's pole); follow the sun's ray
    # through a point 4 cm above it down to the counter top
    middle = cups.positions[0] + (0.0, 0.04, 0.0)
    assert cups.positions[0][1] == pytest.approx(COUNTER_TOP)
    ground = middle + d * (middle[1] - COUNTER_TOP - 1e-4) / -d[1]
    assert -0.05 < ground[0] < 0.5  # on the counter top
    assert ray_hits(ground, -d, cups)  # the cup is between that point and the sun
    assert not ray_hits(ground + (0.0, 0.0, 1.0), -d, cups)  # 1 m away: open sky


def test_all_faces_wind_outward_from_their_normals(bar):
    m = bar.merged()
    shading = m.vertex_normals[m.faces].mean(axis=1)
    agree = np.einsum("ij,ij->i", shading, m.face_normals) > 0.0
    assert agree.all()  # instancing kept the winding consistent with the normals


def test_shorter_bars_and_bad_parameters():
    short = sushi_bar(seed=0, length=30.0)
    lo, _ = short.bounds()
    assert lo[2] == pytest.approx(-30.0, abs=0.2)
    assert short.camera.far >= 30.0
    for kwargs, match in (
        ({"length": 1.0}, "length"),
        ({"seat_spacing": 0.1}, "seat_spacing"),
        ({"plate_spacing": 0.0}, "plate_spacing"),
        ({"plate_fill": 1.5}, "plate_fill"),
    ):
        with pytest.raises(ValueError, match=match):
            sushi_bar(**kwargs)


# ---------------------------------------------------------------------------------------------
# batching


def test_poses_compose_translate_yaw_scale():
    m = poses([[1.0, 2.0, 3.0], [0.0, 0.0, 0.0]], yaw=[90.0, 0.0], scale=(2.0, 1.0, 1.0))
    np.testing.assert_allclose(m[0], transform_matrix((1, 2, 3), (0, 90, 0), (2, 1, 1)))
    np.testing.assert_allclose(m[1], np.diag([2.0, 1.0, 1.0, 1.0]))


def test_batcher_matches_mesh_transformed():
    cone = prim.lathe([(0, 0), (1, 0), (0, 2)], 12)
    matrices = np.stack(
        [transform_matrix((5, 0, 0), (10, 20, 30), (1, 2, 3)), transform_matrix(scale=(-1, 1, 1))]
    )
    batch = MaterialBatcher()
    batch.add("clay", (0.5, 0.4, 0.3), cone, matrices)
    batch.add("clay", (0.5, 0.4, 0.3), prim.box(1.0), matrices[:1])
    (mesh,) = batch.meshes()
    assert mesh.name == "clay" and mesh.albedo == (0.5, 0.4, 0.3)
    n = len(cone.positions)
    for k, matrix in enumerate(matrices):
        expected = cone.transformed(matrix)
        np.testing.assert_allclose(mesh.positions[k * n : (k + 1) * n], expected.positions)
        np.testing.assert_allclose(mesh.normals[k * n : (k + 1) * n], expected.normals)
        faces = mesh.faces[k * len(cone.faces) : (k + 1) * len(cone.faces)] - k * n
        np.testing.assert_array_equal(faces, expected.faces)
    # the box had no normals: it gets its (flat) face normals
    box_faces = mesh.faces[2 * len(cone.faces) :]
    np.testing.assert_allclose(
        mesh.normals[box_faces].mean(axis=1), face_normals(mesh.positions, box_faces), atol=1e-12
    )
    with pytest.raises(ValueError, match="two albedos"):
        batch.add("clay", (1.0, 0.0, 0.0), cone, matrices)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_every_seed_sets_the_diners_place(seed):
    scene = sushi_bar(seed=seed, length=20.0)
    eye = scene.camera.eye
    for name in ("cup", "green_tea", "chopsticks"):
        assert np.linalg.norm(mesh_named(scene, name).positions - eye, axis=1).min() < 1.0, name
    plates = [m for m in scene.meshes if m.name.startswith("plate_")]
    assert min(np.linalg.norm(m.positions - eye, axis=1).min() for m in plates) < 0.8


def test_batched_meshes_are_views_of_the_merged_arrays():
    scene = sushi_bar(length=10.0)
    merged = scene.merged()
    start = 0
    for mesh in scene.meshes:
        stop = start + len(mesh.positions)
        assert np.shares_memory(mesh.positions, merged.positions), mesh.name
        np.testing.assert_array_equal(merged.positions[start:stop], mesh.positions)
        np.testing.assert_array_equal(merged.vertex_normals[start:stop], mesh.normals)
        for a in (mesh.positions, mesh.faces, mesh.normals):
            assert not a.flags.writeable, mesh.name
        start = stop
    assert start == len(merged.positions)
    assert not merged.positions.flags.writeable and not merged.positions.base.flags.writeable


def test_batcher_meshes_again_and_after_more_copies():
    matrices = poses([[0, 0, 0], [3, 0, 0]])
    batch = MaterialBatcher()
    batch.add("clay", (0.6, 0.4, 0.3), prim.box(1.0), matrices)
    first = batch.meshes()
    assert [m.positions.tobytes() for m in batch.meshes()] == [first[0].positions.tobytes()]
    batch.add("clay", (0.6, 0.4, 0.3), prim.box(1.0), poses([[9, 0, 0]]))
    batch.add("wood", (0.5, 0.3, 0.1), prim.box(1.0), matrices[:1])
    clay, wood = batch.meshes()
    box = prim.box(1.0)
    n = len(box.positions)
    expected = np.vstack([box.positions + [x, 0, 0] for x in (0, 3, 9)])
    np.testing.assert_array_equal(clay.positions, expected)
    np.testing.assert_array_equal(clay.faces, np.vstack([box.faces + k * n for k in range(3)]))
    np.testing.assert_array_equal(wood.positions, box.positions)
    np.testing.assert_array_equal(first[0].positions, expected[: 2 * n])  # still intact
