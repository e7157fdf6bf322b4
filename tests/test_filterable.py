"""Filterable shadow maps in the pipeline: VSM, MSM and MSM16 against ray-cast truth."""

from __future__ import annotations

import numpy as np
import pytest

import softrice as sr
from softrice.reference import light_leak, ray_traced_visibility, visibility_disagreement
from softrice.scenes import primitives


def _translate(mesh, x=0.0, y=0.0, z=0.0):
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return mesh.transformed(m)


def overlapping_casters() -> sr.Scene:
    """The classic light-bleeding set-up: a low table top over the ground and a small slab
    high above it, under a vertical sun, seen from under the table. The ground under the
    table is all in shadow, but filtering the shadow map across the outline of the high
    slab mixes two occluder depths, and Chebyshev's bound (VSM) lets light through there."""
    ground = primitives.plane(size=10.0, subdivisions=2)
    table = _translate(primitives.box((3.0, 0.05, 3.0)), y=0.6)
    high = _translate(primitives.box((1.2, 0.1, 1.2)), y=2.0)
    camera = sr.Camera.look_at((0.0, 0.3, 2.2), (0.0, 0.0, -1.0), near=0.05, far=30.0)
    light = sr.DirectionalLight((0.0, -1.0, 0.0))
    return sr.Scene([ground, table, high], camera, light, name="overlapping casters")


@pytest.fixture(scope="module")
def truth():
    scene = overlapping_casters()
    frame = sr.render(scene, 200, 120, shadow_filter=None)
    return scene, ray_traced_visibility(scene, frame.gbuffer)


@pytest.mark.parametrize("technique", ["vsm", "msm", "msm16"])
@pytest.mark.parametrize("msaa", [1, 4])
def test_moment_shadows_follow_ground_truth(truth, technique, msaa):
    scene, ref = truth
    frame = sr.render(scene, 200, 120, cascades=1, shadow_size=512, shadow_filter=technique,
                      shadow_msaa=msaa, shadow_blur=1.0)  # fmt: skip
    vis, mask = frame.visibility, frame.gbuffer.mask
    assert np.all(np.isfinite(vis[mask])) and np.all(np.isnan(vis[~mask]))
    assert np.all((vis[mask] >= 0) & (vis[mask] <= 1))
    assert visibility_disagreement(vis, ref) < 0.06
    assert "shadow_filter" in frame.timings


def test_msm_leaks_less_light_than_vsm_at_the_same_filter_width(truth):
    from softrice.reference import shadow_edge_mask

    scene, ref = truth
    deep = (ref == 0) & ~shadow_edge_mask(ref, 3)  # truly shadowed, away from edges
    leak, light = {}, {}
    for technique in ("vsm", "msm"):
        frame = sr.render(scene, 200, 120, cascades=1, shadow_size=256,
                          shadow_filter=technique, shadow_blur=3.0)  # fmt: skip
        leak[technique] = light_leak(frame.visibility, ref, threshold=0.2, edge_radius=3)
        light[technique] = float(np.mean(frame.visibility[deep]))
    print(
        f"leaking away from shadow edges: VSM {leak['vsm']:.2%} of pixels lit, mean light "
        f"{light['vsm']:.3f}; MSM {leak['msm']:.2%}, {light['msm']:.3f}"
    )
    assert leak["vsm"] > 0.001  # VSM bleeds along the high caster's outline
    assert leak["msm"] < leak["vsm"]
    assert light["msm"] < light["vsm"]


def test_bad_moment_options_raise():
    scene = sr.builtin_scene("plane")
    with pytest.raises(ValueError, match="shadow_msaa"):
        sr.render(scene, 16, 16, shadow_filter="msm", shadow_msaa=3)
    with pytest.raises(ValueError, match="shadow_msaa"):
        sr.render(scene, 16, 16, shadow_filter="pcf", shadow_msaa=4)
    with pytest.raises(ValueError, match="shadow_blur"):
        sr.render(scene, 16, 16, shadow_filter="vsm", shadow_blur=-1.0)
