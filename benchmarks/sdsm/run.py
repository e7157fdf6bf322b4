"""The SDSM option rows of the tradeoff's shadows family, alone: split schemes (log,
adaptive with either balance, k-means) and texel shapes (square, rectangular) on the
sushi bar at 640x360, hard lookups, 4 x 1024² and 3 x 2048² maps.

    .venv/bin/python benchmarks/sdsm/run.py benchmarks/sdsm
"""

from __future__ import annotations

import sys
from pathlib import Path

from softrice import tradeoff
from softrice.tools.tradeoff import Sweep

SCHEMES = Sweep().sdsm_schemes


def main(out: str) -> None:
    for cascades, size in ((4, 1024), (3, 2048)):
        sweep = Sweep.quick(
            families=("shadows",), partitions=("sdsm",), cascades=(cascades,),
            map_sizes=(size,), filter_cascades=cascades, filter_size=size, pcf=(),
            moment_filters=(), sdsm_schemes=SCHEMES,
        )  # fmt: skip
        tradeoff.run("sushi-bar", Path(out) / f"{cascades}x{size}", sweep=sweep)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "benchmarks/sdsm")
