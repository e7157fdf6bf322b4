"""Shimmer of SDSM on a moving camera: which stabilisation steps work in the camera-following
light basis, and how rectangular texels stabilise. Sushi bar, 320x180, SDSM 4 x 1024², hard
lookups, 4 frames of the strafe and turn paths (softrice.motion), shimmer on fixed points.

    .venv/bin/python benchmarks/sdsm/motion.py > benchmarks/sdsm/motion.txt
"""

from __future__ import annotations

import softrice as sr
from softrice import motion
from softrice.shadows.stabilize import Stabilization
from softrice.tools.tradeoff.shadows import density_of

STEPS = {
    "none": "none",
    "camera basis: snap+quantize+hysteresis": Stabilization(
        fixed_basis=False, snap=True, quantize=2.0**0.25, hysteresis=0.25
    ),
    "full (fixed basis)": "full",
}


def main() -> None:
    scene = sr.builtin_scene("sushi-bar")
    print("path   texel_shape  stabilize                                shimmer %  texels/px")
    for kind in ("strafe", "turn"):
        path = motion.camera_path(scene.camera, kind, 4)
        for shape in ("square", "rectangular"):
            for name, steps in STEPS.items():
                clip = motion.render_path(scene, path, 320, 180, partition="sdsm", cascades=4,
                                          shadow_size=1024, shadow_filter="hard",
                                          stabilize=steps, texel_shape=shape)  # fmt: skip
                s = motion.shimmer(clip, stride=2)["shimmer"]
                d = density_of(clip.frames[0].gbuffer, clip.frames[0].shadows)["texels_per_px"]
                print(f"{kind:6s} {shape:12s} {name:40s} {100 * s:8.3f}  {d:8.2f}", flush=True)


if __name__ == "__main__":
    main()
