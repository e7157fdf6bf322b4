"""One BLAS product against ``transforms.affine_rows``'s blocks, on a G-buffer's points.

``points @ linear.T + offset`` for the 921,600 points of a 1280x720 G-buffer: once as one
product (OpenBLAS may split it over its threads) and once in blocks of
``transforms.BLOCK_ROWS`` rows (each block on the calling thread), alternately, ``--reps``
times. Prints the median wall and CPU milliseconds of both, their ratio and the load, and
checks that both give the same bits. On an idle machine the two are close; when other
processes keep the cores busy, OpenBLAS's spinning threads make the one product slow.

Usage::

    python benchmarks/affine_rows.py --reps 15
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import load_average  # noqa: E402

from softrice.transforms import affine_rows  # noqa: E402


def one_product(points, linear, offset):
    return points @ linear.T + offset


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int, default=15)
    p.add_argument("--points", type=int, default=1280 * 720)
    args = p.parse_args(argv)
    rng = np.random.default_rng(0)
    points = rng.normal(size=(args.points, 3)) * 10.0
    m = rng.normal(size=(4, 4))
    ways = {"one product": one_product, "affine_rows": affine_rows}
    results = {name: fn(points, m[:3, :3], m[:3, 3]) for name, fn in ways.items()}
    same = np.array_equal(*results.values())
    wall = {name: [] for name in ways}
    cpu = {name: [] for name in ways}
    for _ in range(args.reps):
        for name, fn in ways.items():
            t0, c0 = time.perf_counter(), time.process_time()
            fn(points, m[:3, :3], m[:3, 3])
            wall[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
    print(f"{args.points:,} points, median of {args.reps}, load average {load_average()}")
    for name in ways:
        w, c = statistics.median(wall[name]), statistics.median(cpu[name])
        print(f"{name:>12}: {1e3 * w:8.1f} ms wall {1e3 * c:8.1f} ms CPU")
    ratio = statistics.median(wall["one product"]) / statistics.median(wall["affine_rows"])
    print(f"one product / affine_rows (wall): {ratio:.2f}; same bits: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
