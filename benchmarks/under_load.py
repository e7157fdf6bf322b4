"""Under load: how much softrice and Mesa llvmpipe slow down when the other cores are busy.

Usage::

    python benchmarks/under_load.py [--rows sphere-80k,sushi-bar] [--size 1024] [--reps 5]
                                    [--busy N] [--rounds 2] [--markdown]

Issue 15 asks that softrice, with the machine's other core busy, degrade no more than llvmpipe.
For each row of ``benchmarks/raster.py`` (the same workloads and workers, each call in a fresh
subprocess) both renderers are timed quiet and then with ``--busy`` processes (default: the
core count minus one) spinning a Python loop, rounds alternating quiet and loaded. Both use all
cores' threads (``NUMBA_NUM_THREADS`` = ``LP_NUM_THREADS`` = ``nproc``), as a user's run would.
The table gives each renderer's median time quiet and loaded and the slowdown (loaded / quiet);
the last column is softrice's slowdown over llvmpipe's (<= 1: softrice degrades no more).
The busy processes are started before and killed after each loaded measurement.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import common  # noqa: E402
import raster  # noqa: E402

BUSY_LOOP = "while True: pass"


def start_busy(n: int) -> list[subprocess.Popen]:
    """``n`` processes that each keep one core busy until killed."""
    return [subprocess.Popen([sys.executable, "-c", BUSY_LOOP]) for _ in range(n)]


def stop_busy(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        p.kill()
    for p in procs:
        p.wait()


def measure(row: str, call: str, args, env, tmp: Path) -> dict[str, dict[str, list[float]]]:
    """Per renderer and condition the medians of each round's timed calls."""
    stem = common.save_workload(row, tmp)
    rargs = raster.parse_args(["--size", str(args.size), "--reps", str(args.reps)])
    out = {k: {"quiet": [], "loaded": []} for k in ("softrice", "llvmpipe")}
    for _ in range(args.rounds):
        for condition in ("quiet", "loaded"):
            busy = start_busy(args.busy) if condition == "loaded" else []
            try:
                for kind in out:
                    r = raster.run(kind, stem, rargs, env, call)
                    if "error" in r:
                        raise SystemExit(f"{row} {kind}: {r['error']}")
                    out[kind][condition].append(statistics.median(r["times"]))
            finally:
                stop_busy(busy)
    return out


def table(results: list[tuple[str, str, dict]]) -> tuple[list[str], list[list[str]]]:
    per = ["quiet ms", "loaded ms", "slowdown"]
    header = ["row", "call", *(f"{k} {c}" for k in ("softrice", "llvmpipe") for c in per)]
    header.append("softrice / llvmpipe slowdown")
    rows = []
    for row, call, r in results:
        cells, slow = [row, raster.CALLS[call]], []
        for kind in ("softrice", "llvmpipe"):
            quiet = statistics.median(r[kind]["quiet"])
            loaded = statistics.median(r[kind]["loaded"])
            slow.append(loaded / quiet)
            cells += [f"{1e3 * quiet:.1f}", f"{1e3 * loaded:.1f}", f"{loaded / quiet:.2f}x"]
        rows.append([*cells, f"{slow[0] / slow[1]:.2f}"])
    return header, rows


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rows", default="sphere-80k,sushi-bar",
                   help=f"comma-separated subset of {','.join(common.ROWS)}")  # fmt: skip
    p.add_argument("--calls", default="depth,id", help="depth and/or id (as benchmarks/raster.py)")
    p.add_argument("--size", type=int, default=1024)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--rounds", type=int, default=2, help="quiet/loaded alternations")
    p.add_argument("--busy", type=int, default=max(1, (os.cpu_count() or 2) - 1))
    p.add_argument("--markdown", action="store_true")
    args = p.parse_args(argv)
    args.rows, args.calls = args.rows.split(","), args.calls.split(",")
    checks = (("rows", args.rows, common.ROWS), ("calls", args.calls, raster.CALLS))
    for name, given, valid in checks:
        if bad := [g for g in given if g not in valid]:
            p.error(f"unknown {name} {bad}; choose from {','.join(valid)}")
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    threads = common.available_threads()
    print(f"threads: {threads}; busy processes when loaded: {args.busy}; "
          f"load average at start: {raster._load()}", flush=True)  # fmt: skip
    results = []
    with tempfile.TemporaryDirectory(prefix="softrice-load-") as name:
        tmp = Path(name)
        env = raster.worker_env(tmp, threads)
        for row in args.rows:
            for call in args.calls:
                print(f"running {row} {call} ...", file=sys.stderr, flush=True)
                results.append((row, call, measure(row, call, args, env, tmp)))
    print(f"load average at end: {raster._load()}")
    print(f"\n{args.size}x{args.size}, median of {args.rounds} rounds x {args.reps} calls:\n")
    print(raster.format_table(*table(results), markdown=args.markdown))


if __name__ == "__main__":
    main()
