"""softrice.depth_precision against exact arithmetic (Fraction, np.nextafter) and theory."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from softrice import depth_precision as dp

RATIOS = [1e2, 1e3, 1e4, 1e5, 1e6, 1e7]
EPS23 = 2.0**-23


def depths(ratio, count=4001):
    """Log-spaced depths from near (1) to just below far (the last step has no farther
    neighbour, and the first-order theory needs a step on both sides)."""
    return np.geomspace(1.0, ratio, count)[1:-1]


def exact_view_depth(s: Fraction, n: Fraction, f: Fraction, mapping: str) -> Fraction:
    """The inverse of the window-depth maps in rational arithmetic (no rounding at all)."""
    if mapping == "standard":
        return f * n / (f - s * (f - n))
    return f * n / (n + s * (f - n))


def test_window_depth_maps_near_and_far_to_the_ends():
    for mapping, at_near, at_far in (("standard", 0, 1), ("reversed", 1, 0)):
        s = dp.window_depth([0.5, 200.0], 0.5, 200.0, mapping)
        assert s[0] == pytest.approx(at_near, abs=1e-15) and s[1] == pytest.approx(at_far)


def test_window_depth_matches_the_opengl_projection():
    from softrice import transforms

    near, far = 0.1, 500.0
    p = transforms.perspective(60.0, 1.0, near, far)
    d = np.array([0.1, 1.0, 37.0, 499.0])
    clip = p @ np.stack([np.zeros_like(d), np.zeros_like(d), -d, np.ones_like(d)])
    expected = (clip[2] / clip[3] + 1) / 2
    assert dp.window_depth(d, near, far) == pytest.approx(expected, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("fmt", list(dp.FORMATS))
def test_inverse_agrees_with_rational_arithmetic(fmt):
    mapping, storage = dp.FORMATS[fmt]
    n, f = 0.25, 0.25 * 1e6
    d = np.geomspace(n, f, 41)[1:-1]
    q = dp.quantize(dp.window_depth(d, n, f, mapping), storage)
    ours = dp.view_depth(q, n, f, mapping)
    for s, mine in zip(q, ours, strict=True):
        exact = exact_view_depth(Fraction(float(s)), Fraction(n), Fraction(f), mapping)
        # float64 evaluation of a rational of exact inputs: a few ulps
        assert abs(Fraction(float(mine)) - exact) <= 8 * 2.0**-52 * exact


def test_resolution_is_the_gap_to_the_next_representable_value_exactly():
    n, f = 1.0, 1e5
    d = np.array([3.0, 70.0, 4000.0, 9.9e4])
    for fmt in ("float32", "float32-reversed"):
        mapping, _ = dp.FORMATS[fmt]
        s = np.float32(dp.window_depth(d, n, f, mapping))
        toward = np.float32(1.0 if mapping == "standard" else 0.0)
        nb = np.nextafter(s, toward)
        expected = [
            abs(exact_view_depth(Fraction(float(b)), Fraction(n), Fraction(f), mapping)
                - exact_view_depth(Fraction(float(a)), Fraction(n), Fraction(f), mapping))
            for a, b in zip(s, nb, strict=True)
        ]  # fmt: skip
        got = dp.resolution(d, n, f, fmt)
        for g, e in zip(got, expected, strict=True):
            assert float(g) == pytest.approx(float(e), rel=1e-6)  # a difference of float64s


@pytest.mark.parametrize("ratio", RATIOS)
def test_reversed_float32_resolution_is_bounded_by_2_to_the_minus_23(ratio):
    rel = dp.relative_resolution(depths(ratio), 1.0, ratio, "float32-reversed")
    # theory: Δd/d = (spacing(s)/s) (f - d)/f <= 2^-23 to first order; the curvature of
    # 1/s over one step adds a relative 2^-23 at most, hence the factor (1 + 1e-6)
    assert rel.max() <= EPS23 * (1 + 1e-6)
    # and it does not degrade with the ratio: over the first half (in log) of the range,
    # where (f - d)/f ~ 1, it stays above 2^-25 (spacing(s)/s >= 2^-24)
    half = depths(ratio)[: len(depths(ratio)) // 2]
    assert dp.relative_resolution(half, 1.0, ratio, "float32-reversed").min() > 2.0**-25


@pytest.mark.parametrize("fmt", ["float32", "unorm24", "unorm24-reversed"])
@pytest.mark.parametrize("ratio", RATIOS)
def test_standard_and_fixed_point_resolution_grow_as_theory_predicts(fmt, ratio):
    d = depths(ratio)
    rel = dp.relative_resolution(d, 1.0, ratio, fmt)
    theory = dp.theory_relative_resolution(d, 1.0, ratio, fmt)
    # first-order theory Δs (f - n) d / (f n): exact up to the curvature of d(s) over one
    # step, a relative error of about Δd/d itself. Left out: s stored as 0 or 1 exactly
    # (theory 0: no step beyond the end of the range) and steps over 1 % of d (curvature)
    usable = (theory > 0) & (theory < 1e-2)
    assert usable.mean() > 0.5
    assert rel[usable] == pytest.approx(theory[usable], rel=2e-2)
    # 1/d-style loss: Δd/d grows linearly with d (far/near the same as d's range, to 5 %),
    # about 2^-24 d/n where s > 1/2 (float) or everywhere (unorm24)
    far_half = d > 2.0
    slope = np.polyfit(np.log(d[far_half & usable]), np.log(rel[far_half & usable]), 1)[0]
    assert slope == pytest.approx(1.0, abs=0.05)


def test_standard_float32_is_no_better_than_24_bit_fixed_point_beyond_2_near():
    d = np.geomspace(2.5, 1e6, 500)
    f32 = dp.relative_resolution(d, 1.0, 1e6, "float32")
    u24 = dp.relative_resolution(d, 1.0, 1e6, "unorm24")
    # s in [1/2, 1): float32 spacing 2^-24 against 1 / (2^24 - 1), equal to 6e-8 relative;
    # the two grids round d to stored values up to one step apart, and Δd ~ d² changes by
    # about 2 Δd/d over one step: the bound 4 Δd/d + 1e-6
    assert np.all(np.abs(f32 / u24 - 1) <= 4 * u24 + 1e-6)


def test_reconstruction_error_is_at_most_half_the_resolution():
    d = dp.log_uniform_depths(1.0, 1e5, 5000, seed=3)
    for fmt in dp.FORMATS:
        err = dp.reconstruction_error(d, 1.0, 1e5, fmt)
        res = dp.relative_resolution(d, 1.0, 1e5, fmt)
        # round to nearest: within half a step of the stored value (steps on both sides of a
        # power of two differ by 2x, so the bound uses the larger one: the full step)
        assert np.all(err <= res * (1 + 1e-6))


def test_reversed_float32_never_z_fights_at_gap_1e_5():
    for ratio in RATIOS:
        d = dp.log_uniform_depths(1.0, ratio, 50_000, seed=1)
        # resolution <= 2^-23 d = 1.2e-7 d < 1e-5 d: the two depths never share a value
        assert dp.zfight_fraction(d, 1e-5, 1.0, ratio, "float32-reversed") == 0.0


def test_z_fighting_fraction_matches_the_probability_of_a_shared_step():
    d = dp.log_uniform_depths(1.0, 1e4, 100_000, seed=2)
    for fmt in ("float32", "unorm24"):
        measured = dp.zfight_fraction(d, 1e-4, 1.0, 1e4, fmt)
        predicted = dp.expected_zfight_fraction(d, 1e-4, 1.0, 1e4, fmt)
        # a tie has probability max(0, 1 - g d / Δd) for an offset uniform within a step;
        # 100k depths: binomial sd 0.001, 0.005 also covers the first-order Δd
        assert measured == pytest.approx(predicted, abs=0.005)
        assert measured > 0.05  # and the effect is real at this ratio (beyond ~1700 near)


def test_z_fighting_grows_with_the_ratio_for_standard_depth():
    fractions = [
        dp.zfight_fraction(dp.log_uniform_depths(1.0, r, 20_000), 1e-4, 1.0, r, "float32")
        for r in RATIOS
    ]
    assert fractions[0] == 0.0 and np.all(np.diff(fractions) >= 0) and fractions[-1] > 0.3


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="near"):
        dp.window_depth([1.0], 2.0, 1.0)
    with pytest.raises(ValueError, match="fmt"):
        dp.resolution([1.0], 1.0, 2.0, "float16")
    with pytest.raises(ValueError, match="view depths"):
        dp.window_depth([3.0], 1.0, 2.0)
    with pytest.raises(ValueError, match="gap"):
        dp.zfight_mask([1.0], 0.0, 1.0, 2.0, "float32")
