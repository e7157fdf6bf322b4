"""Tests for softrice.views: every buffer PNG explains its colours and still holds its data.

The references are independent of the code under test: matplotlib's own colour tables and
colour sequences, the 8-bit rule ``floor(x * 255 + 0.5)`` of ``write_png`` written out here,
and the shapes a frame's buffers have.
"""

from __future__ import annotations

import doctest

import imageio.v3 as iio
import matplotlib
import numpy as np
import pytest

import softrice as sr
from softrice import images, views

KEYED = ("depth", "view_depth", "normal", "visibility", "obscurance", "cascade", "texel_density")


def _code(rgb) -> np.ndarray:
    """The 8-bit codes write_png stores for display values (round half up)."""
    return np.floor(np.clip(np.asarray(rgb, np.float64), 0, 1) * 255 + 0.5).astype(np.uint8)


@pytest.fixture(scope="module")
def frame():
    # odd sizes; hard shadows keep it quick; 3 cascades of an odd map size
    scene = sr.builtin_scene("box-on-plane")
    return sr.render(scene, 97, 61, cascades=3, shadow_size=129, shadow_filter="hard")


@pytest.fixture(scope="module")
def written(frame, tmp_path_factory):
    out = tmp_path_factory.mktemp("views")
    frame.save(out)
    return out


def test_frame_views_are_the_view_images(frame):
    described = views.frame_views(frame)
    plain = frame.views()
    assert list(plain) == list(described)
    assert {*KEYED, "image", "albedo", "triangle", "mesh", "shadow_map_0"} <= set(plain)
    for name, image in plain.items():
        np.testing.assert_array_equal(image, described[name].image)
        if not name.startswith("shadow_map"):
            assert image.shape == (61, 97, 3), name
    for name in KEYED:
        assert described[name].caption.startswith(f"{name}:"), name
    assert described["image"].caption == ""


def test_pngs_hold_the_view_at_the_top_left_and_a_key_below(frame, written):
    for name, view in frame.views().items():
        png = iio.imread(written / f"{name}.png")
        h, w = view.shape[:2]
        np.testing.assert_array_equal(png[:h, :w], _code(view), err_msg=name)
        if name == "image":
            assert png.shape == (h, w, 3)  # the picture itself carries no key
        else:
            assert png.shape[0] > h and png.shape[1] >= max(w, views.MIN_KEY_WIDTH), name
            key = png[h:]
            assert (key == 255).all(axis=-1).any(), f"{name}: no white text in the key"


def test_cascade_colours_are_matplotlibs_petroff10():
    # written out in views.py so that `import softrice` needs no matplotlib
    expected = np.array(matplotlib.color_sequences["petroff10"], np.float64)
    assert views.CASCADE_COLOURS.shape == expected.shape
    assert (views.CASCADE_COLOURS == expected).all()


def test_importing_softrice_loads_no_plotting_or_mesh_library():
    import subprocess
    import sys

    code = ("import sys, softrice; print(sorted(m for m in ('matplotlib', 'trimesh', 'imageio')"
            " if m in sys.modules))")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_cascade_key_has_a_swatch_of_every_cascade_colour(frame, written):
    png = iio.imread(written / "cascade.png")
    h = frame.cascade.shape[0]
    key_colours = {tuple(c) for c in png[h:].reshape(-1, 3)}
    petroff = matplotlib.color_sequences["petroff10"]
    used = sorted(set(np.unique(frame.cascade).tolist()) - {-1})
    assert used, "the frame uses no cascade"
    view_colours = {tuple(c) for c in png[:h, : frame.cascade.shape[1]].reshape(-1, 3)}
    for k in range(len(frame.shadows.cascades)):
        code = tuple(_code(petroff[k]).tolist())
        assert code in key_colours, f"cascade {k} has no swatch"
        assert (k in used) == (code in view_colours), f"cascade {k}"


def _ramp_row(key: np.ndarray) -> np.ndarray:
    """The key row with the most distinct colours: a row through the colour ramp."""
    counts = [len({tuple(c) for c in row}) for row in key]
    return key[int(np.argmax(counts))]


@pytest.mark.parametrize(
    ("name", "cmap", "lo", "hi"),
    [("visibility", "inferno", 0.0, 1.0), ("texel_density", "coolwarm", -4.0, 4.0)],
)
def test_colour_ramp_runs_from_the_low_to_the_high_colour(frame, written, name, cmap, lo, hi):
    png = iio.imread(written / f"{name}.png")
    row = _ramp_row(png[frame.cascade.shape[0] :])
    bar = row[np.any(row != 0, axis=-1)]
    table = matplotlib.colormaps[cmap]
    np.testing.assert_array_equal(bar[0], _code(table(0.0)[:3]))
    np.testing.assert_array_equal(bar[-1], _code(table(1.0)[:3]))
    view = views.frame_views(frame)[name]
    # the ticks name values at their place: the middle of the ramp is the middle value
    labels = dict((text, t) for t, text in view.ticks)
    middle = "0.5" if name == "visibility" else "1 texel per pixel"
    assert labels[middle] == pytest.approx(0.5)
    assert np.isclose((lo + hi) / 2, lo + labels[middle] * (hi - lo))


def test_texel_density_blue_where_undersampled_red_where_texels_spare(frame):
    density = sr.shadows.cascades.texel_density(frame.gbuffer, frame.shadows)
    view = views.frame_views(frame)["texel_density"].image
    under = np.isfinite(density) & (density < 0.7)  # one texel spread over > 1.4 pixels
    spare = np.isfinite(density) & (density > 1.4)
    assert under.sum() > 50 and spare.sum() > 50
    assert np.all(view[under][:, 2] > view[under][:, 0])  # blue over red
    assert np.all(view[spare][:, 0] > view[spare][:, 2])  # red over blue
    # the colour is matplotlib's coolwarm at log2(density) over [-4, 4], 1 texel at 0.5
    t = (np.clip(np.log2(density[spare | under]), -4, 4) + 4) / 8
    expected = matplotlib.colormaps["coolwarm"](t)[:, :3]
    np.testing.assert_allclose(view[spare | under], expected, atol=1e-6)
    assert np.all(view[~np.isfinite(density)] == 0.5)  # no value: mid grey
    assert (~np.isfinite(density)).any()  # the background: so the key names the grey
    swatches = views.frame_views(frame)["texel_density"].swatches
    assert swatches == (((0.5, 0.5, 0.5), "no value"),)


def test_visibility_is_inferno_dark_in_shadow_bright_in_light(frame):
    vis = frame.visibility
    view = views.frame_views(frame)["visibility"].image
    lit = np.isfinite(vis)
    assert (vis[lit] == 0).any() and (vis[lit] == 1).any()
    np.testing.assert_allclose(view[lit], matplotlib.colormaps["inferno"](vis[lit])[:, :3],
                               atol=1e-6)  # fmt: skip
    luma = view @ np.array([0.2126, 0.7152, 0.0722])
    assert luma[lit & (vis == 0)].max() < 0.05 < 0.9 < luma[lit & (vis == 1)].min()


def test_shadow_map_key_in_metres_of_the_light_frustum(frame):
    c = frame.shadows.cascades[0]
    view = views.frame_views(frame)[f"shadow_map_{c.index}"]
    depth = c.depth[c.depth != 1.0]
    far = float(view.ticks[-1][1].removesuffix(" m"))
    assert far == pytest.approx(float(depth.max()) * c.depth_range, rel=0.01, abs=0.01)


def test_contact_sheet_tiles_are_camera_sized():
    frame = sr.render(sr.builtin_scene("box-on-plane"), 320, 180, shadow_size=512,
                      shadow_filter="hard")  # fmt: skip
    described = views.frame_views(frame)
    assert views.tile_size(320, 180) == (320, 180)
    sheet = views.contact_sheet(described, (320, 180), columns=4)
    rows = -(-len(described) // 4)
    assert sheet.shape[1] == 4 * 320 + 5 * 6  # tiles as wide as the camera image
    assert sheet.shape[0] < rows * 180 * 2  # each tile's key is less tall than its picture
    # the sheet's frame colour only fills the padding and the empty cells of the last row
    grey = np.all(np.abs(sheet - 0.25) < 1e-6, axis=-1).mean()
    empty_cells = 4 * rows - len(described)
    assert grey < 0.06 + empty_cells / (4 * rows)


def test_keyed_widens_narrow_views_and_scales_big_ones_down():
    view = views.View(np.full((8, 20, 3), 0.5, np.float32), "narrow: a long caption " * 5)
    out = views.keyed(view)
    assert out.shape[1] == views.MIN_KEY_WIDTH
    np.testing.assert_array_equal(out[:8, :20], view.image)
    big = views.View(np.ones((1000, 1000, 3), np.float32), "big: a square map")
    out = views.keyed(big, 320, 180)
    assert out.shape[1] == 320 and np.all(out[:180, :180] == 1.0) and np.all(out[:180, 180:] == 0)


def test_views_of_a_frame_without_shadows_or_obscurance_say_so():
    frame = sr.render(sr.builtin_scene("sphere"), 33, 21, shadow_filter=None, obscurance=None)
    described = views.frame_views(frame)
    assert "cascade" not in described and not any(n.startswith("shadow_map") for n in described)
    assert "shadows are off" in described["visibility"].caption
    assert "obscurance is off" in described["obscurance"].caption
    lit = matplotlib.colormaps["inferno"](1.0)[:3]
    np.testing.assert_allclose(
        described["visibility"].image[frame.gbuffer.mask],
        np.broadcast_to(lit, (frame.gbuffer.mask.sum(), 3)),
        atol=1e-6,
    )


def test_cascade_to_rgb_rejects_floats():
    with pytest.raises(ValueError, match="cascade"):
        views.cascade_to_rgb(np.zeros((2, 2), np.float32))


@pytest.mark.parametrize("module", [images, views])
def test_docstring_examples(module):
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


def test_saved_contact_sheet_of_a_small_render_is_sized_by_the_camera(tmp_path):
    # shadow maps far larger than the image: the sheet must not grow to their size
    frame = sr.render(sr.builtin_scene("box-on-plane"), 320, 180, cascades=2, shadow_size=1024,
                      shadow_filter="hard")  # fmt: skip
    frame.save(tmp_path)
    sheet = iio.imread(tmp_path / "contact_sheet.png")
    n = len(views.frame_views(frame))
    rows = -(-n // 4)
    assert sheet.shape[1] == 4 * 320 + 5 * 6  # four camera-sized tiles and the padding
    assert sheet.shape[0] < rows * 2 * 180  # no tile taller than twice the camera image


def test_saved_contact_sheet_is_the_float_sheet_encoded(frame, written):
    # write_views lays the sheet out in uint8 from encoded tiles: the same pixels as the
    # public float sheet through the 8-bit rule (odd camera size, shadow maps scaled down)
    described = views.frame_views(frame)
    want = _code(views.contact_sheet(described, views.tile_size(97, 61)))
    np.testing.assert_array_equal(iio.imread(written / "contact_sheet.png"), want)
