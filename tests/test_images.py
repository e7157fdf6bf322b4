"""Tests for softrice.images: PNG output, sRGB curve, false-colour views, labels, layout."""

from __future__ import annotations

import itertools
import os
import struct
import warnings
import zlib

import imageio.v3 as iio
import numpy as np
import pytest

from softrice import images as im

# --------------------------------------------------------------------------------------------
# write_png


def _rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


@pytest.mark.parametrize("shape", [(5, 7), (5, 7, 3), (5, 7, 4), (1, 1)])
def test_png_round_trip_uint8_exact(tmp_path, shape):
    a = _rng().integers(0, 256, size=shape, dtype=np.uint8)
    out = im.write_png(tmp_path / "a.png", a)
    assert out == tmp_path / "a.png"
    b = iio.imread(out)
    assert b.dtype == np.uint8 and b.shape == a.shape
    np.testing.assert_array_equal(b, a)


def test_png_round_trip_uint16_grey_exact(tmp_path):
    a = _rng(1).integers(0, 65536, size=(6, 9), dtype=np.uint16)
    a[0, 0], a[0, 1] = 0, 65535
    b = iio.imread(im.write_png(tmp_path / "g16.png", a))
    assert b.dtype == np.uint16
    np.testing.assert_array_equal(b, a)


@pytest.mark.parametrize("order", [">", "<"])
def test_png_uint16_of_either_byte_order_writes_the_same_file(tmp_path, order):
    a = _rng(3).integers(0, 65536, size=(5, 7), dtype=np.uint16)  # grey: Pillow reads 16 bits
    swapped = a.astype(a.dtype.newbyteorder(order))
    out = im.write_png(tmp_path / "s.png", swapped)
    np.testing.assert_array_equal(iio.imread(out), a)
    assert out.read_bytes() == im.write_png(tmp_path / "n.png", a).read_bytes()


def _decode_png(raw: bytes) -> np.ndarray:
    """Minimal decoder for the PNGs write_png produces (8 or 16 bit, filters None and Up)."""
    assert raw[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, header = 8, b"", None
    while pos < len(raw):
        (n,) = struct.unpack(">I", raw[pos : pos + 4])
        kind, data = raw[pos + 4 : pos + 8], raw[pos + 8 : pos + 8 + n]
        (crc,) = struct.unpack(">I", raw[pos + 8 + n : pos + 12 + n])
        assert crc == zlib.crc32(kind + data) & 0xFFFFFFFF
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", data)
        elif kind == b"IDAT":
            idat += data
        pos += 12 + n
    w, h, depth, colour_type = header[:4]
    assert depth in (8, 16)
    c, size = {0: 1, 2: 3, 6: 4}[colour_type], depth // 8
    rows = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(h, 1 + w * c * size)
    assert set(rows[:, 0].tolist()) <= {0, 2}
    out = np.zeros((h, w * c * size), np.uint8)
    above = np.zeros(w * c * size, np.int64)
    for y in range(h):  # PNG spec 9.2: Up(x) + Prior(x) mod 256 restores the byte
        row = rows[y, 1:].astype(np.int64)
        out[y] = (row + above) % 256 if rows[y, 0] == 2 else row
        above = out[y].astype(np.int64)
    if depth == 8:
        return out.reshape((h, w, c) if c > 1 else (h, w))
    return out.view(">u2").reshape((h, w, c) if c > 1 else (h, w)).astype(np.uint16)


@pytest.mark.parametrize("block", [1, 7, 1 << 20])
def test_depth_to_grey_and_encoding_by_blocks_equal_the_formula(monkeypatch, block):
    # the block size only bounds the scratch memory: any block gives the same pixels
    monkeypatch.setattr(im, "_ENCODE_BLOCK", block)
    rng = np.random.default_rng(5)
    depth = rng.uniform(0.2, 0.9, (13, 11)).astype(np.float32)
    depth[2, 3], depth[5, :4], depth[12, 10] = np.nan, 1.0, np.inf
    grey = im.depth_to_grey(depth)
    d = depth.astype(np.float64)
    valid = np.isfinite(d) & (d != 1.0)
    lo, hi = d[valid].min(), d[valid].max()
    expected = np.where(valid, 1.0 - np.clip((d - lo) / (hi - lo), 0.0, 1.0), 0.0)
    assert grey.dtype == np.float32 and grey.shape == (13, 11, 3)
    assert (grey[valid] == expected[valid][:, None].astype(np.float32)).all()
    assert (grey[~valid] == np.float32(im.BACKGROUND)).all()
    x = np.concatenate([grey.reshape(-1), [np.nan, -0.5, 2.0, 0.5 / 255]]).reshape(-1, 1)
    want = np.floor(np.clip(np.nan_to_num(x.astype(np.float64), nan=0.0), 0, 1) * 255 + 0.5)
    assert (im._encode_float(x) == want.astype(np.uint8)).all()


@pytest.mark.parametrize(("channels", "shape"), [(3, (4, 5)), (4, (7, 13)), (3, (1, 1))])
def test_png_uint16_colour_written_as_is(tmp_path, channels, shape):
    a = _rng(2).integers(0, 65536, size=(*shape, channels), dtype=np.uint16)
    a[0, 0] = 65535
    a[-1, -1] = 0  # wrap-around of the Up filter in both directions
    path = im.write_png(tmp_path / "c16.png", a)
    np.testing.assert_array_equal(_decode_png(path.read_bytes()), a)
    # Pillow recognises it as a valid PNG of the right size (it reads it back as 8 bit).
    assert iio.imread(path).shape == a.shape


@pytest.mark.parametrize(("shape", "dtype"), [((5, 7), np.uint8), ((9, 4, 3), np.uint8),
                                           ((3, 11, 4), np.uint8), ((1, 1, 3), np.uint8),
                                           ((6, 13), np.uint16)])  # fmt: skip
def test_png_decodes_to_the_same_pixels_independently(tmp_path, shape, dtype):
    # the own encoder's files read back the same by a decoder written from the PNG spec and
    # by Pillow (imageio): random bytes, so every Up difference wraps around somewhere
    a = _rng(4).integers(0, np.iinfo(dtype).max + 1, size=shape, dtype=dtype)
    a.flat[0], a.flat[-1] = np.iinfo(dtype).max, 0
    path = im.write_png(tmp_path / "p.png", a)
    np.testing.assert_array_equal(_decode_png(path.read_bytes()), a)
    if dtype == np.uint8 or a.ndim == 2:
        np.testing.assert_array_equal(iio.imread(path), a)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_encode_float_at_the_halves_is_the_float64_rule(dtype):
    # the float32 neighbours of every (n + 0.5) / 255 are where a float32 product x * 255
    # would round across the half: the encoding must follow the exact (float64) value
    halves = ((np.arange(256) + 0.5) / 255).astype(dtype)
    x = np.concatenate([np.nextafter(halves, dtype(-1)), halves, np.nextafter(halves, dtype(2)),
                        _rng(6).random(1000).astype(dtype)]).reshape(13, -1)  # fmt: skip
    want = np.floor(np.clip(x.astype(np.float64), 0, 1) * 255 + 0.5).astype(np.uint8)
    np.testing.assert_array_equal(im._encode_float(x), want)


def test_png_float_encoding_round_half_up(tmp_path):
    x = np.array([[0.0, 1.0, 0.5, -0.2, 1.7, np.nan, np.inf, -np.inf, 0.25, 0.75]])
    b = iio.imread(im.write_png(tmp_path / "f.png", x))
    np.testing.assert_array_equal(b[0], [0, 255, 128, 0, 255, 0, 255, 0, 64, 191])
    # Exact halves n + 0.5: round half *up* gives n + 1 (half-to-even would give n for even n).
    n = np.arange(255)
    x = (n + 0.5) / 255.0
    exact = x * 255.0 == n + 0.5
    assert exact.sum() > 100  # most halves are exact in float64
    b = iio.imread(im.write_png(tmp_path / "h.png", x[None, :]))[0]
    np.testing.assert_array_equal(b[exact], n[exact] + 1)
    # float32 input, and the rule at random values
    v = _rng(3).random((8, 8, 3)).astype(np.float32)
    b = iio.imread(im.write_png(tmp_path / "r.png", v))
    np.testing.assert_array_equal(b, np.floor(v.astype(np.float64) * 255 + 0.5).astype(np.uint8))


def test_png_overwrites_existing_file_completely(tmp_path):
    path = tmp_path / "x.png"
    im.write_png(path, np.zeros((40, 40, 3), np.uint8))
    im.write_png(str(path), np.full((2, 3), 7, np.uint8))  # str path works too
    np.testing.assert_array_equal(iio.imread(path), np.full((2, 3), 7, np.uint8))
    assert os.listdir(tmp_path) == ["x.png"]


def test_png_permissions_like_a_normal_file(tmp_path):
    ref = tmp_path / "ref.bin"
    ref.write_bytes(b"")
    path = im.write_png(tmp_path / "p.png", np.zeros((2, 2), np.uint8))
    assert (path.stat().st_mode & 0o777) == (ref.stat().st_mode & 0o777)


def _partial_write(uri, image):
    with open(uri, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\npartial")
    raise OSError("disk full (simulated)")


@pytest.mark.parametrize("existing", [False, True])
def test_png_failure_mid_write_leaves_nothing(tmp_path, monkeypatch, existing):
    path = tmp_path / "out.png"
    if existing:
        path.write_bytes(b"old contents")
    monkeypatch.setattr(im, "_write_png_file", _partial_write)
    with pytest.raises(OSError, match="disk full"):
        im.write_png(path, np.zeros((3, 3, 3), np.float32))
    if existing:
        assert path.read_bytes() == b"old contents"
        assert os.listdir(tmp_path) == ["out.png"]
    else:
        assert os.listdir(tmp_path) == []


def test_png_interrupt_in_the_encoder_leaves_nothing(tmp_path, monkeypatch):
    def boom(data):
        raise KeyboardInterrupt

    monkeypatch.setattr(im, "_png_bytes", boom)
    with pytest.raises(KeyboardInterrupt):
        im.write_png(tmp_path / "a.png", np.zeros((2, 2, 3), np.uint16))
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize(
    "image",
    [
        np.zeros((4, 4, 2), np.uint8),
        np.zeros((4, 4, 5), np.uint8),
        np.zeros(16, np.uint8),
        np.zeros((2, 4, 4, 3), np.uint8),
        np.zeros((0, 4), np.uint8),
        np.zeros((4, 4), np.int32),
        np.zeros((4, 4), np.bool_),
        np.zeros((4, 4), np.complex64),
        np.zeros((4, 4), object),
    ],
)
def test_png_bad_shape_or_dtype_raises(tmp_path, image):
    with pytest.raises(ValueError, match="image"):
        im.write_png(tmp_path / "bad.png", image)
    assert os.listdir(tmp_path) == []


def test_png_needs_png_suffix(tmp_path):
    with pytest.raises(ValueError, match=r"path.*\.png"):
        im.write_png(tmp_path / "a.jpg", np.zeros((2, 2), np.uint8))


def test_png_missing_folder(tmp_path):
    missing = tmp_path / "no" / "such"
    with pytest.raises(FileNotFoundError, match="mkdir=True") as e:
        im.write_png(missing / "a.png", np.zeros((2, 2), np.uint8))
    assert str(missing) in str(e.value)
    assert not missing.exists()
    path = im.write_png(missing / "a.png", np.zeros((2, 2), np.uint8), mkdir=True)
    assert path.is_file()


# --------------------------------------------------------------------------------------------
# sRGB


def test_srgb_known_values():
    assert float(im.linear_to_srgb(0.0)) == 0.0
    assert float(im.linear_to_srgb(1.0)) == pytest.approx(1.0, abs=1e-7)
    assert float(im.linear_to_srgb(0.5)) == pytest.approx(0.7353569830524495, abs=1e-7)
    assert float(im.srgb_to_linear(0.7353569830524495)) == pytest.approx(0.5, abs=1e-7)
    assert float(im.srgb_to_linear(1.0)) == pytest.approx(1.0, abs=1e-7)
    assert float(im.linear_to_srgb(0.001)) == pytest.approx(0.01292, abs=1e-8)  # linear part
    assert float(im.srgb_to_linear(0.02)) == pytest.approx(0.02 / 12.92, abs=1e-9)


def test_srgb_matches_iec_61966_2_1_formula():
    x = np.concatenate([np.linspace(0.0, 0.01, 2001), np.linspace(0.01, 1.0, 2001)])
    ref = np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)
    np.testing.assert_allclose(im.linear_to_srgb(x), ref, rtol=2e-7, atol=1e-9)

    ref_back = np.where(ref <= 0.04045, ref / 12.92, ((ref + 0.055) / 1.055) ** 2.4)
    np.testing.assert_allclose(im.srgb_to_linear(ref), ref_back, rtol=2e-7, atol=1e-9)


def test_srgb_a_block_at_a_time_equals_the_formula_on_the_whole_array():
    # 3 x 331 x 397 values span several blocks, with a partial last one; float64 like the formula
    x = np.random.default_rng(3).uniform(-0.1, 1.2, (331, 397, 3)).astype(np.float32)
    v = x.astype(np.float64)
    ref = np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.maximum(v, 0.0031308) ** (1 / 2.4) - 0.055)
    out = im.linear_to_srgb(x)
    assert out.dtype == np.float32 and out.shape == x.shape
    assert np.array_equal(out, ref.astype(np.float32))


def test_srgb_threshold_continuity():
    t = 0.0031308
    below, above = np.nextafter(t, 0.0), np.nextafter(t, 1.0)
    enc = im.linear_to_srgb(np.array([below, t, above]))
    assert np.ptp(enc) < 1e-6
    assert enc[1] == pytest.approx(0.04045, abs=1e-6)
    t2 = 0.04045
    dec = im.srgb_to_linear(np.array([np.nextafter(t2, 0.0), t2, np.nextafter(t2, 1.0)]))
    assert np.ptp(dec) < 1e-6
    assert dec[1] == pytest.approx(t, abs=1e-6)


def test_srgb_round_trip_dtype_monotone():
    x = np.linspace(0.0, 1.0, 1001, dtype=np.float32)
    enc = im.linear_to_srgb(x)
    assert enc.dtype == np.float32 and im.linear_to_srgb(x.astype(np.float64)).dtype == np.float32
    assert np.all(np.diff(enc) > 0)
    back = im.srgb_to_linear(enc)
    assert back.dtype == np.float32
    np.testing.assert_allclose(back, x, atol=2e-6)
    nan = im.linear_to_srgb(np.array([np.nan, -0.1], np.float32))
    assert np.isnan(nan[0]) and nan[1] == pytest.approx(-1.292, rel=1e-6)


# --------------------------------------------------------------------------------------------
# depth, normals, albedo


def test_depth_to_grey_near_is_white_far_black_empty_background():
    d = np.array([[0.2, 0.5, 0.8], [1.0, np.nan, 0.35]], np.float32)
    g = im.depth_to_grey(d)
    assert g.shape == (2, 3, 3) and g.dtype == np.float32
    np.testing.assert_allclose(g[0, 0], 1.0)  # nearest
    np.testing.assert_allclose(g[0, 2], 0.0, atol=1e-7)  # farthest
    assert g[0, 0, 0] > g[1, 2, 0] > g[0, 1, 0] > g[0, 2, 0]
    for px in (g[1, 0], g[1, 1]):  # cleared and NaN pixels
        np.testing.assert_allclose(px, im.BACKGROUND, atol=1e-7)
        assert not (px[0] == px[1] == px[2])  # background is never a grey


def test_depth_to_grey_constant_and_all_empty_are_finite():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        g = im.depth_to_grey(np.full((4, 4), 0.7, np.float32))
        assert np.all(np.isfinite(g))
        np.testing.assert_allclose(g, 0.5)
        e = im.depth_to_grey(np.ones((3, 3), np.float32))
        np.testing.assert_allclose(e, np.broadcast_to(im.BACKGROUND, (3, 3, 3)), atol=1e-7)


def test_depth_to_grey_given_range_and_view_depth():
    d = np.array([[1.0, 2.0, 3.0, 10.0, np.inf]])
    g = im.depth_to_grey(d, empty=None, lo=2.0, hi=4.0)[0, :, 0]
    np.testing.assert_allclose(g[:4], [1.0, 1.0, 0.5, 0.0])  # clipped outside [lo, hi]
    np.testing.assert_allclose(im.depth_to_grey(d, empty=None)[0, 4], im.BACKGROUND, atol=1e-7)
    with pytest.raises(ValueError, match="lo <= hi"):
        im.depth_to_grey(d, lo=3.0, hi=2.0)


def test_normals_to_rgb():
    n = np.array([[[0, 0, 1], [1, 0, 0], [0, -1, 0], [np.nan, np.nan, np.nan]]], np.float32)
    rgb = im.normals_to_rgb(n)
    assert rgb.dtype == np.float32 and rgb.shape == (1, 4, 3)
    np.testing.assert_allclose(rgb[0, :3], [[0.5, 0.5, 1.0], [1.0, 0.5, 0.5], [0.5, 0.0, 0.5]])
    np.testing.assert_array_equal(rgb[0, 3], [0, 0, 0])
    with pytest.raises(ValueError, match="normal"):
        im.normals_to_rgb(np.zeros((4, 4)))


def test_albedo_to_rgb():
    a = np.array([[[0.5, 0.0, 1.0], [np.nan, 0.2, 0.2]]], np.float32)
    rgb = im.albedo_to_rgb(a)
    np.testing.assert_allclose(rgb[0, 0], [0.7353569830524495, 0.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(rgb[0, 1], im.BACKGROUND, atol=1e-7)
    assert rgb.dtype == np.float32


# --------------------------------------------------------------------------------------------
# ids, colour maps, counts


def test_ids_to_rgb_deterministic_distinct_background():
    ids = np.arange(-1, 10000, dtype=np.int32)
    a = im.ids_to_rgb(ids)
    assert a.dtype == np.float32 and a.shape == (10001, 3)
    np.testing.assert_array_equal(a, im.ids_to_rgb(ids))
    np.testing.assert_array_equal(a, im.ids_to_rgb(ids.astype(np.int64)))
    np.testing.assert_allclose(a[0], im.BACKGROUND, atol=1e-7)
    colours = a[1:]
    assert colours.min() >= 0.0 and colours.max() <= 1.0
    neighbours = np.linalg.norm(np.diff(colours, axis=0), axis=1)
    assert neighbours.min() > 0.3, neighbours.min()
    # every id colour is far from the background
    assert np.linalg.norm(colours - np.asarray(im.BACKGROUND), axis=1).min() > 0.4
    # mostly distinct overall
    assert len(np.unique(np.round(colours, 3), axis=0)) > 9990
    # ids as a 2-D buffer, large ids work
    assert im.ids_to_rgb(np.array([[2**40, -1]])).shape == (1, 2, 3)


def test_ids_to_rgb_rejects_floats():
    with pytest.raises(ValueError, match="ids"):
        im.ids_to_rgb(np.zeros((2, 2), np.float32))


def test_colormap_endpoints_range_nan():
    v = np.array([[0.0, 0.5, 1.0, np.nan]])
    rgb = im.colormap(v)
    assert rgb.dtype == np.float32 and rgb.shape == (1, 4, 3)
    # viridis' published ends (van der Walt and Smith): #440154 and #fde725
    np.testing.assert_allclose(rgb[0, 0], np.array([0x44, 0x01, 0x54]) / 255, atol=1 / 255)
    np.testing.assert_allclose(rgb[0, 2], np.array([0xFD, 0xE7, 0x25]) / 255, atol=1 / 255)
    np.testing.assert_allclose(rgb[0, 3], 0.5)
    # given range clips; constant data maps to the middle; inf goes to the ends
    h = im.colormap(np.array([-5.0, 0.0, 5.0, np.inf, -np.inf]), "heat", lo=0.0, hi=1.0)
    np.testing.assert_array_equal(h[[0, 1, 4]], np.broadcast_to(h[1], (3, 3)))
    np.testing.assert_array_equal(h[[2, 3]], np.broadcast_to(h[2], (2, 3)))
    assert h[1].max() < 0.02 and h[2].min() > 0.6  # heat = inferno: near black .. pale yellow
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c = im.colormap(np.full(3, 2.0), "coolwarm")
        # Moreland's diverging map: a light neutral grey (221, 221, 221) at the centre
        np.testing.assert_allclose(c, np.full((3, 3), 0xDD / 255), atol=2 / 255)
        assert np.all(im.colormap(np.full(2, np.nan)) == 0.5)
    with pytest.raises(ValueError, match="name"):
        im.colormap(v, "jet")


@pytest.mark.parametrize("name", ["viridis", "cividis", "inferno", "magma", "plasma", "heat"])
def test_sequential_colormaps_get_lighter(name):
    rgb = im.colormap(np.linspace(0, 1, 256), name).astype(np.float64)
    luma = im.srgb_to_linear(rgb).astype(np.float64) @ np.array([0.2126, 0.7152, 0.0722])
    assert np.all(np.diff(luma) > -1e-4)
    assert luma[-1] - luma[0] > 0.5
    assert set(im.colormaps()) >= {"viridis", "cividis", "inferno", "magma", "heat", "coolwarm"}


def test_colormap_is_matplotlibs_table():
    import matplotlib

    t = _rng(4).random((7, 5))
    for name, table in im.COLORMAPS.items():
        expected = matplotlib.colormaps[table](t)[..., :3]
        np.testing.assert_allclose(im.colormap(t, name, 0.0, 1.0), expected, atol=1e-6)


def test_count_to_rgb():
    c = im.count_to_rgb(np.array([[0, 1, 2, 3, 4, 9]]))
    assert c.dtype == np.float32 and c.shape == (1, 6, 3)
    np.testing.assert_array_equal(c[0, 0], [0, 0, 0])
    assert c[0, 1, 0] == c[0, 1, 1] == c[0, 1, 2] > 0.5  # grey
    assert c[0, 2, 0] > 0.9 and c[0, 2, 1] < 0.3  # red
    np.testing.assert_array_equal(c[0, 4], c[0, 5])  # 4+ all yellow
    assert c[0, 5, 0] > 0.9 and c[0, 5, 1] > 0.9
    with pytest.raises(ValueError, match=">= 0"):
        im.count_to_rgb(np.array([-1, 0]))
    with pytest.raises(ValueError, match="counts"):
        im.count_to_rgb(np.array([0.0, 1.0]))


# --------------------------------------------------------------------------------------------
# labels, contact sheets, upscaling


def test_label_above_keeps_image_and_draws_white_on_black():
    img = np.full((30, 120, 3), 0.5, np.float32)
    out = im.label(img, "Hello, shadows")
    assert out.dtype == np.float32 and out.shape[1] == 120 and out.shape[0] > 30
    bar = out[: out.shape[0] - 30]
    np.testing.assert_array_equal(out[-30:], img)
    assert bar.max() > 0.9 and np.median(bar) == 0.0  # white text on a black bar
    assert np.all(bar[..., 0] == bar[..., 2])  # text is grey-scale (white)


def test_label_widens_narrow_images_and_on_keeps_shape():
    tiny = np.ones((4, 4), np.float32)
    out = im.label(tiny, "a label much wider than four pixels")
    assert out.shape[1] > 100
    rows = out[-4:]
    cols = np.flatnonzero(rows[..., 0].max(axis=0) > 0)
    assert len(cols) == 4 and abs((cols[0] + cols[-1]) / 2 - (out.shape[1] - 1) / 2) <= 1
    img = np.full((40, 60, 3), 0.5, np.float32)
    on = im.label(img, "on top", position="on")
    assert on.shape == img.shape and on[:18].max() > 0.9 and np.all(on[-5:] == 0.5)
    multi = im.label(img, "one\ntwo")
    assert multi.shape[0] > im.label(img, "one").shape[0]
    with pytest.raises(ValueError, match="position"):
        im.label(img, "x", position="below")


def test_contact_sheet_shape_and_tiles():
    rng = _rng(5)
    tiles = [
        rng.random((10, 20, 3)).astype(np.float32),
        rng.random((16, 8)).astype(np.float32),  # grey, different size
        rng.random((5, 5, 3)).astype(np.float32),
    ]
    names = ["first", "second tile", "3"]
    pad = 3
    sheet = im.contact_sheet(tiles, names, columns=2, pad=pad)
    assert sheet.dtype == np.float32 and sheet.ndim == 3 and sheet.shape[2] == 3
    assert sheet.min() >= 0.0 and sheet.max() <= 1.0
    no_labels = im.contact_sheet(tiles, None, columns=2, pad=pad)
    assert no_labels.shape == (2 * 16 + 3 * pad, 2 * 20 + 3 * pad, 3)
    label_h = (sheet.shape[0] - no_labels.shape[0]) // 2
    assert label_h > 8 and sheet.shape[1] >= no_labels.shape[1]
    for sh in (sheet, no_labels):
        for t in tiles:
            rgb = t if t.ndim == 3 else np.repeat(t[..., None], 3, axis=2)
            hits = np.argwhere(np.all(sh == rgb[0, 0], axis=2))
            assert any(
                np.array_equal(sh[y : y + rgb.shape[0], x : x + rgb.shape[1]], rgb) for y, x in hits
            ), "tile not found in the sheet"
    # images are centred in their cells: the 5x5 tile sits in row 1, column 0
    y, x = pad + (16 + pad) + (16 - 5) // 2, pad + (20 - 5) // 2
    np.testing.assert_array_equal(no_labels[y : y + 5, x : x + 5], tiles[2])
    # default columns: ceil(sqrt(n)); labels must match images
    assert im.contact_sheet([tiles[2]] * 5).shape == (2 * 5 + 3 * 4, 3 * 5 + 4 * 4, 3)
    with pytest.raises(ValueError, match="labels"):
        im.contact_sheet(tiles, ["only one"])
    with pytest.raises(ValueError, match="images"):
        im.contact_sheet([])
    with pytest.raises(ValueError, match=r"images\[1\]"):
        im.contact_sheet([tiles[0], np.zeros((2, 2, 5))])


def test_upscale_nearest_and_grid():
    a = np.arange(6, dtype=np.uint8).reshape(2, 3)
    u = im.upscale(a, 4)
    assert u.shape == (8, 12) and u.dtype == np.uint8
    np.testing.assert_array_equal(u[::4, ::4], a)
    np.testing.assert_array_equal(u[4:8, 8:12], np.full((4, 4), 5))
    rgb = np.zeros((2, 2, 3), np.float32)
    g = im.upscale(rgb, 5, grid=True, grid_colour=(1.0, 0.0, 0.0))
    assert g.shape == (10, 10, 3) and g.dtype == np.float32
    line = np.array([1.0, 0.0, 0.0], np.float32)
    for k in (0, 5, 9):
        assert np.all(g[k] == line) and np.all(g[:, k] == line)
    assert np.all(g[1:4, 1:4] == 0.0) and np.all(g[6:9, 6:9] == 0.0)
    g8 = im.upscale(np.zeros((2, 2, 4), np.uint8), 3, grid=True, grid_colour=1.0)
    np.testing.assert_array_equal(g8[0, 0], [255, 255, 255, 255])
    for bad in (0, 2.0, -1):
        with pytest.raises(ValueError, match="factor"):
            im.upscale(a, bad)
    with pytest.raises(ValueError, match="factor >= 3"):
        im.upscale(a, 2, grid=True)
    with pytest.raises(ValueError, match="dtype"):
        im.upscale(np.zeros((2, 2), np.int32), 4, grid=True)


# --------------------------------------------------------------------------------------------
# legend (key strips)


def _codes(rgb) -> set[tuple[int, ...]]:
    a = np.floor(np.asarray(rgb, np.float64) * 255 + 0.5).astype(np.uint8).reshape(-1, 3)
    return {tuple(c) for c in a.tolist()}


def test_legend_holds_its_swatch_and_ramp_colours_exactly():
    swatches = [((0.9, 0.1, 0.2), "red-ish"), ((0.1, 0.12, 0.3), "dark blue"), ((0, 0, 0), "k")]
    ramp = im.colormap(np.linspace(0, 1, 256), "viridis", 0, 1)
    key = im.legend(301, "a caption", ramp=ramp, ticks=[(0, "lo"), (1, "hi")], swatches=swatches)
    assert key.dtype == np.float32 and key.shape[1] == 301
    present = _codes(key)
    for colour, _ in swatches:
        assert _codes(colour) <= present
    assert _codes(ramp[[0, -1]]) <= present
    rows = [len({tuple(c) for c in row.tolist()}) for row in np.round(key * 255)]
    bar = np.round(key[int(np.argmax(rows))] * 255)
    bar = bar[np.any(bar != 0, axis=-1)]
    assert _codes(bar[0] / 255) == _codes(ramp[0]) and _codes(bar[-1] / 255) == _codes(ramp[-1])
    assert (key == 1.0).all(axis=-1).any()  # white text


def test_legend_wraps_long_captions_and_validates():
    short = im.legend(200, "one line")
    long = im.legend(200, "many words that cannot fit on one line of two hundred pixels " * 3)
    assert long.shape[0] > short.shape[0] and long.shape[1] == 200
    many = [((k / 20, 0.5, 0.5), f"swatch {k}") for k in range(20)]
    assert im.legend(200, "x", swatches=many).shape[0] > im.legend(200, "x").shape[0] + 60
    for bad in (10, 2.5, True):
        with pytest.raises(ValueError, match="width"):
            im.legend(bad, "x")
    with pytest.raises(ValueError, match="ramp"):
        im.legend(100, "x", ramp=np.zeros((1, 3)))
    with pytest.raises(ValueError, match=r"swatches\[0\]"):
        im.legend(100, "x", swatches=[((1, 2), "bad")])
    with pytest.raises(ValueError, match="caption"):
        im.legend(100, None)


def test_tick_labels_never_overlap_and_keep_both_ends():
    font = im._font(12)
    ticks = [(t, f"{t:.2f} m") for t in np.linspace(0, 1, 11)]
    for width in (60, 120, 400):
        placed = im._place_ticks(ticks, 5, width - 10, width, 5, font)
        texts = [text for _, _, text in placed]
        assert texts[0] == "0.00 m"
        assert (texts[-1] == "1.00 m") == (width >= 2 * font.getlength("0.00 m") + 15)
        spans = sorted((left, left + font.getlength(text)) for _, left, text in placed)
        assert all(a_end <= b_start for (_, a_end), (b_start, _) in itertools.pairwise(spans))
        assert all(left >= 0 and left + font.getlength(text) <= width for _, left, text in placed)
    assert len(im._place_ticks(ticks, 5, 990, 1000, 5, font)) == 11
    assert len(im._place_ticks(ticks, 5, 390, 400, 5, font)) < 11


def test_atomic_write_failure_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "out.json"
    target.write_text("old")

    def half_then_fail(tmp):
        tmp.write_text("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        im.atomic_write(target, half_then_fail)
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]
    im.atomic_write(target, lambda tmp: tmp.write_text("new"))
    assert target.read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]


def test_id_colours_depend_on_the_id_alone():
    # a table by id (ids up to the buffer's size) and the sorted distinct ids (sparse large
    # ids) must give each id the same colour: every id of a buffer against the id alone
    a = _rng(7).integers(-1, 5000, size=(37, 41))
    a[0, 0] = 3
    rgb = im.ids_to_rgb(a)
    for i in (0, 1, 1029, 4999, *np.unique(a)[::97].tolist()):
        if i >= 0 and (a == i).any():
            alone = im.ids_to_rgb(np.array([[i]]))[0, 0]  # i > 1028: the sorted path
            assert (rgb[a == i] == alone).all(), i
    assert (rgb[a < 0] == np.float32(im.BACKGROUND)).all()
    assert (im.ids_to_rgb(np.array([[2**40, 3]]))[0, 1] == rgb[0, 0]).all()
