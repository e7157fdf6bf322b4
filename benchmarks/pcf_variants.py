"""PCF's biases, taps and sizes in metres on the sushi bar: only the tradeoff's filter rows.

Runs the shadows family of ``softrice tradeoff`` without its partition grid, so only the
filter group is measured: SDSM 4 x 1024², the hard comparison, PCF poisson r1.5 (16 taps)
and each of ``Sweep.pcf_variants`` (``shadows.PCF_VARIANTS``: receiver plane, bilinear
taps, the grazing normal offset, the radius and the biases in metres), and MSM blurred by
1 texel and by 1 texel of the finest cascade in metres, against the same truths as the
report (pixel-area RMSE primary, soft sun, pixel centres; on the pixels that face the sun).
Writes the usual tradeoff files to ``--out`` and prints one Markdown row per setting.

Usage::

    python benchmarks/pcf_variants.py                      # 640x360, 3 rounds
    python benchmarks/pcf_variants.py --width 1280 --height 720 --reps 2
"""

from __future__ import annotations

import argparse

from softrice import tradeoff
from softrice.tools.tradeoff import Sweep


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=360)
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--out", default="pcf-variants-out")
    args = p.parse_args()
    only_filters = dict(partitions=(), moment_filters=("msm",), blurs=(1.0,), families=("shadows",))
    sweep = Sweep.quick(args.width, args.height, reps=args.reps, pcf=(("poisson", 1.5),),
                        **only_filters)  # fmt: skip
    report = tradeoff.run("sushi-bar", args.out, quick=True, progress=False, sweep=sweep)
    print("| technique | lookup ms | RMSE (pixel area) | RMSE (soft sun) | disagree % | leak % |")
    print("| --- | --- | --- | --- | --- | --- |")
    for r in report["rows"]:
        e, stages = r["errors"], r.get("stages_s", {})
        lookup = 1e3 * stages.get("lookup", stages.get("trace", float("nan")))
        cells = (r["technique"], f"{lookup:.0f}", f"{e['area_rmse']:.4f}", f"{e['soft_rmse']:.4f}",
                 f"{100 * e['disagree']:.2f}", f"{100 * e['leak']:.2f}")  # fmt: skip
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
