"""The lessons run, write every step's pictures, do not block, and show what they claim.

Every ``lessons/NN_*.py`` is found by glob (so new lessons are covered automatically) and run
in-process at the tiny size its ``TEST_ARGS`` asks for, with ``--no-pause`` into a temporary
folder. Then one or more properties per lesson are checked on the functions the lesson uses
to build its pictures, so a lesson cannot silently stop teaching what its text says.
"""

from __future__ import annotations

import functools
import io
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

import softrice as sr
from softrice import transforms

LESSONS = Path(__file__).resolve().parent.parent / "lessons"
LESSON_FILES = sorted(LESSONS.glob("[0-9][0-9]_*.py"))
sys.path.insert(0, str(LESSONS))

import _lesson  # noqa: E402  (lessons/ is not a package)


@functools.cache
def lesson(stem: str):
    return _lesson.load(LESSONS / f"{stem}.py")


class FakeTTY(io.StringIO):
    def isatty(self) -> bool:
        return True


def no_input(*args):
    raise AssertionError("the lesson waited for Enter")


@pytest.fixture
def no_tty(monkeypatch):
    """Standard input is a pipe (not a terminal) and input() must not be called."""
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))
    monkeypatch.setattr("builtins.input", no_input)


def test_lessons_are_found():
    stems = [p.stem for p in LESSON_FILES]
    assert "01_triangles" in stems and "02_visibility_buffer" in stems


# ---------------------------------------------------------------------------------------------
# every lesson


@pytest.mark.parametrize("path", LESSON_FILES, ids=lambda p: p.stem)
def test_lesson_runs_and_writes_every_step(path, tmp_path, capsys, no_tty):
    module = lesson(path.stem)
    out = tmp_path / path.stem
    assert module.main([*module.TEST_ARGS, "--no-pause", "--out", str(out)]) == 0
    written = set(out.iterdir())
    for k in range(1, len(module.STEPS) + 1):
        pngs = sorted(out.glob(f"step{k:02d}_*.png"))
        assert pngs, f"step {k} of {path.stem} wrote no PNG"
        for png in pngs:
            image = iio.imread(png)
            assert image.ndim == 3 and image.shape[2] == 3 and min(image.shape[:2]) >= 8
            assert image.std() > 0, f"{png.name} is a flat colour"
            written.discard(png)
    assert not written, f"unexpected files: {sorted(p.name for p in written)}"
    text = capsys.readouterr().out
    n = len(module.STEPS)
    assert f"Step {n} of {n}" in text and "Done:" in text


def test_lesson_does_not_block_without_a_terminal(tmp_path, no_tty):
    module = lesson("01_triangles")
    assert module.main([*module.TEST_ARGS, "--out", str(tmp_path)]) == 0  # no --no-pause


def test_pause_only_waits_at_a_terminal(monkeypatch, tmp_path):
    calls = []
    monkeypatch.setattr("builtins.input", lambda *a: calls.append(a) or "")
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))
    assert _lesson.Lesson("t", tmp_path, 2).pause() is False
    monkeypatch.setattr(sys, "stdin", FakeTTY(""))
    assert _lesson.Lesson("t", tmp_path, 2, pause=False).pause() is False
    assert calls == []
    assert _lesson.Lesson("t", tmp_path, 2).pause() is True
    assert len(calls) == 1


def test_step_writes_named_pngs(tmp_path, no_tty):
    out = io.StringIO()
    les = _lesson.Lesson("t", tmp_path / "o", 1, stream=out)
    paths = les.step("A step", "Some text.", {"a": np.zeros((4, 5)), "b": np.ones((4, 5, 3))})
    assert [p.name for p in paths] == ["step01_a.png", "step01_b.png"]
    assert all(p.is_file() for p in paths)
    assert "Step 1 of 1: A step" in out.getvalue()


# ---------------------------------------------------------------------------------------------
# lesson 01


def test_01_top_left_rule_covers_once_where_the_naive_rule_covers_twice():
    m = lesson("01_triangles")
    for width, height in [(12, 9), (16, 12), (20, 11)]:
        c = m.shared_edge_counts(width, height)
        xy, _ = m.shared_edge_quad(width, height)
        n = int(xy[1, 0] - xy[0, 0])
        assert c["top_left"].max() == 1 and c["top_left"].sum() == n * n
        assert (c["naive"] == 2).sum() == n + 1  # every centre on the shared diagonal


def test_01_naive_rule_matches_softrice_away_from_edges():
    m = lesson("01_triangles")
    tri = m.example_triangle(16, 12)
    assert np.array_equal(m.naive_count([tri], 16, 12), m.coverage(tri, [[0, 1, 2]], 16, 12))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_01_watertight_meshes_cover_every_pixel_once(seed):
    counts = lesson("01_triangles").mesh_counts(12, 9, seed)
    for name, count in counts.items():
        assert count.min() == 1 and count.max() == 1, name


def test_01_window_to_clip_is_the_inverse_viewport():
    m = lesson("01_triangles")
    tri = m.example_triangle(16, 12)
    one = sr.coverage_count(m.window_to_clip(tri, 16, 12), np.array([[0, 1, 2]]), 16, 12)
    two = sr.coverage_count(m.window_to_clip(tri, 16, 12, w=2.5), np.array([[0, 1, 2]]), 16, 12)
    assert np.array_equal(one, two) and one.sum() > 0


def test_01_clipping_step_clips_what_crosses_the_near_plane():
    m = lesson("01_triangles")
    clip, faces = m.ground_view(96, 72)
    crossing = m.crosses_near_plane(clip, faces)
    assert crossing.sum() > 0 and (clip[:, 3] < 0).any()
    assert sr.rasterize(clip, faces, 96, 72).stats["clipped"] == crossing.sum()


def test_01_more_msaa_samples_give_more_coverage_levels():
    cov = lesson("01_triangles").msaa_coverage(16, 12)
    levels = [len(np.unique(cov[n].mean(axis=0))) for n in (1, 4, 8)]
    assert levels[0] == 2 and levels[0] < levels[1] < levels[2]


# ---------------------------------------------------------------------------------------------
# lesson 02


def test_02_screen_space_bary_is_exact_without_perspective():
    """With an orthographic camera (w = 1) screen-space barycentrics are the correct ones."""
    m = lesson("02_visibility_buffer")
    scene = sr.builtin_scene("box-on-plane")
    geo = scene.merged()
    ortho = transforms.orthographic(-4, 4, -2.25, 2.25, 0.1, 30.0)
    clip = transforms.to_clip(geo.positions, ortho @ scene.camera.view)
    r = sr.rasterize(clip, geo.faces, 160, 90)
    ss = m.screen_space_bary(r, clip, geo.faces, 160, 90)
    covered = (r.triangle >= 0) & ~np.isnan(ss).any(axis=-1)  # NaN: cut by the near plane
    assert covered.sum() > 1000
    np.testing.assert_allclose(ss[covered], r.bary[covered], atol=2e-5)


def test_02_only_perspective_correct_positions_match_the_pixel_rays():
    """Ground pixels: the perspective-correct position is where the pixel's ray meets the
    ground; the screen-space one is off by centimetres (the warping the lesson shows)."""
    m = lesson("02_visibility_buffer")
    scene = sr.builtin_scene("box-on-plane")
    geo, width, height = scene.merged(), 160, 90
    vp = scene.camera.view_projection(width / height)
    clip = transforms.to_clip(geo.positions, vp)
    r = sr.rasterize(clip, geo.faces, width, height)
    ground = r.triangle >= 0
    ground &= m.ground_faces(geo)[np.maximum(r.triangle, 0)]
    correct = m.interpolate(r.bary, r.triangle, geo.faces, geo.positions)[ground]
    bary = m.screen_space_bary(r, clip, geo.faces, width, height)
    wrong = m.interpolate(bary, r.triangle, geo.faces, geo.positions)[ground]
    hit = ray_hits_ground(vp, width, height)[ground]
    assert np.abs(correct - hit).max() < 2e-3
    assert np.nanmax(np.abs(wrong - hit)) > 0.05


def ray_hits_ground(vp, width, height) -> np.ndarray:
    """(H, W, 3) where the ray through each pixel centre meets the plane y = 0."""
    col, row = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    ndc = np.stack([2 * col / width - 1, 1 - 2 * row / height], axis=-1)
    inverse = np.linalg.inv(vp)

    def unproject(z):
        p = np.concatenate([ndc, np.full(ndc.shape[:2] + (1,), z), np.ones(ndc.shape[:2] + (1,))],
                           axis=-1) @ inverse.T  # fmt: skip
        return p[..., :3] / p[..., 3:]

    near, far = unproject(-1.0), unproject(1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = near[..., 1] / (near[..., 1] - far[..., 1])
    return near + t[..., None] * (far - near)


def test_02_checker_differs_between_the_two_interpolations(tmp_path, no_tty):
    m = lesson("02_visibility_buffer")
    scene = sr.builtin_scene("box-on-plane")
    geo = scene.merged()
    clip = transforms.to_clip(geo.positions, scene.camera.view_projection(16 / 9))
    r = sr.rasterize(clip, geo.faces, 160, 90)
    period = m.checker_period(geo, m.ground_faces(geo), r.triangle)
    good = m.checker(m.interpolate(r.bary, r.triangle, geo.faces, geo.positions), period)
    bary = m.screen_space_bary(r, clip, geo.faces, 160, 90)
    bad = m.checker(m.interpolate(bary, r.triangle, geo.faces, geo.positions), period)
    both = ~np.isnan(good) & ~np.isnan(bad)
    assert 0.02 < np.mean(good[both] != bad[both]) < 0.5
