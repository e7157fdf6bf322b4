"""Where a draw slows when another program keeps one core busy: rasterize's stages, quiet and
loaded, in one process.

Usage::

    python benchmarks/load_stages.py [--row sphere-80k] [--threads 2] [--rounds 2]
                                     [--call default|depth]

The default call (depth, ids, barycentrics; ``--call depth``: depth alone) on ``--row`` at
1024², median of 15 calls per condition; loaded = one busy Python loop pinned to CPU 1.
Printed per round: each stage's median ms (``RasterResult.timings``) quiet and loaded and
their ratio. See benchmarks/RESULTS.md, "Issue 15, fourth pass" and "sixth pass", Under load.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numba

sys.path.insert(0, str(Path(__file__).resolve().parent))

import common  # noqa: E402

BUSY = "while True: pass"


def medians(call, reps: int = 15) -> dict[str, float]:
    stages = []
    for _ in range(reps):
        t = time.perf_counter()
        r = call()
        stages.append({**r.timings, "wall": time.perf_counter() - t})
    return {k: 1e3 * statistics.median(s[k] for s in stages) for k in stages[0]}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--row", default="sphere-80k")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--call", choices=("default", "depth"), default="default",
                   help="the default call (ids, barycentrics) or depth alone")  # fmt: skip
    args = p.parse_args()
    depth_only = {"bary": False, "ids": False} if args.call == "depth" else {}
    import softrice

    numba.set_num_threads(args.threads)
    clip, faces = common.build_workload(args.row)

    def call():
        return softrice.rasterize(clip, faces, 1024, 1024, samples=1, cull="none", **depth_only)

    for _ in range(3):
        call()
    print(f"{args.row}, {args.call} call, {args.threads} threads, load {common.load_average()}")
    for _ in range(args.rounds):
        quiet = medians(call)
        pin = lambda: os.sched_setaffinity(0, {1})  # noqa: E731
        busy = subprocess.Popen([sys.executable, "-c", BUSY], preexec_fn=pin)
        time.sleep(0.3)
        try:
            loaded = medians(call)
        finally:
            busy.kill()
            busy.wait()
        cells = ", ".join(f"{k} {quiet[k]:.1f} -> {loaded[k]:.1f} ms ({loaded[k] / quiet[k]:.2f}x)"
                          for k in quiet if quiet[k] > 0)  # fmt: skip
        print(cells)


if __name__ == "__main__":
    main()
