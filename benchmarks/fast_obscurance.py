"""The fast preset with other obscurance settings: which is quicker in the whole frame.

Usage::

    python benchmarks/fast_obscurance.py [--rounds 5]

Renders the sushi bar at 1280x720 with ``PRESETS["fast"]`` and each variant of its obscurance
below (one warm-up render each, then rounds alternating the variants in one process) and prints
the median obscurance stage, frame wall time and frame CPU time (``time.process_time``, both
Numba threads). The errors of the same settings are in ``softrice tradeoff``'s obscurance table.
"""

from __future__ import annotations

import argparse
import statistics
import time

import softrice as sr
from softrice.pipeline import PRESETS

VARIANTS = {
    "ls 64 (the preset)": {},
    "mbvo sphere": {"obscurance": "mbvo", "obscurance_ramp": "sphere"},
    "ls 32": {"obscurance_samples": 32},
    "ls 16 + bilateral 1": {"obscurance_samples": 16, "obscurance_blur": 1.0},
}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rounds", type=int, default=5)
    args = p.parse_args()
    scene = sr.builtin_scene("sushi-bar")
    settings = {name: {**PRESETS["fast"], **v} for name, v in VARIANTS.items()}
    for kw in settings.values():
        sr.render(scene, 1280, 720, **kw)  # warm-up: kernels loaded
    runs: dict[str, list[tuple[float, float, float]]] = {name: [] for name in settings}
    for _ in range(args.rounds):
        for name, kw in settings.items():
            t, c = time.perf_counter(), time.process_time()
            frame = sr.render(scene, 1280, 720, **kw)
            runs[name].append(
                (frame.timings["obscurance"], time.perf_counter() - t, time.process_time() - c)
            )
    print("| fast preset's obscurance | obscurance s | frame s | frame CPU s |")
    print("| --- | --- | --- | --- |")
    for name, r in runs.items():
        o, f, c = (statistics.median(x[k] for x in r) for k in range(3))
        print(f"| {name} | {o:.3f} | {f:.2f} | {c:.2f} |")


if __name__ == "__main__":
    main()
