"""Tests of softrice.scene (Mesh, Camera, DirectionalLight, Scene, loading) and the primitives."""

from __future__ import annotations

import dataclasses
import math
import os
import re
import shutil
import textwrap
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

import softrice.scene
import softrice.scenes.files
from softrice import transforms
from softrice.scene import (
    DEFAULT_ALBEDO,
    Camera,
    DirectionalLight,
    Mesh,
    Scene,
    area_weighted_normals,
    default_light,
    face_normals,
    framing_camera,
    load_scene,
    transform_matrix,
)
from softrice.scenes import asset_path, builtin_scene, builtin_scenes
from softrice.scenes import primitives as prim

TRIANGLE = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
# a tetrahedron wound counter-clockwise seen from outside
TETRA_P = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
TETRA_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
TETRA_OBJ = "".join(f"v {x} {y} {z}\n" for x, y, z in TETRA_P) + "".join(
    f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in TETRA_F
)


def signed_volume(positions: np.ndarray, faces: np.ndarray) -> float:
    """Divergence theorem: sum of signed tetrahedra (origin, a, b, c); > 0 when outward."""
    a, b, c = (positions[faces[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->", a, np.cross(b, c)) / 6.0)


def directed_edges_pair_up(positions: np.ndarray, faces: np.ndarray) -> bool:
    """Closed and consistently wound: every edge (by position) is used once in each direction."""
    keys = [tuple(p) for p in np.round(positions, 9)]
    edges = Counter()
    for f in faces:
        for i, j in ((0, 1), (1, 2), (2, 0)):
            edges[(keys[f[i]], keys[f[j]])] += 1
    return all(n == 1 and edges.get((b, a)) == 1 for (a, b), n in edges.items())


def in_frustum(camera: Camera, positions: np.ndarray) -> np.ndarray:
    clip = transforms.to_clip(positions, camera.view_projection())
    w = clip[:, 3:]
    return (clip[:, 3] > 0) & np.all(np.abs(clip[:, :3]) <= w, axis=1)


# ---------------------------------------------------------------------------------------------
# Mesh


def test_mesh_stores_validated_read_only_copies():
    p = TETRA_P.copy()
    mesh = Mesh(p, TETRA_F, albedo=(0.1, 0.2, 0.3), name="tet")
    p[0] = 99.0
    assert mesh.positions[0].tolist() == [0.0, 0.0, 0.0]
    assert mesh.positions.dtype == np.float64 and mesh.faces.dtype == np.int64
    assert mesh.albedo == (0.1, 0.2, 0.3) and not mesh.smooth and mesh.triangle_count == 4
    with pytest.raises(ValueError):
        mesh.positions[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        mesh.name = "other"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"positions": TRIANGLE[:, :2]}, "positions must have shape"),
        ({"positions": np.full((3, 3), np.nan)}, "positions must be finite"),
        ({"positions": [[0, 0, 0], [1, 0]]}, "positions"),
        ({"faces": [0, 1, 2]}, r"faces must have shape \(M, 3\)"),
        ({"faces": [[0, 1, 3]]}, "faces must index vertices 0..2"),
        ({"faces": [[-1, 1, 2]]}, "faces must index"),
        ({"faces": [[0.0, 1.5, 2.0]]}, "faces must hold integer"),
        ({"albedo": (0.5, 0.5)}, "albedo must be 3 numbers"),
        ({"albedo": (0.5, 1.5, 0.5)}, r"albedo must be 3 numbers in \[0, 1\]"),
        ({"albedo": (-0.1, 0.5, 0.5)}, "albedo"),
        ({"normals": np.ones((2, 3))}, r"normals must have shape \(3, 3\)"),
        ({"normals": np.zeros((3, 3))}, "normals must be finite and non-zero"),
        ({"name": 3}, "name must be a string"),
    ],
)
def test_mesh_rejects_bad_input(kwargs, match):
    args = {"positions": TRIANGLE, "faces": [[0, 1, 2]]} | kwargs
    with pytest.raises(ValueError, match=match):
        Mesh(**args)


def test_mesh_accepts_integral_float_faces_and_normalises_normals():
    mesh = Mesh(TRIANGLE, [[0.0, 1.0, 2.0]], normals=np.tile([0.0, 0.0, 5.0], (3, 1)))
    assert mesh.faces.tolist() == [[0, 1, 2]]
    np.testing.assert_allclose(mesh.normals, np.tile([0.0, 0.0, 1.0], (3, 1)))


def test_transformed_moves_positions_and_normals():
    normals = np.tile([1.0, 1.0, 0.0], (3, 1)) / math.sqrt(2.0)
    # a triangle in the plane x + y = 1, normal (1, 1, 0)/sqrt(2), wound to face it
    p = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.5, 0.5, 1.0]])
    mesh = Mesh(p, [[0, 1, 2]], normals=normals)
    assert face_normals(mesh.positions, mesh.faces)[0] @ normals[0] == pytest.approx(1.0)
    m = transform_matrix(translate=(1, 2, 3), rotate=(10, 20, 30), scale=(2.0, 0.5, 1.5))
    moved = mesh.transformed(m)
    np.testing.assert_allclose(moved.positions, p @ m[:3, :3].T + m[:3, 3])
    # the inverse-transpose rule keeps the vertex normal perpendicular to the moved surface
    geometric = face_normals(moved.positions, moved.faces)[0]
    np.testing.assert_allclose(moved.normals, np.tile(geometric, (3, 1)), atol=1e-12)
    assert mesh.positions[0].tolist() == [1.0, 0.0, 0.0]  # the original is untouched


def test_mirroring_keeps_the_winding_outward():
    mesh = Mesh(TETRA_P, TETRA_F)
    mirrored = mesh.transformed(transform_matrix(scale=(-1.0, 1.0, 1.0)))
    assert signed_volume(mirrored.positions, mirrored.faces) == pytest.approx(1.0 / 6.0)


@pytest.mark.parametrize(
    ("matrix", "match"),
    [
        (np.eye(3), "4x4"),
        (np.diag([1.0, 1.0, 0.0, 1.0]), "invertible"),
        (transforms.perspective(60, 1, 0.1, 10), "affine"),
    ],
)
def test_transformed_rejects_bad_matrices(matrix, match):
    with pytest.raises(ValueError, match=match):
        Mesh(TETRA_P, TETRA_F).transformed(matrix)


def test_transform_matrix_order_is_scale_rotate_translate():
    m = transform_matrix(translate=(10, 0, 0), rotate=(0, 90, 0), scale=2.0)
    # (1, 0, 0) -> scaled (2, 0, 0) -> 90 degrees about +y -> (0, 0, -2) -> moved (10, 0, -2)
    np.testing.assert_allclose(m @ [1, 0, 0, 1], [10, 0, -2, 1], atol=1e-12)
    np.testing.assert_allclose(
        transform_matrix(rotate=(90, 0, 0)) @ [0, 1, 0, 1], [0, 0, 1, 1], atol=1e-12
    )
    np.testing.assert_allclose(
        transform_matrix(rotate=(0, 0, 90)) @ [1, 0, 0, 1], [0, 1, 0, 1], atol=1e-12
    )
    # x first, then y: (0, 1, 0) -> (0, 0, 1) -> (1, 0, 0)
    np.testing.assert_allclose(
        transform_matrix(rotate=(90, 90, 0)) @ [0, 1, 0, 1], [1, 0, 0, 1], atol=1e-12
    )
    with pytest.raises(ValueError, match="scale"):
        transform_matrix(scale=(1.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="rotate"):
        transform_matrix(rotate=(1.0, 2.0))


def test_area_weighted_normals_weight_by_area():
    # two triangles sharing vertex 0: one of area 1/2 in z = 0 (normal +z) and one of area 2
    # in x = 0 (normal +x); vertex 0's normal is (2, 0, 1/2) normalised = (4, 0, 1)/sqrt(17)
    p = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 2, 0], [0, 0, 2]])
    f = np.array([[0, 1, 2], [0, 3, 4]])
    n = area_weighted_normals(p, f)
    np.testing.assert_allclose(n[0], np.array([4.0, 0.0, 1.0]) / math.sqrt(17.0))
    np.testing.assert_allclose(n[1], [0, 0, 1])
    np.testing.assert_allclose(n[3], [1, 0, 0])


# ---------------------------------------------------------------------------------------------
# Camera and light


def test_camera_properties():
    cam = Camera.look_at((0, 2, 5), (0, 2, 0), fov_y=50, near=0.5, far=50, aspect=2.0)
    np.testing.assert_allclose(cam.forward, [0, 0, -1])
    np.testing.assert_allclose(cam.position, [0, 2, 5])
    np.testing.assert_allclose(cam.view, transforms.look_at((0, 2, 5), (0, 2, 0)))
    np.testing.assert_allclose(cam.projection, transforms.perspective(50, 2.0, 0.5, 50))
    np.testing.assert_allclose(cam.projection_for(1.0), transforms.perspective(50, 1.0, 0.5, 50))
    np.testing.assert_allclose(cam.view_projection(), cam.projection @ cam.view)
    np.testing.assert_allclose(cam.view_projection(1.0), cam.projection_for(1.0) @ cam.view)
    square = cam.with_aspect(1.0)
    assert square.aspect == 1.0 and cam.aspect == 2.0 and square.fov_y == 50.0
    # a point on the optical axis at view depth d lands in the middle at depth ~ d
    clip = cam.view_projection() @ [0.0, 2.0, -5.0, 1.0]
    assert clip[0] == pytest.approx(0.0) and clip[3] == pytest.approx(10.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"eye": (0, 0, np.nan)}, "eye"),
        ({"target": (0, 0, 1)}, "target - eye"),
        ({"target": (0, 5, 1)}, "up must not be parallel"),
        ({"up": (1, 2)}, "up"),
        ({"fov_y": 0.0}, "fov_y"),
        ({"fov_y": "wide"}, "fov_y must be a number"),
        ({"near": -1.0}, "near"),
        ({"far": 0.05}, "near < far"),
        ({"aspect": 0.0}, "aspect"),
    ],
)
def test_camera_rejects_bad_input(kwargs, match):
    args = {"eye": (0, 0, 1), "target": (0, 0, 0), "near": 0.1, "far": 10.0} | kwargs
    with pytest.raises(ValueError, match=match):
        Camera.look_at(**args)


def test_light_direction_is_unit_and_travels_toward_the_scene():
    light = DirectionalLight(direction=(-0.4, -1.0, -0.3), color=(1, 0.9, 0.8), intensity=2)
    np.testing.assert_allclose(np.linalg.norm(light.direction), 1.0)
    np.testing.assert_allclose(light.direction * math.sqrt(1.25), [-0.4, -1.0, -0.3])
    np.testing.assert_allclose(light.to_light, -light.direction)
    assert light.direction.dtype == np.float64 and light.intensity == 2.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"direction": (0, 0, 0)}, "direction must be a non-zero"),
        ({"direction": (np.nan, -1, 0)}, "direction"),
        ({"direction": (0, -1)}, "direction"),
        ({"color": (1, -1, 1)}, "color"),
        ({"intensity": -1.0}, "intensity"),
        ({"intensity": np.inf}, "intensity"),
    ],
)
def test_light_rejects_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DirectionalLight(**({"direction": (0, -1, 0)} | kwargs))


# ---------------------------------------------------------------------------------------------
# Scene and merged geometry


def two_mesh_scene() -> Scene:
    flat = Mesh(TETRA_P, TETRA_F, albedo=(1.0, 0.0, 0.0), name="tet")
    quad_p = np.array([[5.0, 0, 0], [6, 0, 0], [6, 0, -1], [5, 0, -1]])
    up = np.tile([0.0, 1.0, 0.0], (4, 1))
    quad = Mesh(quad_p, [[0, 1, 2], [0, 2, 3]], albedo=(0, 0, 1), normals=up, name="quad")
    camera = Camera.look_at((3, 3, 6), (3, 0, 0))
    return Scene([flat, quad], camera, DirectionalLight((0, -1, 0)), name="two")


def test_merged_reindexes_faces_and_tags_meshes():
    scene = two_mesh_scene()
    m = scene.merged()
    flat, quad = scene.meshes
    assert m.positions.shape == (8, 3) and m.faces.shape == (6, 3)
    # every merged triangle has the corners of its source triangle
    corners = np.concatenate([flat.positions[flat.faces], quad.positions[quad.faces]])
    np.testing.assert_array_equal(m.positions[m.faces], corners)
    np.testing.assert_array_equal(m.faces[4:], quad.faces + 4)
    assert m.face_mesh.dtype == np.int32 and m.face_mesh.tolist() == [0, 0, 0, 0, 1, 1]
    assert m.albedo.dtype == np.float32 and m.albedo.tolist() == [[1, 0, 0], [0, 0, 1]]
    assert m.smooth.tolist() == [False] * 4 + [True] * 2
    np.testing.assert_allclose(m.vertex_normals[4:], quad.normals)
    np.testing.assert_allclose(m.vertex_normals[:4], area_weighted_normals(TETRA_P, TETRA_F))
    np.testing.assert_allclose(m.face_normals[4:], [[0, 1, 0], [0, 1, 0]])
    np.testing.assert_allclose(m.face_normals[3], np.ones(3) / math.sqrt(3.0))
    np.testing.assert_allclose(np.linalg.norm(m.face_normals, axis=1), 1.0)
    assert scene.triangle_count == 6 and m.triangle_count == 6


def test_merged_is_cached_and_read_only():
    scene = two_mesh_scene()
    m = scene.merged()
    assert scene.merged() is m
    for name in ("positions", "faces", "face_mesh", "albedo", "face_normals", "vertex_normals"):
        assert not getattr(m, name).flags.writeable, name
    # a variant with another camera shares the meshes but not a stale cache
    other = dataclasses.replace(scene, camera=Camera.look_at((0, 9, 9), (0, 0, 0)))
    assert other.merged() is not m
    np.testing.assert_array_equal(other.merged().faces, m.faces)


def test_scene_bounds():
    lo, hi = two_mesh_scene().bounds()
    np.testing.assert_array_equal(lo, [0, 0, -1])
    np.testing.assert_array_equal(hi, [6, 1, 1])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"meshes": []}, "meshes must be a non-empty sequence of Mesh"),
        ({"meshes": [TETRA_P]}, "meshes"),
        ({"camera": "camera"}, "camera must be a Camera"),
        ({"light": (0, -1, 0)}, "light must be a DirectionalLight"),
    ],
)
def test_scene_rejects_bad_input(kwargs, match):
    good = two_mesh_scene()
    args = {"meshes": good.meshes, "camera": good.camera, "light": good.light} | kwargs
    with pytest.raises(ValueError, match=match):
        Scene(**args)


def test_framing_camera_sees_the_whole_box():
    lo, hi = np.array([-3.0, 0.0, 10.0]), np.array([5.0, 2.0, 14.0])
    cam = framing_camera(lo, hi)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (0, 2) for z in (10, 14)])
    assert in_frustum(cam, corners).all()


# ---------------------------------------------------------------------------------------------
# loading


def write_scene(folder: Path, text: str) -> Path:
    (folder / "tet.obj").write_text(TETRA_OBJ)
    path = folder / "scene.toml"
    path.write_text(text)
    return path


SCENE_TOML = """
name = "round trip"

[camera]
eye = [1.0, 2.0, 8.0]
target = [0.0, 0.5, 0.0]
fov_y = 35.0
near = 0.2
far = 40.0

[light]
direction = [0.0, -2.0, 0.0]
color = [1.0, 0.5, 0.25]
intensity = 3.0

[[mesh]]
path = "tet.obj"
translate = [10.0, 0.0, 0.0]
rotate = [0.0, 90.0, 0.0]
scale = 2.0
albedo = [0.2, 0.4, 0.6]
smooth = false

[[mesh]]
primitive = "box"
name = "crate"
size = [1.0, 2.0, 3.0]
translate = [0.0, 1.0, 0.0]

[[mesh]]
primitive = "sphere"
radius = 0.5
subdivisions = 1
smooth = false
"""


def test_toml_round_trip(tmp_path, monkeypatch):
    path = write_scene(tmp_path, SCENE_TOML)
    monkeypatch.chdir("/")  # paths resolve relative to the TOML file, not the working folder
    scene = load_scene(path)
    assert scene.name == "round trip"
    np.testing.assert_allclose(scene.camera.eye, [1, 2, 8])
    np.testing.assert_allclose(scene.camera.target, [0, 0.5, 0])
    assert (scene.camera.fov_y, scene.camera.near, scene.camera.far) == (35.0, 0.2, 40.0)
    np.testing.assert_allclose(scene.light.direction, [0, -1, 0])
    assert scene.light.color == (1.0, 0.5, 0.25) and scene.light.intensity == 3.0
    tet, crate, ball = scene.meshes
    assert tet.name == "tet" and tet.albedo == (0.2, 0.4, 0.6) and not tet.smooth
    expected = TETRA_P @ transform_matrix((10, 0, 0), (0, 90, 0), 2.0)[:3, :3].T + (10, 0, 0)
    np.testing.assert_allclose(np.sort(tet.positions, axis=0), np.sort(expected, axis=0))
    assert signed_volume(tet.positions, tet.faces) == pytest.approx(8.0 / 6.0)
    assert crate.name == "crate" and crate.triangle_count == 12
    np.testing.assert_allclose(crate.positions.min(axis=0), [-0.5, 0.0, -1.5])
    np.testing.assert_allclose(crate.positions.max(axis=0), [0.5, 2.0, 1.5])
    assert ball.name == "sphere" and not ball.smooth and ball.triangle_count == 80


def test_toml_without_camera_or_light_gets_defaults(tmp_path):
    scene = load_scene(write_scene(tmp_path, '[[mesh]]\npath = "tet.obj"\nsmooth = true\n'))
    assert scene.name == "scene" and scene.meshes[0].smooth
    assert in_frustum(scene.camera, scene.meshes[0].positions).all()
    assert scene.light.direction[1] < 0.0


def test_missing_files_raise_file_not_found_naming_the_path(tmp_path):
    missing = tmp_path / "nowhere.toml"
    with pytest.raises(FileNotFoundError, match="nowhere.toml"):
        load_scene(missing)
    with pytest.raises(FileNotFoundError, match="nowhere.obj"):
        load_scene(tmp_path / "nowhere.obj")
    path = write_scene(tmp_path, '[[mesh]]\npath = "lost.obj"\n')
    with pytest.raises(FileNotFoundError, match=r"lost\.obj.*scene\.toml"):
        load_scene(path)


@pytest.mark.parametrize(
    ("name", "content"),
    [
        ("broken.ply", b"\x00\x01 this is not a ply file" * 4),
        ("broken.glb", b"garbage" * 10),
        ("empty.obj", b"this is not an obj file\n"),
        ("broken.toml", b"[camera\neye = [1, 2"),
        ("binary.toml", b"\xff\xfe\x00garbage"),
        ("notes.txt", b"hello"),
    ],
)
def test_corrupt_or_unsupported_files_raise_value_error_naming_the_path(tmp_path, name, content):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(ValueError, match=name.replace(".", r"\.")):
        load_scene(path)


@pytest.mark.parametrize(
    ("toml", "match"),
    [
        ('colour = 1\n[[mesh]]\npath = "tet.obj"\n', "unknown key 'colour' in the top level"),
        (
            '[camera]\neye = [0, 0, 5]\ntarget = [0, 0, 0]\nzoom = 2\n[[mesh]]\npath = "tet.obj"\n',
            r"unknown key 'zoom' in \[camera\]",
        ),
        (
            '[light]\ndirection = [0, -1, 0]\nshadow = true\n[[mesh]]\npath = "tet.obj"\n',
            r"unknown key 'shadow' in \[light\]",
        ),
        ('[[mesh]]\npath = "tet.obj"\nradius = 2\n', r"unknown key 'radius' in \[\[mesh\]\] #1"),
        ('[[mesh]]\nprimitive = "sphere"\nsize = 2\n', "unknown key 'size'"),
    ],
)
def test_unknown_toml_keys_are_named_with_the_file(tmp_path, toml, match):
    path = write_scene(tmp_path, toml)
    with pytest.raises(ValueError, match=match) as info:
        load_scene(path)
    assert "scene.toml" in str(info.value)


@pytest.mark.parametrize(
    ("toml", "match"),
    [
        ('name = "no meshes"\n', r"at least one \[\[mesh\]\]"),
        ('[[mesh]]\nprimitive = "box"\npath = "tet.obj"\n', "exactly one of 'path' and"),
        ("[[mesh]]\nscale = 2\n", "exactly one of 'path' and 'primitive'"),
        ('[[mesh]]\nprimitive = "teapot"\n', "unknown primitive 'teapot'; valid: plane, box"),
        ('[[mesh]]\nprimitive = "box"\ntranslate = [1, 2]\n', r"#1: translate must be 3"),
        ('[[mesh]]\nprimitive = "box"\nsmooth = "yes"\n', "smooth must be true or false"),
        ('[[mesh]]\nprimitive = "box"\nalbedo = [2, 0, 0]\n', "albedo"),
        ('[[mesh]]\nprimitive = "sphere"\nradius = -1\n', "radius must be a positive"),
        ('[camera]\neye = [0, 0, 5]\n[[mesh]]\npath = "tet.obj"\n', r"\[camera\].*target"),
        ('[light]\ndirection = [0, 0, 0]\n[[mesh]]\npath = "tet.obj"\n', r"\[light\].*direction"),
        ('camera = 3\n[[mesh]]\npath = "tet.obj"\n', r"\[camera\] must be a table"),
    ],
)
def test_bad_toml_values_raise_value_error(tmp_path, toml, match):
    path = write_scene(tmp_path, toml)
    with pytest.raises(ValueError, match=match):
        load_scene(path)


def test_bare_mesh_file_gets_ground_camera_and_light():
    scene = load_scene(asset_path("spot.obj"))
    spot, ground = scene.meshes
    assert scene.name == "spot" and spot.smooth and not ground.smooth
    assert len(spot.positions) == 2930  # texture-seam duplicates merged
    assert signed_volume(spot.positions, spot.faces) > 0.0
    assert ground.positions[:, 1].max() == pytest.approx(spot.positions[:, 1].min())
    assert in_frustum(scene.camera, spot.positions).all()
    assert scene.camera.far > np.linalg.norm(ground.positions - scene.camera.eye, axis=1).max()
    assert scene.light.direction[1] < 0.0


def test_bare_mesh_options(tmp_path):
    (tmp_path / "tet.obj").write_text(TETRA_OBJ)
    scene = load_scene(tmp_path / "tet.obj", smooth=False, ground=False)
    assert len(scene.meshes) == 1 and not scene.meshes[0].smooth
    np.testing.assert_array_equal(np.sort(scene.meshes[0].positions, 0), np.sort(TETRA_P, 0))


def test_example_toml_in_assets():
    scene = load_scene(asset_path("spot-on-plane.toml"))
    spot, ground = scene.meshes
    assert spot.name == "spot" and spot.smooth and ground.name == "ground"
    assert spot.positions[:, 1].min() == pytest.approx(0.0, abs=1e-6)  # standing on y = 0
    assert in_frustum(scene.camera, spot.positions).all()


# ---------------------------------------------------------------------------------------------
# primitives

CLOSED = {
    "box": (prim.box((1.0, 2.0, 3.0)), 6.0),
    "box subdivided": (prim.box(2.0, subdivisions=3), 8.0),
    "sphere": (prim.sphere(2.0, subdivisions=3), 4.0 / 3.0 * math.pi * 8.0),
    "cylinder": (prim.cylinder(0.5, 2.0, segments=64), math.pi * 0.25 * 2.0),
    "torus": (prim.torus(1.0, 0.25, 64, 32), 2.0 * math.pi**2 * 0.25**2),
    "rounded box": (prim.rounded_box((1.0, 0.6, 2.0), 0.1, 4), None),
    "lathe": (prim.lathe([(0, 0), (1, 0), (1, 1), (1, 1), (0.5, 2), (0, 2)], 48), None),
}
CONVEX = ("box", "box subdivided", "sphere", "cylinder", "rounded box")


@pytest.mark.parametrize("name", CLOSED)
def test_closed_primitives_are_outward_and_watertight(name):
    mesh, volume = CLOSED[name]
    v = signed_volume(mesh.positions, mesh.faces)
    assert v > 0.0
    if volume is not None:
        assert v == pytest.approx(volume, rel=0.02)
    assert directed_edges_pair_up(mesh.positions, mesh.faces)


@pytest.mark.parametrize("name", CONVEX)
def test_convex_primitives_face_away_from_their_centre(name):
    mesh, _ = CLOSED[name]
    centroid = mesh.positions.mean(axis=0)
    centres = mesh.positions[mesh.faces].mean(axis=1)
    n = face_normals(mesh.positions, mesh.faces)
    assert np.all(np.einsum("ij,ij->i", n, centres - centroid) > 0.0)


@pytest.mark.parametrize("name", [n for n in CLOSED if CLOSED[n][0].smooth])
def test_vertex_normals_agree_with_the_winding(name):
    mesh, _ = CLOSED[name]
    n = face_normals(mesh.positions, mesh.faces)
    assert np.all(np.einsum("ij,ij->i", mesh.normals[mesh.faces].mean(axis=1), n) > 0.5)
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0)


def test_exact_volumes_of_polyhedra():
    n = 12  # a 12-gon prism: area (n / 2) r^2 sin(2 pi / n)
    cyl = prim.cylinder(0.5, 2.0, segments=n)
    exact = n / 2 * 0.25 * math.sin(2 * math.pi / n) * 2.0
    assert signed_volume(cyl.positions, cyl.faces) == pytest.approx(exact, rel=1e-12)
    box = prim.box((1.0, 2.0, 3.0), subdivisions=2)
    assert signed_volume(box.positions, box.faces) == pytest.approx(6.0, rel=1e-12)


def test_plane_faces_up_with_the_requested_grid():
    p = prim.plane((4.0, 2.0), subdivisions=(4, 3))
    assert p.triangle_count == 24 and not p.smooth
    np.testing.assert_allclose(face_normals(p.positions, p.faces), np.tile([0, 1, 0], (24, 1)))
    np.testing.assert_allclose(p.positions.min(axis=0), [-2, 0, -1])
    np.testing.assert_allclose(p.positions.max(axis=0), [2, 0, 1])


def test_primitive_triangle_counts_and_shading():
    assert prim.box(1.0).triangle_count == 12 and not prim.box(1.0).smooth
    assert prim.box(1.0, subdivisions=3).triangle_count == 12 * 9
    assert prim.sphere(1.0, subdivisions=2).triangle_count == 20 * 16
    assert prim.cylinder(segments=10).triangle_count == 40
    assert prim.cylinder(segments=10, caps=False).triangle_count == 20


def test_cylinder_has_flat_caps_and_a_round_side():
    cyl = prim.cylinder(0.5, 2.0, segments=16)
    on_cap = np.isclose(np.abs(cyl.normals[:, 1]), 1.0)
    np.testing.assert_allclose(np.abs(cyl.positions[on_cap, 1]), 1.0)  # cap vertices
    side = ~on_cap
    np.testing.assert_allclose(cyl.normals[side, 1], 0.0, atol=1e-12)
    radial = cyl.positions[side] * (1, 0, 1) / 0.5
    np.testing.assert_allclose(cyl.normals[side], radial, atol=1e-12)


def test_rounded_box_fits_its_size():
    rb = prim.rounded_box((1.0, 0.6, 2.0), 0.1, 3)
    np.testing.assert_allclose(rb.positions.max(axis=0), [0.5, 0.3, 1.0])
    np.testing.assert_allclose(rb.positions.min(axis=0), [-0.5, -0.3, -1.0])


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: prim.plane(-1.0), "size must be a positive"),
        (lambda: prim.plane(1.0, subdivisions=0), "subdivisions"),
        (lambda: prim.box((1.0, 2.0)), "size must be one positive number or 3"),
        (lambda: prim.sphere(0.0), "radius"),
        (lambda: prim.sphere(1.0, subdivisions=9), "subdivisions"),
        (lambda: prim.cylinder(segments=2), "segments"),
        (lambda: prim.cylinder(caps="yes"), "caps"),
        (lambda: prim.torus(1.0, 2.0), "minor_radius must be < major_radius"),
        (lambda: prim.rounded_box(1.0, 0.6), "radius must be at most"),
        (lambda: prim.lathe([(0, 0)]), "profile"),
        (lambda: prim.lathe([(-1, 0), (1, 1)]), "r >= 0"),
    ],
)
def test_primitives_reject_bad_parameters(build, match):
    with pytest.raises(ValueError, match=match):
        build()


# ---------------------------------------------------------------------------------------------
# built-in scenes


@pytest.mark.parametrize("name", list(builtin_scenes()))
def test_builtin_scenes_construct_and_are_in_view(name):
    scene = builtin_scene(name)
    assert isinstance(scene, Scene) and scene.name == name and scene.triangle_count > 0
    m = scene.merged()
    assert np.all(np.isfinite(m.positions)) and np.all(np.isfinite(m.vertex_normals))
    visible = in_frustum(scene.camera, m.positions)
    assert visible.mean() > 0.2
    assert scene.light.direction[1] < 0.0  # the sun shines downward
    assert isinstance(builtin_scenes()[name], str)


def test_unknown_builtin_scene_lists_the_valid_names():
    with pytest.raises(ValueError, match="unknown scene 'sushi'; valid names: sushi-bar"):
        builtin_scene("sushi")
    assert set(builtin_scenes()) == {
        "sushi-bar",
        "plane",
        "box-on-plane",
        "sphere",
        "spot",
        "teapot",
    }


def test_lathe_normals_are_exact_for_revolved_circles():
    torus = prim.torus(1.0, 0.25, major_segments=24, minor_segments=12)
    p = torus.positions
    ring = p * (1, 0, 1) / np.linalg.norm(p * (1, 0, 1), axis=1, keepdims=True)  # unit, in xz
    np.testing.assert_allclose(torus.normals, (p - ring) / 0.25, atol=1e-12)
    # a semicircle from the south pole to the north pole revolves to a sphere
    a = np.linspace(-np.pi / 2, np.pi / 2, 9)
    semicircle = np.stack([np.cos(a), np.sin(a)], 1)
    semicircle[[0, -1], 0] = 0.0  # exactly on the axis: poles
    ball = prim.lathe(semicircle, 16)
    np.testing.assert_allclose(ball.normals, ball.positions, atol=1e-12)


def test_the_documented_example_loads(tmp_path):
    doc = softrice.scenes.files.__doc__
    example = textwrap.dedent(doc.split("optional::")[1].split("Each ``[[mesh]]``")[0])
    shutil.copy(asset_path("spot.obj"), tmp_path / "spot.obj")
    (tmp_path / "example.toml").write_text(example)
    scene = load_scene(tmp_path / "example.toml")
    assert [m.name for m in scene.meshes] == ["spot", "plane"]
    assert scene.camera.aspect == pytest.approx(1.7778)


# ---------------------------------------------------------------------------------------------
# mesh files: other encodings, binary data, malformed records

LATIN1_COMMENT = "# caf\xe9, na\xefve: written by an exporter in Latin-1\n".encode("latin-1")


def tetra_stl_binary(header: bytes) -> bytes:
    """A binary STL of the tetrahedron: 80-byte header, count, 50 bytes per triangle."""
    rows = []
    for face in TETRA_F:
        a, b, c = TETRA_P[face]
        normal = np.cross(b - a, c - a)
        rows.append(np.concatenate([normal, a, b, c]).astype("<f4").tobytes() + b"\0\0")
    return header.ljust(80, b" ") + len(rows).to_bytes(4, "little") + b"".join(rows)


def tetra_ply(body: str) -> bytes:
    header = (
        f"ply\nformat {body} 1.0\n".encode() + LATIN1_COMMENT.replace(b"#", b"comment")
        + b"element vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
        + b"element face 4\nproperty list uchar int vertex_indices\nend_header\n"
    )  # fmt: skip
    if body == "ascii":
        rows = [" ".join(map(str, p)) for p in TETRA_P] + [f"3 {a} {b} {c}" for a, b, c in TETRA_F]
        return header + ("\n".join(rows) + "\n").encode()
    faces = b"".join(b"\3" + f.astype("<i4").tobytes() for f in TETRA_F)
    return header + TETRA_P.astype("<f4").tobytes() + faces


def tetra_files() -> dict[str, bytes]:
    """The tetrahedron in every text-bearing format, each with bytes that are not UTF-8."""
    facets = "".join(
        "facet normal 0 0 0\nouter loop\n"
        + "".join(f"vertex {x} {y} {z}\n" for x, y, z in TETRA_P[f])
        + "endloop\nendfacet\n"
        for f in TETRA_F
    )
    off = "OFF\n4 4 0\n" + "".join(f"{x} {y} {z}\n" for x, y, z in TETRA_P)
    off += "".join(f"3 {a} {b} {c}\n" for a, b, c in TETRA_F)
    return {
        "latin1.obj": LATIN1_COMMENT + TETRA_OBJ.encode(),
        "latin1.off": off.replace("OFF\n", "OFF\n" + LATIN1_COMMENT.decode("latin-1")).encode(
            "latin-1"
        ),
        "latin1-ascii.stl": b"solid caf\xe9\n" + facets.encode() + b"endsolid caf\xe9\n",
        # a binary STL whose header starts with "solid" and is not UTF-8: must stay binary
        "latin1-binary.stl": tetra_stl_binary(b"solid caf\xe9 (binary)"),
        "latin1-ascii.ply": tetra_ply("ascii"),
        # the body's float and int bytes are not UTF-8 either: only the header is text
        "latin1-binary.ply": tetra_ply("binary_little_endian"),
    }


@pytest.mark.parametrize("name", sorted(tetra_files()))
def test_mesh_files_with_bytes_that_are_not_utf8_load(tmp_path, name):
    path = tmp_path / name
    path.write_bytes(tetra_files()[name])
    with pytest.raises(UnicodeDecodeError):
        path.read_bytes().decode("utf-8")
    mesh = softrice.scenes.files.read_mesh(path, smooth=False)
    # the same tetrahedron: four corners, outward, closed (STL has no shared vertices; the
    # loader merges them by position)
    assert sorted(map(tuple, mesh.positions)) == sorted(map(tuple, TETRA_P))
    assert mesh.triangle_count == 4 and directed_edges_pair_up(mesh.positions, mesh.faces)
    assert signed_volume(mesh.positions, mesh.faces) == pytest.approx(1 / 6)


def test_obj_records_load_as_the_format_defines_them(tmp_path):
    # negative indices count back from the last vertex read, positive ones may point ahead,
    # comments may end a line, and v/vt/vn entries name the vertex first
    text = (
        "v 0 0 0\nv 1 0 0\nv 0 1 0  # third\nvt 0 0\nvn 0 0 1\n"
        "f -3/1/1 -2/1/1 -1/1/1\n"
        "f 1//1 3//1 4//1  # the fourth vertex comes next\nv 0 0 1\n"
    )
    path = tmp_path / "records.obj"
    path.write_text(text)
    mesh = softrice.scenes.files.read_mesh(path, smooth=False)
    corners = [sorted(map(tuple, mesh.positions[f])) for f in mesh.faces]
    assert corners == [
        [(0, 0, 0), (0, 1, 0), (1, 0, 0)],
        [(0, 0, 0), (0, 0, 1), (0, 1, 0)],
    ]


@pytest.mark.parametrize(
    ("lines", "line", "problem"),
    [
        ("f 1 2 9", 4, "face index 9 refers to no vertex (the file has 3)"),
        ("f 0 1 2", 4, "face index 0 refers to no vertex"),
        ("f 1 2 x", 4, "face entry 'x' is not"),
        ("f 1 2", 4, "a face needs at least three vertices, got 'f 1 2'"),
        ("f 1 2 1.5", 4, "face entry '1.5'"),
        ("f -1 -2 -4", 4, "face index -4 refers to no vertex (3 read so far)"),
        ("f 1/2 2/1 3/1\nvt 0 0", 4, "face index 2 refers to no texture coordinate"),
        ("f 1//1 2//1 3//1", 4, "face index 1 refers to no normal (the file has 0)"),
        ("v 1 2", 4, "a vertex needs three numbers 'v x y z', got 'v 1 2'"),
        ("v 1 2 z", 4, "a vertex needs three numbers"),
    ],
)
def test_malformed_obj_lines_raise_one_line_naming_file_and_line(tmp_path, lines, line, problem):
    path = tmp_path / "bad.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n" + lines + "\n")
    with pytest.raises(ValueError, match=re.escape(f"bad.obj: line {line}: {problem}")) as info:
        load_scene(path)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("suffix", ["obj", "off", "stl", "ply"])
def test_garbage_mesh_files_raise_one_line_naming_the_file(tmp_path, suffix):
    path = tmp_path / f"garbage.{suffix}"
    path.write_bytes(np.random.default_rng(14).bytes(600))
    with pytest.raises(ValueError, match=rf"garbage\.{suffix}") as info:
        load_scene(path)
    assert "\n" not in str(info.value)
    if suffix == "obj":
        assert "not a text OBJ file (binary byte" in str(info.value)


# ---------------------------------------------------------------------------------------------
# the extra test meshes (not shipped: see skip reason)

#: Vertices and triangles of each extra mesh as the public collection lists them.
EXTRA_MESHES = {
    "stanford-bunny.obj": (34_834, 69_451),
    "fandisk.obj": (6_475, 12_946),
    "rocker-arm.obj": (10_044, 20_088),
}


def extra_mesh_folder() -> Path | None:
    """``$SOFTRICE_MESHES``, else ``../shared/meshes/`` beside the repository, if it holds them."""
    here = Path(__file__).resolve().parents[1]
    env = os.environ.get("SOFTRICE_MESHES")
    folder = Path(env) if env else here.parent / "shared" / "meshes"
    return folder if all((folder / name).is_file() for name in EXTRA_MESHES) else None


needs_extra_meshes = pytest.mark.skipif(
    extra_mesh_folder() is None,
    reason=(
        "needs the extra test meshes " + ", ".join(EXTRA_MESHES) + " (from the GitHub "
        "collection alecjacobson/common-3d-test-models): put them in a folder "
        "and set SOFTRICE_MESHES=/that/folder, or in ../shared/meshes/ beside the repository"
    ),
)


def euler_characteristic(faces: np.ndarray) -> int:
    """V - E + F of a triangle mesh (2 for a sphere, 0 for a torus)."""
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    return len(np.unique(faces)) - len(np.unique(edges, axis=0)) + len(faces)


@needs_extra_meshes
@pytest.mark.parametrize("name", sorted(EXTRA_MESHES))
def test_extra_meshes_load_with_their_published_counts(name):
    mesh = softrice.scenes.files.read_mesh(extra_mesh_folder() / name)
    assert (len(mesh.positions), mesh.triangle_count) == EXTRA_MESHES[name]
    assert np.isfinite(mesh.normals).all()
    assert signed_volume(mesh.positions, mesh.faces) > 0.0  # wound outward
    # fandisk is a closed genus-0 part, the rocker arm has one hole through it; the bunny is
    # a scan with holes in its base
    expected = {"fandisk.obj": 2, "rocker-arm.obj": 0}
    if name in expected:
        assert directed_edges_pair_up(mesh.positions, mesh.faces)
        assert euler_characteristic(mesh.faces) == expected[name]


def test_a_mesh_given_twice_merges_as_two_copies():
    tetra = Mesh(TETRA_P, TETRA_F)
    m = Scene([tetra, tetra], Camera.look_at((0, 0, 5), (0, 0, 0)), default_light()).merged()
    np.testing.assert_array_equal(m.positions, np.vstack([TETRA_P, TETRA_P]))
    np.testing.assert_array_equal(m.faces, np.vstack([TETRA_F, np.asarray(TETRA_F) + 4]))
    assert not np.shares_memory(m.positions, tetra.positions)


def test_merging_copies_meshes_that_share_a_writable_buffer():
    # views into one writable buffer, back to back: merging must not hand out that buffer
    buffer = np.vstack([TETRA_P, TETRA_P + 2.0])
    meshes = [Mesh._adopt(buffer[k * 4 : k * 4 + 4], np.array(TETRA_F), DEFAULT_ALBEDO,
                          None, "") for k in range(2)]  # fmt: skip
    assert buffer.flags.writeable
    m = softrice.scene.merge_meshes(meshes)
    assert not np.shares_memory(m.positions, buffer)
    np.testing.assert_array_equal(m.positions, np.vstack([TETRA_P, TETRA_P + 2.0]))


@pytest.mark.parametrize("n_faces", [1, 3, (1 << 15) + 7])
def test_face_normals_in_blocks_equal_the_whole_array_formula(n_faces):
    rng = np.random.default_rng(n_faces)
    positions = rng.normal(size=(n_faces + 5, 3))
    faces = rng.integers(0, len(positions), size=(n_faces, 3))
    faces[0] = [1, 1, 2]  # a degenerate face: +y
    a, b, c = (positions[faces[:, k]] for k in range(3))
    cross = np.cross(b - a, c - a)
    length = np.linalg.norm(cross, axis=1)
    expected = np.where(length[:, None] > 0.0, cross / np.where(length > 0, length, 1)[:, None],
                        [0.0, 1.0, 0.0])  # fmt: skip
    assert face_normals(positions, faces).tobytes() == expected.tobytes()
