"""Before/after timing of two versions of ``softrice/raster.py`` in one process.

Usage::

    git show main:softrice/raster.py > /tmp/raster_before.py
    python benchmarks/raster_ab.py /tmp/raster_before.py [--rows sphere-20k,sushi-bar]
                                   [--size 2048] [--reps 9] [--threads 1]

The file given is imported as a module of its own next to the installed ``softrice.raster``;
both rasterize the same workload (see ``common.build_workload``), calls alternating, and the
median thread CPU time (``time.thread_time``, with one thread robust against other processes)
of each is printed for the depth-only call and the default call (ids and barycentrics), with
the ratio after / before. It also checks that both give bit-identical outputs.
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import common  # noqa: E402

CALLS = {"depth": {"bary": False, "ids": False}, "depth + id": {}}


def load(path: str):
    spec = importlib.util.spec_from_file_location("raster_before", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def same(a, b) -> bool:
    return all(
        (x is None and y is None) or np.array_equal(x, y, equal_nan=x.dtype.kind == "f")
        for x, y in ((a.depth, b.depth), (a.triangle, b.triangle), (a.bary, b.bary))
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("before", help="path of the older raster.py")
    p.add_argument("--rows", default="sphere-20k,sphere-80k,sushi-bar")
    p.add_argument("--size", type=int, default=2048)
    p.add_argument("--reps", type=int, default=9)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    import numba

    from softrice import raster as after

    before = load(args.before)
    numba.set_num_threads(args.threads)
    print(f"load average at start: {common.load_average()}", flush=True)
    size = args.size
    for row in args.rows.split(","):
        clip, faces = common.build_workload(row)
        for call, kw in CALLS.items():
            runs = {"before": before, "after": after}
            results = {k: m.rasterize(clip, faces, size, size, **kw) for k, m in runs.items()}
            times: dict[str, list[float]] = {k: [] for k in runs}
            for _ in range(args.reps):
                for k, m in runs.items():
                    t = time.thread_time()
                    m.rasterize(clip, faces, size, size, **kw)
                    times[k].append(time.thread_time() - t)
            b, a = (1e3 * statistics.median(times[k]) for k in ("before", "after"))
            identical = "identical" if same(results["before"], results["after"]) else "DIFFERENT"
            print(f"{row:12s} {call:10s} before {b:7.1f} ms  after {a:7.1f} ms  "
                  f"after/before {a / b:.2f}  {identical}", flush=True)  # fmt: skip
    print(f"load average at end: {common.load_average()}", flush=True)


if __name__ == "__main__":
    main()
