"""The depth-aware blur (softrice.obscurance.bilateral): a float64 NumPy brute force of its
formula at an odd size with empty pixels, a depth step that stays sharp where a plain blur
would not, lower variance on a flat noisy wall, constants kept, the pipeline option and input
checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

import softrice as sr
from softrice.obscurance.bilateral import bilateral_blur


def brute_force(o, d, sigma, tau):
    """The module docstring's sum, pixel by pixel in float64 over the whole image (weights
    beyond the 3 sigma window are cut, as in the kernel)."""
    h, w = d.shape
    reach = math.ceil(3 * sigma)
    out = np.full((h, w), np.nan)
    for i in range(h):
        for j in range(w):
            if np.isnan(d[i, j]) or np.isnan(o[i, j]):
                continue
            num = den = 0.0
            for y in range(h):
                for x in range(w):
                    if abs(y - i) > reach or abs(x - j) > reach:
                        continue
                    if np.isnan(d[y, x]) or np.isnan(o[y, x]):
                        continue
                    wt = math.exp(-((y - i) ** 2 + (x - j) ** 2) / (2 * sigma**2)) * math.exp(
                        -((d[y, x] - d[i, j]) ** 2) / (2 * (tau * d[i, j]) ** 2)
                    )
                    num += wt * o[y, x]
                    den += wt
            out[i, j] = num / den
    return out


def test_equals_a_brute_force_at_an_odd_size_with_empty_pixels():
    rng = np.random.default_rng(7)
    h, w = 13, 17
    d = rng.uniform(2.0, 2.2, (h, w))
    o = rng.uniform(0.0, 1.0, (h, w))
    d[rng.random((h, w)) < 0.1] = np.nan
    o[3, 4] = np.nan  # a NaN value on a covered pixel is skipped like an empty one
    for sigma, tau in ((1.0, 0.02), (1.7, 0.05)):
        got = bilateral_blur(o, d, sigma, tau)
        np.testing.assert_allclose(got, brute_force(o, d, sigma, tau), rtol=0, atol=1e-6)
        assert np.all(np.isnan(got) == (np.isnan(d) | np.isnan(o)))


def test_a_depth_step_is_kept_and_a_plain_blur_would_smear_it():
    rng = np.random.default_rng(1)
    h, w = 21, 31
    d = np.full((h, w), 2.0)
    d[:, 15:] = 2.4  # a step of 20 % of the depth: 10 tolerances of 2 %
    o = np.where(d < 2.2, 0.2, 0.8) + rng.normal(0.0, 0.05, (h, w))
    kept = bilateral_blur(o, d, 2.0, 0.02)
    smeared = bilateral_blur(o, d, 2.0, 1e3)  # a depth tolerance nothing exceeds: a Gaussian
    # next to the step each side keeps its own level: weights across it are exp(-50)
    assert abs(float(np.mean(kept[:, 14])) - 0.2) <= 0.02
    assert abs(float(np.mean(kept[:, 15])) - 0.8) <= 0.02
    assert float(np.mean(smeared[:, 14])) >= 0.35  # the test can fail: a plain blur mixes


def test_flat_noisy_wall_loses_variance_and_a_constant_stays():
    rng = np.random.default_rng(3)
    d = np.full((45, 61), 3.0)
    o = 0.4 + rng.normal(0.0, 0.1, d.shape)
    out = bilateral_blur(o, d, 2.0, 0.02)
    inner = (slice(6, -6), slice(6, -6))
    # iid noise under a normalised Gaussian of sigma 2 px: variance x 1 / (4 pi sigma^2) = 1/50
    assert float(np.var(out[inner])) <= float(np.var(o[inner])) / 25
    assert abs(float(np.mean(out[inner])) - 0.4) <= 0.01
    const = bilateral_blur(np.full(d.shape, 0.3), d, 2.5, 0.02)
    np.testing.assert_allclose(const, 0.3, rtol=1e-6)
    np.testing.assert_array_equal(bilateral_blur(o, d, 0.0), o.astype(np.float32))


def test_render_blurs_line_sampling_only_when_asked():
    scene = sr.builtin_scene("box-on-plane")
    kw = {"shadow_filter": None, "obscurance": "ls", "obscurance_samples": 8,
          "obscurance_remap": "sphere"}  # fmt: skip
    raw = sr.render(scene, 39, 23, **kw)
    blurred = sr.render(scene, 39, 23, **kw, obscurance_blur=1.5, obscurance_blur_depth=0.03)
    expected = bilateral_blur(raw.obscurance, raw.gbuffer.view_depth, 1.5, 0.03)
    np.testing.assert_array_equal(blurred.obscurance, expected)
    assert blurred.settings["obscurance_blur"] == 1.5
    assert not np.array_equal(blurred.obscurance, raw.obscurance)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"sigma": -1.0}, "sigma must be a number"),
        ({"sigma": 40.0}, "sigma must be a number"),
        ({"depth_tolerance": 0.0}, "depth_tolerance must be a positive"),
        ({"obscurance": np.zeros((3, 4))}, "obscurance must have view_depth's shape"),
        ({"view_depth": -np.ones((4, 5))}, "view_depth must be positive"),
    ],
)
def test_rejects_bad_input(kwargs, match):
    args = {"obscurance": np.zeros((4, 5)), "view_depth": np.ones((4, 5)), "sigma": 1.0} | kwargs
    with pytest.raises(ValueError, match=match):
        bilateral_blur(**args)
