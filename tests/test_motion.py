"""Tests of softrice.motion (camera paths, shimmer) and shadows/stabilize.py."""

from __future__ import annotations

import dataclasses
import math

import imageio.v3 as iio
import numpy as np
import pytest

import softrice as sr
from softrice import motion
from softrice.shadows import cascades as C
from softrice.shadows.stabilize import Stabilization, quantized_half, stable_box


@pytest.fixture(scope="module")
def box_scene():
    return sr.builtin_scene("box-on-plane")


# --- the metric ----------------------------------------------------------------------------


def test_shimmer_counts_a_synthetic_flicker_exactly():
    rng = np.random.default_rng(7)
    k, n = 6, 1001
    vis = np.ones((k, n))
    flicker = rng.choice(n, 37, replace=False)
    vis[1::2, flicker] = 0.0  # 37 points flip at every one of the 5 frame pairs
    seen = np.ones((k, n), bool)
    assert motion.shimmer_fraction(vis, seen) == pytest.approx(37 / n, abs=0)
    # points not seen in a pair do not count in that pair
    seen[2, flicker[:10]] = False  # pairs (1, 2) and (2, 3) lose 10 flickering points
    expected = (3 * 37 / n + 2 * 27 / (n - 10)) / 5
    assert motion.shimmer_fraction(vis, seen) == pytest.approx(expected, rel=1e-12)


def test_temporal_std_of_a_two_level_flicker():
    vis = np.array([[1.0, 0.5], [0.0, 0.5], [1.0, 0.5], [0.0, 0.5]])
    assert motion.temporal_std(vis, np.ones_like(vis, bool)) == pytest.approx(0.25)


def test_shimmer_needs_two_frames_and_one_shape():
    assert math.isnan(motion.shimmer_fraction(np.ones((1, 3)), np.ones((1, 3), bool)))
    with pytest.raises(ValueError, match="one shape"):
        motion.shimmer_fraction(np.ones((2, 3)), np.ones((2, 4), bool))


# --- paths ---------------------------------------------------------------------------------


def test_paths_move_as_named(box_scene):
    cam = box_scene.camera
    d = float(np.linalg.norm(cam.target - cam.eye))
    dolly = motion.camera_path(cam, "dolly", 5)
    assert np.allclose(dolly.cameras[-1].eye - cam.eye, 0.02 * d * cam.forward)
    strafe = motion.camera_path(cam, "strafe", 3, amount=0.3)
    step = strafe.cameras[-1].eye - cam.eye
    assert np.linalg.norm(step) == pytest.approx(0.3)
    assert abs(np.dot(step, cam.forward)) < 1e-12 and abs(np.dot(step, cam.up)) < 1e-12
    turn = motion.camera_path(cam, "turn", 4, amount=3.0)
    f0, f1 = cam.forward, turn.cameras[-1].forward
    assert np.allclose(turn.cameras[-1].eye, cam.eye)
    flat = [np.array([v[0], v[2]]) / np.hypot(v[0], v[2]) for v in (f0, f1)]
    assert math.degrees(math.acos(np.clip(flat[0] @ flat[1], -1, 1))) == pytest.approx(3.0)
    sway = motion.camera_path(cam, "sway", 4, amount=0.5)  # in, back, out, back
    offsets = [float(np.dot(c.eye - cam.eye, cam.forward)) for c in sway.cameras]
    assert offsets == pytest.approx([0.0, 0.5, 0.0, -0.5], abs=1e-12)
    assert all(np.allclose(c.forward, cam.forward) for c in sway.cameras)


def test_keyframes_pass_through_every_key():
    keys = [sr.Camera.look_at((x, 1.0, 5.0), (x, 0.0, 0.0)) for x in (0.0, 1.0, 3.0)]
    path = motion.keyframes(keys, 7)
    xs = [float(c.eye[0]) for c in path.cameras]
    assert xs == pytest.approx([0, 1 / 3, 2 / 3, 1, 5 / 3, 7 / 3, 3], abs=1e-12)


@pytest.mark.parametrize("frames", [0, -1, 2.5, True])
def test_bad_frame_counts(box_scene, frames):
    with pytest.raises(ValueError, match="frames"):
        motion.camera_path(box_scene.camera, "dolly", frames)


def test_unknown_path_kind(box_scene):
    with pytest.raises(ValueError, match="dolly, strafe, turn"):
        motion.camera_path(box_scene.camera, "orbit", 3)


# --- rendering a path ----------------------------------------------------------------------


def test_a_still_camera_has_zero_shimmer(box_scene):
    still = motion.camera_path(box_scene.camera, "strafe", 3, amount=0.0)
    clip = motion.render_path(box_scene, still, 61, 37, partition="sdsm", shadow_filter="pcf")
    m = motion.shimmer(clip)
    assert m["points"] > 500
    assert m["shimmer"] == 0.0 and m["temporal_std"] == 0.0


def test_stabilised_cascades_stop_the_shimmer_of_a_strafe(box_scene):
    path = motion.camera_path(box_scene.camera, "strafe", 3, amount=0.05)
    result = {}
    for partition, stabilize in (("pssm", False), ("pssm", True), ("sdsm", False),
                                 ("sdsm", "full")):  # fmt: skip
        settings = dict(partition=partition, cascades=2, shadow_size=256, stabilize=stabilize)
        clip = motion.render_path(box_scene, path, 97, 55, shadow_filter="hard", **settings)
        result[partition, stabilize] = motion.shimmer(clip)["shimmer"]
    assert result["pssm", False] > 0.001 and result["sdsm", False] > 0.0
    assert result["pssm", True] == 0.0 and result["sdsm", "full"] == 0.0


def test_a_strafe_needs_no_fixed_basis_and_rectangular_texels_stabilise_too(box_scene):
    # a strafe keeps the camera's forward, so the camera-following light basis does not
    # turn: snapped, quantized boxes stop the shimmer in it; rectangular boxes per axis
    from softrice.shadows.stabilize import Stabilization

    path = motion.camera_path(box_scene.camera, "strafe", 3, amount=0.05)
    camera_basis = Stabilization(snap=True, quantize=2.0**0.25, hysteresis=0.25)
    result = {}
    for shape, stabilize in (("square", "none"), ("square", camera_basis),
                             ("rectangular", "none"), ("rectangular", "full"),
                             ("rectangular", camera_basis)):  # fmt: skip
        clip = motion.render_path(
            box_scene,
            path,
            97,
            55,
            shadow_filter="hard",
            cascades=2,
            shadow_size=256,
            stabilize=stabilize,
            texel_shape=shape,
        )
        result[shape, stabilize] = motion.shimmer(clip)["shimmer"]
    assert result["square", "none"] > 0.0 and result["rectangular", "none"] > 0.0
    assert result["square", camera_basis] == 0.0
    assert result["rectangular", "full"] == 0.0 and result["rectangular", camera_basis] == 0.0


def test_save_writes_frames_and_a_looping_gif(box_scene, tmp_path):
    path = motion.camera_path(box_scene.camera, "turn", 3)
    clip = motion.render_path(box_scene, path, 33, 21, shadow_filter="hard")
    written = clip.save(tmp_path)
    assert [p.name for p in written] == ["frame_000.png", "frame_001.png", "frame_002.png",
                                         "animation.gif"]  # fmt: skip
    gif = iio.imread(tmp_path / "animation.gif", index=None)
    assert gif.shape[:3] == (3, 21, 33)
    assert not list(tmp_path.glob(".*tmp"))


# --- stabilisation -------------------------------------------------------------------------


@pytest.mark.parametrize("ratio", [2.0, 2.0**0.25, 1.5])
def test_quantized_half_is_the_smallest_power_above(ratio):
    rng = np.random.default_rng(3)
    for half in rng.uniform(0.01, 500.0, 200):
        q = quantized_half(float(half), ratio)
        powers = ratio ** np.arange(-40, 60, dtype=np.float64)
        assert q == pytest.approx(powers[powers >= half * (1 - 1e-12)].min(), rel=1e-12)


def test_stable_box_snaps_quantizes_and_keeps_the_previous_size():
    steps = Stabilization(snap=True, quantize=2.0, hysteresis=0.25)
    lo, hi = np.array([0.37, -1.21, 2.0]), np.array([3.37, 1.79, 5.0])  # half 1.5
    a_lo, a_hi = stable_box(lo, hi, 16, steps)
    assert a_hi[0] - a_lo[0] == pytest.approx(4.0)  # half quantized up to 2
    texel = 4.0 / 16
    assert np.allclose(a_lo[:2] / texel, np.round(a_lo[:2] / texel), atol=1e-9)
    assert a_lo[0] <= lo[0] and a_hi[0] >= hi[0] - texel  # moved by less than a texel
    assert (a_lo[2], a_hi[2]) == (2.0, 5.0)
    # a needed box a little smaller (half 0.9 -> quantized 1) keeps the previous size 1.2?
    small = (np.array([0.0, 0.0, 0.0]), np.array([1.8, 1.8, 1.0]))
    kept = stable_box(*small, 16, steps, previous=(np.zeros(3), np.array([2.4, 2.4, 1.0])))
    assert kept[1][0] - kept[0][0] == pytest.approx(2.4)  # 1.2 <= 1.25 x 1
    shrunk = stable_box(*small, 16, steps, previous=(np.zeros(3), np.array([4.0, 4.0, 1.0])))
    assert shrunk[1][0] - shrunk[0][0] == pytest.approx(2.0)  # 2 > 1.25 x 1: shrink


def test_named_stabilization_and_bad_names():
    assert not Stabilization.named(False, "sdsm").active
    assert Stabilization.named("snap", "sdsm") == Stabilization(fixed_basis=True, snap=True)
    assert Stabilization.named(True, "pssm").quantize == 0.0
    with pytest.raises(ValueError, match="stabilize"):
        Stabilization.named("wobbly", "sdsm")
    with pytest.raises(ValueError, match="quantize"):
        Stabilization(quantize=0.5)


def test_a_texel_multiple_translation_shifts_a_stabilised_map(box_scene):
    # the surface points stay fixed; only the cascade follows a camera moved by k texels
    g = sr.render(box_scene, 96, 54, shadow_filter=None).gbuffer
    first = C.build_cascades(box_scene, g, 16 / 9, "pssm", 1, 128, stabilize=True)
    c0 = first.cascades[0]
    texel = (c0.hi[0] - c0.lo[0]) / c0.size
    k = 5
    step = first.basis[0] * k * texel  # light-space +x, in world coordinates
    cam = box_scene.camera
    moved_cam = dataclasses.replace(cam, eye=cam.eye + step, target=cam.target + step)
    moved = C.build_cascades(dataclasses.replace(box_scene, camera=moved_cam), g, 16 / 9,
                             "pssm", 1, 128, stabilize=True)  # fmt: skip
    m0 = moved.cascades[0]
    assert (m0.lo[0] - c0.lo[0]) / texel == pytest.approx(k, abs=1e-6)
    assert m0.lo[1] == pytest.approx(c0.lo[1], abs=1e-9 * texel)

    def light_z(c):  # window depth back to light-space z, so a changed near plane cancels
        return c.hi[2] - c.depth.astype(np.float64) * (c.hi[2] - c.lo[2])

    old, new = light_z(c0)[:, k:], light_z(m0)[:, :-k]  # row 0 at the top; x to the right
    covered = (c0.depth[:, k:] < 1) & (m0.depth[:, :-k] < 1)
    assert covered.sum() > 300
    same = np.abs(old - new) <= 1e-5 * (c0.hi[2] - c0.lo[2])
    assert same[covered].mean() > 0.999


def test_a_clip_without_its_frames_measures_the_same_shimmer(box_scene):
    path = motion.camera_path(box_scene.camera, "turn", 3, amount=2.0)
    settings = dict(partition="pssm", cascades=2, shadow_size=128, shadow_filter="hard")
    full = motion.render_path(box_scene, path, 61, 37, **settings)
    light = motion.render_path(box_scene, path, 61, 37, keep_frames=False, **settings)
    assert len(full.frames) == 3 and len(light.frames) == 1
    assert motion.shimmer(full) == motion.shimmer(light)
    assert motion.shimmer(full)["shimmer"] > 0
    assert all(np.array_equal(a, b) for a, b in zip(full.images(), light.images(), strict=True))


def test_keyframes_from_toml(tmp_path):
    from softrice.scenes import asset_path

    scene = sr.load_scene(asset_path("spot-on-plane.toml"))
    assert len(scene.keyframes) == 3
    assert np.allclose(scene.keyframes[0].eye, scene.camera.eye)
    assert scene.keyframes[1].fov_y == scene.camera.fov_y  # defaults to [camera]'s
    path = motion.scene_path(scene, "keyframes", 5)
    assert np.allclose(path.cameras[2].eye, scene.keyframes[1].eye)
    bad = tmp_path / "bad.toml"
    bad.write_text('[[mesh]]\nprimitive = "plane"\n[[keyframe]]\neye = [0, 1, 5]\n')
    with pytest.raises(ValueError, match="keyframe.*eye and target"):
        sr.load_scene(bad)
    with pytest.raises(ValueError, match="no keyframes"):
        motion.scene_path(sr.builtin_scene("plane"), "keyframes", 3)


def test_a_dollied_camera_still_sees_the_grazing_floor(box_scene):
    """A camera dollied a little still sees (nearly) every light-facing point of the first
    frame, also where the floor is seen at a grazing angle (view cosine < 0.2, where one
    pixel covers a long strip of the floor). A distance test without the 1/cos stretch
    keeps 76 % of these points here."""
    grazing = dataclasses.replace(
        box_scene.camera, eye=np.array([0.0, 0.35, 6.0]), target=np.array([0.0, 0.0, -4.0])
    )
    path = motion.camera_path(grazing, "dolly", 2, amount=0.03)
    frames = [sr.render(motion.with_camera(box_scene, c), 161, 91) for c in path.cameras]
    points = motion.surface_points(frames[0].gbuffer, box_scene.light.direction)
    view = grazing.eye - points.position
    cos = np.abs(np.einsum("nk,nk->n", points.normal, view)) / np.linalg.norm(view, axis=1)
    low = cos < 0.2
    assert low.sum() > 300  # the case the test is about is present
    seen = motion.seen_by(points, frames[1], path.cameras[1])
    assert seen[low].mean() > 0.98
    assert seen.mean() > 0.98
