"""Tests of softrice.transforms against the defining properties of each matrix."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from softrice import transforms
from softrice.transforms import BLOCK_ROWS, affine_rows

finite = st.floats(-50.0, 50.0, allow_nan=False)
points = st.tuples(finite, finite, finite).map(np.array)


def apply(m: np.ndarray, p) -> np.ndarray:
    """Homogeneous transform of one point, divided by w."""
    q = m @ np.append(np.asarray(p, dtype=np.float64), 1.0)
    return q[:3] / q[3]


@settings(max_examples=60, deadline=None)
@given(eye=points, target=points)
def test_look_at_puts_eye_at_origin_and_target_on_minus_z(eye, target):
    distance = np.linalg.norm(target - eye)
    forward = (target - eye) / max(distance, 1e-300)
    if distance < 1e-3 or abs(forward[1]) > 0.999:  # degenerate or looking straight up/down
        return
    view = transforms.look_at(eye, target)
    np.testing.assert_allclose(apply(view, eye), 0.0, atol=1e-9)
    np.testing.assert_allclose(apply(view, target), [0.0, 0.0, -distance], atol=1e-9 * distance)
    rotation = view[:3, :3]
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rotation) == pytest.approx(1.0)
    # view-space up (+y) is on the world-up side: the camera is not upside down
    assert rotation[1] @ np.array([0.0, 1.0, 0.0]) > 0.0


def test_look_at_axis_aligned_case():
    # camera at +z looking at the origin: the view is the world translated by -5 in z
    view = transforms.look_at((0, 0, 5), (0, 0, 0), (0, 1, 0))
    expected = np.eye(4)
    expected[2, 3] = -5.0
    np.testing.assert_allclose(view, expected, atol=1e-15)


@pytest.mark.parametrize(
    ("eye", "target", "up", "match"),
    [
        ((0, 0, 0), (0, 0, 0), (0, 1, 0), "target - eye"),
        ((0, 0, 0), (0, 5, 0), (0, 1, 0), "up"),
        ((0, 0, 0), (0, 0, -1), (0, 0, 0), "up"),
        ((np.nan, 0, 0), (0, 0, -1), (0, 1, 0), "eye"),
        ((0, 0), (0, 0, -1), (0, 1, 0), "eye"),
    ],
)
def test_look_at_rejects_bad_input(eye, target, up, match):
    with pytest.raises(ValueError, match=match):
        transforms.look_at(eye, target, up)


@pytest.mark.parametrize(
    ("fov_y", "aspect", "near", "far"), [(60, 16 / 9, 0.1, 100), (90, 1, 1, 2)]
)
def test_perspective_maps_near_far_and_fov_edges(fov_y, aspect, near, far):
    p = transforms.perspective(fov_y, aspect, near, far)
    assert apply(p, (0, 0, -near))[2] == pytest.approx(-1.0)
    assert apply(p, (0, 0, -far))[2] == pytest.approx(1.0)
    t = math.tan(math.radians(fov_y) / 2.0)
    for z in (near, (near + far) / 2, far):
        assert apply(p, (0, z * t, -z))[1] == pytest.approx(1.0)
        assert apply(p, (0, -z * t, -z))[1] == pytest.approx(-1.0)
        assert apply(p, (z * t * aspect, 0, -z))[0] == pytest.approx(1.0)
    # depth increases monotonically with distance
    zs = np.linspace(near, far, 50)
    depths = [apply(p, (0, 0, -z))[2] for z in zs]
    assert np.all(np.diff(depths) > 0)
    # w is the view depth (distance along -z)
    assert (p @ [0.3, 0.2, -7.0, 1.0])[3] == pytest.approx(7.0)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((0, 1, 0.1, 10), "fov_y"),
        ((180, 1, 0.1, 10), "fov_y"),
        ((60, 0, 0.1, 10), "aspect"),
        ((60, 1, 0.0, 10), "near"),
        ((60, 1, 1.0, 1.0), "near"),
        ((60, 1, 0.1, np.inf), "far"),
    ],
)
def test_perspective_rejects_bad_input(args, match):
    with pytest.raises(ValueError, match=match):
        transforms.perspective(*args)


def test_orthographic_maps_box_corners_to_unit_cube():
    left, right, bottom, top, near, far = -2.0, 3.0, -1.0, 4.0, 0.5, 20.0
    p = transforms.orthographic(left, right, bottom, top, near, far)
    for x, ex in ((left, -1), (right, 1)):
        for y, ey in ((bottom, -1), (top, 1)):
            for z, ez in ((-near, -1), (-far, 1)):
                np.testing.assert_allclose(apply(p, (x, y, z)), [ex, ey, ez], atol=1e-12)
    assert (p @ [1.0, 2.0, -3.0, 1.0])[3] == 1.0  # affine: w stays 1


def test_orthographic_rejects_empty_box():
    with pytest.raises(ValueError, match="right > left"):
        transforms.orthographic(1, 1, 0, 1, 0.1, 1)


def test_frustum_corners_of_a_perspective_camera():
    eye, near, far, fov_y, aspect = np.array([1.0, 2.0, 3.0]), 0.5, 40.0, 50.0, 1.5
    view = transforms.look_at(eye, eye + (0, 0, -1))  # looks down world -z
    corners = transforms.frustum_corners(transforms.perspective(fov_y, aspect, near, far) @ view)
    t = math.tan(math.radians(fov_y) / 2.0)
    for d, base in ((near, 0), (far, 4)):
        h, w = d * t, d * t * aspect
        expected = eye + np.array([[-w, -h, -d], [w, -h, -d], [w, h, -d], [-w, h, -d]])
        np.testing.assert_allclose(corners[base : base + 4], expected, rtol=1e-9, atol=1e-9)


def test_frustum_corners_invert_the_matrix():
    vp = transforms.perspective(70, 2.0, 0.1, 10) @ transforms.look_at((3, 1, 2), (0, 0, 0))
    corners = transforms.frustum_corners(vp)
    ndc = np.array([apply(vp, c) for c in corners])
    expected = [[x, y, z] for z in (-1, 1) for x, y in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    np.testing.assert_allclose(ndc, expected, atol=1e-9)


def test_to_clip_matches_matrix_product():
    rng = np.random.default_rng(1)
    p, m = rng.normal(size=(7, 3)), rng.normal(size=(4, 4))
    expected = (m @ np.c_[p, np.ones(7)].T).T
    np.testing.assert_allclose(transforms.to_clip(p, m), expected, rtol=1e-12)
    with pytest.raises(ValueError, match="positions"):
        transforms.to_clip(p[:, :2], m)


@pytest.mark.parametrize(
    "n",
    [0, 1, 2, 7, BLOCK_ROWS - 1, BLOCK_ROWS, BLOCK_ROWS + 1, BLOCK_ROWS + 2, 3 * BLOCK_ROWS + 5],
)
@pytest.mark.parametrize("rows", [3, 4])
def test_affine_rows_gives_the_bits_of_the_one_product(n, rows):
    rng = np.random.default_rng(n + rows)
    points = rng.normal(size=(n, 3)) * 30.0
    points[::97, 1] = np.nan  # empty G-buffer pixels stay NaN in their rows
    m = rng.normal(size=(4, 4))
    got = affine_rows(points, m[:rows, :3], m[:rows, 3])
    assert got.shape == (n, rows)
    assert np.array_equal(got, points @ m[:rows, :3].T + m[:rows, 3], equal_nan=True)
    for i in range(0, n, max(1, n // 5)):  # against exact rational arithmetic
        if np.isnan(points[i]).any():
            continue
        exact = [sum(Fraction(m[r, k]) * Fraction(points[i, k]) for k in range(3))
                 + Fraction(m[r, 3]) for r in range(rows)]  # fmt: skip
        assert np.allclose(got[i], [float(e) for e in exact], rtol=1e-13, atol=1e-12)
