"""The tradeoff's moment-map rows alone: EVSM2, EVSM4, MSM's Hausdorff bound and its
light-bleeding reduction next to hard, VSM and MSM, at a small size.

The shadows family of ``softrice tradeoff`` (``softrice/tools/tradeoff/shadows.py``) without
its partition grid and PCF rows: the sushi bar, SDSM with ``--cascades`` cascades of
``--map``² texels, blur sigma 0 and 1 texels, scored against the pixel-area truth (16 shadow
rays per pixel: the primary error), the binary ray-cast truth and the soft truth; times are the
median of ``--reps`` rounds of the cascades, the moment maps and the lookup.

Usage::

    .venv/bin/python benchmarks/moment_rows.py --size 320x180 --map 512 --cascades 2 --reps 3
"""

from __future__ import annotations

import argparse

import softrice as sr
from softrice.tools.tradeoff.shadows import shadows_family
from softrice.tools.tradeoff.sweep import Sweep, camera_view


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="320x180", help="camera WxH")
    parser.add_argument("--map", type=int, default=512, help="shadow-map texels per side")
    parser.add_argument("--cascades", type=int, default=2)
    parser.add_argument("--reps", type=int, default=3)
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    sweep = Sweep.quick(
        width, height, reps=args.reps, partitions=(), pcf=(), families=("shadows",),
        filter_cascades=args.cascades, filter_size=args.map,
        moment_filters=("vsm", "msm", "evsm2", "evsm4"),
    )  # fmt: skip
    view = camera_view(sr.builtin_scene("sushi-bar"), sweep)
    rows = shadows_family(view, sweep, lambda *a: None)
    print(f"sushi bar {width}x{height}, SDSM {args.cascades} x {args.map}², {args.reps} rounds")
    print("| technique | pixel-area RMSE | disagree | leak | soft RMSE | time s (median) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for r in rows:
        e = r["errors"]
        cells = [e["area_rmse"], e["disagree"], e["leak"], e["soft_rmse"]]
        print(f"| {r['technique']} | " + " | ".join(f"{x:.4f}" for x in cells)
              + f" | {r['time_s']['median']:.3f} |")  # fmt: skip


if __name__ == "__main__":
    main()
