"""End to end: every partition x shadow filter x obscurance renders a consistent frame.

Issue 6's contract for ``softrice.render``: finite values where there is geometry, NaN (or
-1 for ids) where there is none, and buffers that agree with each other and with the
ray-traced ground truth: a pixel that the ground truth puts in shadow, on a surface facing
the light, is darker in the image than a lit pixel of the same albedo.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import softrice as sr
from softrice.obscurance.area_sampling import area_sampling
from softrice.obscurance.hemisphere import hemisphere_remap
from softrice.obscurance.line_sampling import line_sampling
from softrice.obscurance.mbvo import mbvo
from softrice.pipeline import OBSCURANCES, PARTITIONS, PRESETS, SHADOW_FILTERS
from softrice.reference import dilate, ray_traced_visibility

W, H = 80, 50
# The box on its plane, seen from the side its long shadow falls to.
SCENE = sr.Scene(
    meshes=sr.builtin_scene("box-on-plane").meshes,
    camera=sr.Camera.look_at((-1.0, 3.5, 3.5), (-0.8, 0.0, -0.5), fov_y=50, near=0.1, far=30),
    light=sr.DirectionalLight(direction=(-1.0, -0.8, -0.4)),
)


@pytest.fixture(scope="module")
def truth():
    frame = sr.render(SCENE, W, H, shadow_filter=None)
    return ray_traced_visibility(SCENE, frame.gbuffer)


def _regions(frame, truth):
    """Shadowed and lit pixels of the ground (one albedo, facing the light), each at least
    two pixels from the other kind, so that no filter's penumbra reaches them."""
    g = frame.gbuffer
    n_dot_l = np.einsum("hwc,c->hw", np.nan_to_num(g.normal), SCENE.light.to_light)
    ground = g.mask & (n_dot_l > 0.2) & (g.mesh == np.bincount(g.mesh[g.mask]).argmax())
    shadowed, lit = ground & (truth == 0), ground & (truth == 1)
    return shadowed & ~dilate(lit, 2), lit & ~dilate(shadowed, 2)


COMBINATIONS = list(itertools.product(PARTITIONS, SHADOW_FILTERS, OBSCURANCES))


@pytest.mark.parametrize(("partition", "shadow_filter", "obscurance"), COMBINATIONS)
def test_every_combination_renders_a_consistent_frame(partition, shadow_filter, obscurance, truth):
    frame = sr.render(
        SCENE, W, H, partition=partition, shadow_filter=shadow_filter, obscurance=obscurance,
        cascades=2, shadow_size=128, obscurance_samples=8,
    )  # fmt: skip
    mask = frame.gbuffer.mask
    assert 0 < mask.sum() < mask.size
    assert np.isfinite(frame.image[mask]).all() and np.isnan(frame.image[~mask]).all()
    for name in ("visibility", "obscurance"):
        buf = getattr(frame, name)
        assert buf.dtype == np.float32, name
        assert ((buf[mask] >= 0) & (buf[mask] <= 1)).all(), name
        assert np.isnan(buf[~mask]).all(), name
    assert (frame.cascade[~mask] == -1).all()
    if shadow_filter is None:
        assert (frame.visibility[mask] == 1).all() and (frame.cascade == -1).all()
    else:
        assert (frame.cascade[mask] >= 0).all()
    if obscurance is None:
        assert (frame.obscurance[mask] == 0).all()
    else:
        # a flat open ground is open (render's default obscurance_remap="hemisphere"):
        # most ground pixels are near 0
        assert np.median(frame.obscurance[mask]) < 0.1
        # and the buffer is the chosen technique's, with the radius the frame records
        args = (frame.gbuffer.view_depth, frame.settings["obscurance_radius"], SCENE.camera.fov_y)
        direct = {
            "ls": lambda: line_sampling(*args, samples=8, seed=0),
            "as": lambda: area_sampling(*args),
            "mbvo": lambda: mbvo(*args),
        }[obscurance]()
        np.testing.assert_array_equal(frame.obscurance, hemisphere_remap(direct))
    # The image agrees with the buffers: colour = albedo * (ambient (1 - O) + sun N.L V).
    g = frame.gbuffer
    n_dot_l = np.clip(np.nan_to_num(g.normal) @ SCENE.light.to_light, 0, None)
    sun = np.asarray(SCENE.light.color) * SCENE.light.intensity
    sky = frame.settings["ambient"] * (1 - frame.obscurance)
    light = sky[..., None] + (n_dot_l * frame.visibility)[..., None] * sun
    np.testing.assert_allclose(frame.image[mask], (g.albedo * light)[mask], rtol=1e-5, atol=1e-6)
    if shadow_filter is not None:
        shadowed, lit = _regions(frame, truth)
        assert shadowed.sum() >= 20 and lit.sum() >= 20
        luminance = frame.image.sum(axis=-1)
        # Every deep-shadow pixel is darker than the median lit pixel of the same albedo;
        # the ambient term alone is 0.5 of albedo, the sun adds >= 0.2 at these pixels.
        assert (luminance[shadowed] < np.median(luminance[lit])).mean() > 0.95


def test_presets_render():
    for name, options in PRESETS.items():
        options = {**options, "shadow_size": 128, "obscurance_samples": 8}
        frame = sr.render(SCENE, 48, 30, **options)
        assert np.isfinite(frame.image[frame.gbuffer.mask]).all(), name
        assert frame.settings["shadow_filter"] == PRESETS[name]["shadow_filter"]


def test_stochastic_obscurance_same_seed_same_png_bytes(tmp_path):
    a = sr.render(SCENE, 48, 30, obscurance="ls", obscurance_samples=8, seed=5)
    b = sr.render(SCENE, 48, 30, obscurance="ls", obscurance_samples=8, seed=5)
    c = sr.render(SCENE, 48, 30, obscurance="ls", obscurance_samples=8, seed=6)
    assert np.array_equal(a.obscurance, b.obscurance, equal_nan=True)
    assert not np.array_equal(a.obscurance, c.obscurance, equal_nan=True)
    pa, pb = a.save(tmp_path / "a"), b.save(tmp_path / "b")
    for x, y in zip(pa, pb, strict=True):
        if x.suffix == ".png":
            assert x.read_bytes() == y.read_bytes(), x.name
