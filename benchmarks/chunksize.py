"""Numba's parallel chunk size around a whole rasterizer call, quiet and with a core busy.

Usage::

    python benchmarks/chunksize.py

``numba.parallel_chunksize(n)`` (0: Numba's default, the range split in equal parts per
thread) wrapped around one depth-only ``rasterize`` of the sushi bar seen from its light at
1024x1024 (``benchmarks/raster.py``'s workload), median of 7 calls, then the same with one
busy process spinning, twice. The tile loop inside already takes its tiles one at a time; this
shows what a small chunk costs every other parallel loop (the 355k-vertex ones).
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import common  # noqa: E402

import softrice as sr  # noqa: E402


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        clip, faces = common.load_workload(common.save_workload("sushi-bar", Path(tmp)))

    def call():
        return sr.rasterize(clip, faces, 1024, 1024, cull="none", bary=False, ids=False)

    def median_ms(chunk: int, n: int = 7) -> float:
        with numba.parallel_chunksize(chunk):
            return 1e3 * statistics.median(common.time_reps(call, n, warmup=1))

    reference = call().depth.copy()
    with numba.parallel_chunksize(1):
        assert np.array_equal(call().depth, reference)  # the same bits with any chunk size
    print("| condition | chunk 0 ms | chunk 1 ms | chunk 4 ms |\n| --- | --- | --- | --- |")
    for condition in ("quiet", "loaded", "quiet", "loaded"):
        busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"])]
        if condition == "quiet":
            busy.pop().kill()
        try:
            ms = [median_ms(c) for c in (0, 1, 4)]
        finally:
            for b in busy:
                b.kill()
        print(f"| {condition} | " + " | ".join(f"{m:.1f}" for m in ms) + " |")


if __name__ == "__main__":
    main()
