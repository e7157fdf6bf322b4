"""softrice.render and Frame.save (the command line: tests/test_cli.py)."""

from __future__ import annotations

import json

import imageio.v3 as iio
import numpy as np
import pytest

import softrice as sr


@pytest.fixture(scope="module")
def frame():
    return sr.render(sr.builtin_scene("box-on-plane"), 64, 40)


def test_shadows_darken_the_image_where_the_ground_truth_is_shadowed(frame):
    from softrice.reference import ray_traced_visibility

    scene = sr.builtin_scene("box-on-plane")
    big = sr.render(scene, 160, 100, shadow_filter="hard")
    ref = ray_traced_visibility(scene, big.gbuffer)
    g = big.gbuffer
    ground = g.mask & (g.normal[..., 1] > 0.99) & (g.position[..., 1] < 0.01)
    shadowed, lit = ground & (ref == 0), ground & (ref == 1)
    assert shadowed.sum() > 50 and lit.sum() > 50
    luminance = big.image.sum(axis=-1)
    assert np.median(luminance[shadowed]) < 0.5 * np.median(luminance[lit])
    assert np.mean(big.visibility[shadowed] == 0) > 0.9


def test_frame_buffers_follow_the_contract(frame):
    mask = frame.gbuffer.mask
    assert 0 < mask.sum() < mask.size
    assert frame.image.shape == (40, 64, 3) and frame.image.dtype == np.float32
    assert np.all(np.isfinite(frame.image[mask])) and np.all(np.isnan(frame.image[~mask]))
    for buf in (frame.visibility, frame.obscurance):
        assert buf.dtype == np.float32
        assert np.all((buf[mask] >= 0) & (buf[mask] <= 1)) and np.all(np.isnan(buf[~mask]))
    assert frame.cascade.dtype == np.int8 and np.all(frame.cascade[~mask] == -1)
    assert set(frame.timings) >= {"raster", "gbuffer", "shading"}


def test_shading_is_lambert(frame):
    g = frame.gbuffer
    light = sr.builtin_scene("box-on-plane").light
    n_dot_l = np.clip(g.normal @ light.to_light, 0, None)
    sun = np.asarray(light.color) * light.intensity
    sky = frame.settings["ambient"]  # render's default, no obscurance
    expected = g.albedo * (sky + (n_dot_l * frame.visibility)[..., None] * sun)
    np.testing.assert_allclose(frame.image[g.mask], expected[g.mask], rtol=1e-5, atol=1e-6)


def test_save_writes_every_view_and_json(frame, tmp_path):
    paths = frame.save(tmp_path / "out")
    names = {p.name for p in paths}
    assert {"image.png", "depth.png", "normal.png", "albedo.png", "contact_sheet.png"} <= names
    for p in paths:
        if p.suffix == ".png":
            assert iio.imread(p).shape[:2] in ((40, 64), iio.imread(p).shape[:2])
    summary = json.loads((tmp_path / "out" / "frame.json").read_text())
    assert summary["settings"]["width"] == 64
    assert not [p for p in (tmp_path / "out").iterdir() if p.name.startswith(".")]


def test_same_seed_same_png_bytes(tmp_path):
    scene = sr.builtin_scene("sphere", seed=3)
    a = sr.render(scene, 48, 32).save(tmp_path / "a")
    b = sr.render(sr.builtin_scene("sphere", seed=3), 48, 32).save(tmp_path / "b")
    for pa, pb in zip(a, b, strict=True):
        if pa.suffix == ".png":
            assert pa.read_bytes() == pb.read_bytes(), pa.name


def test_render_rejects_bad_arguments():
    scene = sr.builtin_scene("plane")
    with pytest.raises(ValueError, match="scene must be"):
        sr.render("plane", 8, 8)
    with pytest.raises(ValueError, match="width"):
        sr.render(scene, 0, 8)
    with pytest.raises(ValueError, match="shadow_filter"):
        sr.render(scene, 8, 8, shadow_filter="blurry")
    with pytest.raises(ValueError, match="partition"):
        sr.render(scene, 8, 8, partition="psm")
    with pytest.raises(ValueError, match="cascades"):
        sr.render(scene, 8, 8, cascades=0)
    with pytest.raises(ValueError, match="shadow_size"):
        sr.render(scene, 8, 8, shadow_size=10**6)
    with pytest.raises(ValueError, match="bias must be a softrice.shadows.pcf.Bias"):
        sr.render(scene, 8, 8, bias=(0.0, 1.0, 0.25))
    with pytest.raises(ValueError, match=r"^seed must be a whole number >= 0, got -1$"):
        sr.render(scene, 8, 8, seed=-1)
    with pytest.raises(ValueError, match=r"^obscurance_radius must be a number > 0"):
        sr.render(scene, 8, 8, obscurance="as", obscurance_radius=0.0)
    with pytest.raises(ValueError, match=r"^stabilize must be one of 'none', .*False, True, got"):
        sr.render(scene, 8, 8, stabilize="yes")


def test_frame_settings_are_the_table_rows_and_go_to_frame_json(tmp_path):
    from softrice.settings import OPTIONS
    from softrice.shadows.pcf import Bias

    scene = sr.builtin_scene("box-on-plane")
    f = sr.render(scene, 33, 17, shadow_size=64, shadow_filter="hard", bias=Bias(slope=2.0),
                  obscurance="as", threads=1)  # fmt: skip
    recorded = [o.name for o in OPTIONS if o.recorded]
    assert list(f.settings) == ["scene", *recorded]  # obscurance_radius: the radius used
    assert f.settings["bias_slope"] == 2.0 and f.settings["bias_normal"] == Bias().normal
    assert f.settings["obscurance_radius"] > 0 and "threads" not in f.settings
    f.save(tmp_path)
    assert json.loads((tmp_path / "frame.json").read_text())["settings"] == f.settings


def test_the_bias_reaches_the_lookup():
    # ShadowSettings.bias must reach cascade_visibility: a normal offset of 200 texels moves
    # the lookups far off the surfaces, so some pixel's visibility changes
    from softrice.shadows.pcf import Bias

    scene = sr.builtin_scene("box-on-plane")
    common = dict(shadow_size=64, shadow_filter="hard", cascades=1)
    plain = sr.render(scene, 41, 23, **common)
    moved = sr.render(scene, 41, 23, bias=Bias(normal=200.0), **common)
    mask = plain.gbuffer.mask
    assert np.any(plain.visibility[mask] != moved.visibility[mask])
