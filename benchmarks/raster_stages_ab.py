"""Per-stage A/B of two versions of ``softrice/raster.py`` in one process.

    git show dec463b:softrice/raster.py > /tmp/raster_base.py
    python benchmarks/raster_stages_ab.py /tmp/raster_base.py --threads 2 --reps 21

Calls alternate (before, after); per row and call the median ms of RasterResult.timings'
stages, of the whole call (wall) and of the process CPU (all threads), after/before in
parentheses, and whether both give the same bits. CPU close to wall at 2 threads means the
machine gave the process one core in those minutes.
"""

import argparse
import statistics
import sys
import time
from pathlib import Path

import numba

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
from raster_ab import load, same  # noqa: E402

from softrice import raster as branch  # noqa: E402

p = argparse.ArgumentParser()
p.add_argument("before")
p.add_argument("--rows", default="sphere-20k,sphere-80k,sushi-bar")
p.add_argument("--size", type=int, default=1024)
p.add_argument("--reps", type=int, default=15)
p.add_argument("--threads", type=int, default=1)
a = p.parse_args()
runs = {"main": load(a.before), "branch": branch}
numba.set_num_threads(a.threads)
print(f"load {common.load_average()} threads {a.threads} size {a.size}", flush=True)
CALLS = {"depth": {"bary": False, "ids": False}, "depth+id": {}}
# "raster" is the tiles and the resolve: a rasterizer older than the resolve inside the tiles
# (its own "resolve" stage) is compared by their sum
STAGES = ("setup", "raster", "wall", "cpu")
for row in a.rows.split(","):
    clip, faces = common.build_workload(row)
    for call, kw in CALLS.items():
        res = {k: m.rasterize(clip, faces, a.size, a.size, **kw) for k, m in runs.items()}
        st = {k: {s: [] for s in STAGES} for k in runs}
        for _ in range(a.reps):
            for k, m in runs.items():
                c, w = time.process_time(), time.perf_counter()
                r = m.rasterize(clip, faces, a.size, a.size, **kw)
                st[k]["cpu"].append(time.process_time() - c)
                st[k]["wall"].append(time.perf_counter() - w)
                st[k]["setup"].append(r.timings["setup"])
                st[k]["raster"].append(r.timings["raster"] + r.timings.get("resolve", 0.0))
        line = f"{row:11s} {call:9s}"
        for s in STAGES:
            mm, bb = (1e3 * statistics.median(st[k][s]) for k in ("main", "branch"))
            line += f" | {s} {mm:6.2f} {bb:6.2f} ({bb / mm if mm else 0:.2f})"
        line += "  same" if same(res["main"], res["branch"]) else "  DIFFERENT"
        print(line, flush=True)
print(f"load {common.load_average()}")
