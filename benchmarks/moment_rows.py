"""The tradeoff's moment-map rows alone: EVSM2, EVSM4, MSM's Hausdorff bound and its
light-bleeding reduction next to hard, VSM and MSM, at a small size.

The shadows family of ``softrice tradeoff`` (``softrice/tools/tradeoff/shadows.py``) without
its partition grid and PCF rows: the sushi bar, SDSM with ``--cascades`` cascades of
``--map``² texels, blur sigma 0 and 1 texels, scored against the pixel-area truth (16 shadow
rays per pixel: the primary error), the binary ray-cast truth and the soft truth; times are the
median of ``--reps`` rounds of the cascades, the moment maps and the lookup.

Then where EVSM2's leak comes from, at blur sigma 1: of the leaking pixels (truly shadowed,
facing the sun, more than 2 px from a true shadow edge, visibility >= 0.5: the ``leak``
metric's pixels), how many have visibility exactly 1, i.e. a fragment in front of the warped
mean (Chebyshev's bound is then 1: some of the footprint lies behind the fragment and its
warp dominates the mean), and how many of those EVSM4 shadows.

Usage::

    .venv/bin/python benchmarks/moment_rows.py --size 320x180 --map 512 --cascades 2 --reps 3
"""

from __future__ import annotations

import argparse

import softrice as sr
from softrice.reference import shadow_edge_mask
from softrice.tools.tradeoff.shadows import shadows_family
from softrice.tools.tradeoff.sweep import EDGE_RADIUS, MSM_DEPTH_BIAS, Sweep, View, camera_view


def leak_breakdown(view: View, cascades: int, size: int) -> None:
    """Print EVSM2's leaking pixels at blur 1, those lit exactly 1, and EVSM4 on those."""
    from softrice.shadows.cascades import build_cascades
    from softrice.shadows.filterable import moment_visibility, render_moment_maps

    shadows = build_cascades(view.scene, view.gbuffer, view.aspect, "sdsm", cascades, size)
    vis = {}
    for technique in ("vsm", "evsm2", "evsm4", "msm"):
        render_moment_maps(shadows, technique, 1.0)
        vis[technique] = moment_visibility(view.gbuffer, shadows, view.scene.light.direction,
                                           technique, depth_bias=MSM_DEPTH_BIAS)  # fmt: skip
    counted = (view.truth < 0.5) & view.facing & ~shadow_edge_mask(view.truth, EDGE_RADIUS)
    leaks = {t: counted & (v >= 0.5) for t, v in vis.items()}
    whole = leaks["evsm2"] & (vis["evsm2"] == 1.0)
    print(f"\nblur 1, of {int(counted.sum())} counted pixels leaking: "
          + ", ".join(f"{t} {int(m.sum())}" for t, m in leaks.items()))  # fmt: skip
    print(
        f"evsm2's leaking pixels at visibility exactly 1: {int(whole.sum())}; of those "
        f"evsm4 leaks {int((whole & leaks['evsm4']).sum())}, "
        f"vsm {int((whole & leaks['vsm']).sum())}, msm {int((whole & leaks['msm']).sum())}"
    )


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
    leak_breakdown(view, args.cascades, args.map)


if __name__ == "__main__":
    main()
