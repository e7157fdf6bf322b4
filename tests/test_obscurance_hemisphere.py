"""The hemisphere remap (softrice.obscurance.hemisphere) and render's obscurance_remap option:
the remap against the half-ball shares of a depth step derived by hand (a concave crease gets
the cap, a convex edge nothing), open ground 0 in a rendered frame, the option reaching
frame.obscurance and the image, and input checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

import softrice as sr
from softrice.obscurance.hemisphere import apply_remap, hemisphere_remap
from softrice.reference import exhaustive_obscurance

FOV = 90.0


def cap(t):
    """Volume share of a ball beyond a plane at t radii from its centre (0 <= t <= 1)."""
    return (1 - t) ** 2 * (2 + t) / 4


def test_remap_of_a_depth_step_is_the_half_ball_share():
    # a near wall at 1 m (left) and a far wall 1.5 m behind it (right), R = 0.5: on the far
    # wall next to the step the near wall's solid fills the cap beyond the step's plane in
    # the half ball toward the camera: share cap(t) of that half ball; on the near wall the
    # half ball toward the camera is empty (a convex edge), whatever the sphere sees behind.
    h, w, big_r = 41, 60, 0.5
    d = np.full((h, w), 1.0)
    d[:, 30:] = 2.5
    o = hemisphere_remap(exhaustive_obscurance(d, big_r, FOV, steps_per_radius=200))
    focal = 0.5 * h / math.tan(math.radians(FOV) / 2)
    i = 20
    for j in range(18, 36):
        t = min(abs(30 - (j + 0.5)) / (big_r * focal / d[i, j]), 1.0)
        expected = cap(t) if j >= 30 else 0.0
        # the reference's quadrature error (<= 3.8e-3, tests/test_obscurance_ls.py) doubled
        assert abs(o[i, j] - expected) <= 8e-3, (j, o[i, j], expected)


def test_remap_values_nan_and_dtype():
    o = hemisphere_remap(np.array([[0.0, 0.25, 0.5], [0.6, 1.0, np.nan]]))
    assert o.dtype == np.float32
    np.testing.assert_allclose(o[0], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(o[1, :2], [0.2, 1.0], rtol=1e-6)
    assert np.isnan(o[1, 2])
    np.testing.assert_array_equal(apply_remap(np.array([0.3, 0.7]), "sphere"),
                                  np.float32([0.3, 0.7]))  # fmt: skip


def test_open_ground_is_open_in_a_rendered_frame():
    scene = sr.builtin_scene("plane")
    sphere = sr.render(scene, 41, 23, shadow_filter=None, obscurance="as",
                       obscurance_remap="sphere")  # fmt: skip
    half = sr.render(scene, 41, 23, shadow_filter=None, obscurance="as")  # the default
    assert half.settings["obscurance_remap"] == "hemisphere"
    covered = sphere.gbuffer.mask
    assert abs(float(np.median(sphere.obscurance[covered])) - 0.5) <= 0.02
    assert float(np.median(half.obscurance[covered])) <= 0.02
    expected = np.clip(2.0 * sphere.obscurance.astype(np.float64) - 1.0, 0.0, 1.0)
    np.testing.assert_allclose(half.obscurance, expected, atol=1e-7)
    # the ambient term: albedo * ambient * (1 - O), the sun off (render's shadows off keep the
    # sun: compare the difference of the two images, the sun's part cancels)
    diff = (half.image - sphere.image)[covered].astype(np.float64)
    albedo = half.gbuffer.albedo[covered].astype(np.float64)
    o_s, o_h = sphere.obscurance[covered, None], half.obscurance[covered, None]
    sky = half.settings["ambient"]
    np.testing.assert_allclose(diff, albedo * sky * (o_s - o_h), atol=2e-6)


@pytest.mark.parametrize("technique", ["ls", "mbvo"])
def test_every_technique_is_remapped(technique):
    scene = sr.builtin_scene("box-on-plane")
    kw = {"shadow_filter": None, "obscurance": technique}
    a = sr.render(scene, 37, 21, **kw, obscurance_remap="sphere")
    b = sr.render(scene, 37, 21, **kw, obscurance_remap="hemisphere")
    expected = np.clip(2.0 * a.obscurance.astype(np.float64) - 1.0, 0.0, 1.0)
    np.testing.assert_allclose(b.obscurance, expected, atol=1e-7)
    assert np.isnan(b.obscurance).sum() == (~b.gbuffer.mask).sum()


def test_rejects_bad_input():
    with pytest.raises(ValueError, match="obscurance_remap must be one of"):
        sr.render(sr.builtin_scene("plane"), 8, 8, obscurance="as", obscurance_remap="half")
    with pytest.raises(ValueError, match="obscurance_remap must be"):
        apply_remap(np.zeros(2), "hemi")
    with pytest.raises(ValueError, match="obscurance must be an array of numbers"):
        hemisphere_remap(np.array(["a"]))
