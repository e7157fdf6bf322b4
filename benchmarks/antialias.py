"""The cost of anti-aliasing: ``samples`` 1 vs 2, 4, 8 on the sushi bar, balanced preset.

Every setting is rendered once untimed (warm-up), then ``--reps`` rounds render each
setting once (so a burst of load from other processes hits all alike). It prints, per
setting, the median seconds of the whole frame and of the stages anti-aliasing adds
(``raster_msaa``: the samples' coverage; ``antialias``: the edge fragments shaded and
resolved), the number of edge fragments, and the frame's ratio to ``samples=1`` of the same
run. With ``--crops DIR`` it also writes ``aliased_vs_resolved.png``: a crop of the
one-sample and of the 4-sample image side by side (a stool's rim), each pixel drawn 6 x 6.

Usage::

    python benchmarks/antialias.py                 # 1280x720, samples 1 and 4, 3 reps
    python benchmarks/antialias.py --samples 1 2 4 8 --reps 5 --crops /tmp/aa
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

import softrice as sr
from softrice import antialias
from softrice.pipeline import PRESETS


def _crops(one: sr.Frame, many: sr.Frame, out: Path) -> Path:
    """The one-sample and the resolved image side by side, a crop enlarged 6 x 6."""
    height, width = one.gbuffer.shape
    rows = slice(int(0.56 * height), int(0.56 * height) + 60)  # a stool's rim on the floor
    cols = slice(int(0.60 * width), int(0.60 * width) + 100)
    pair = [sr.views.display_image(f)[rows, cols] for f in (one, many)]
    gap = np.ones((pair[0].shape[0], 2, 3), np.float32)
    side = np.concatenate([pair[0], gap, pair[1]], axis=1)
    return sr.images.write_png(out / "aliased_vs_resolved.png", sr.images.upscale(side, 6))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=720)
    parser.add_argument("--samples", type=int, nargs="+", default=[1, 4])
    parser.add_argument("--reps", type=int, default=3)
    parser.add_argument("--crops", type=Path, default=None)
    a = parser.parse_args()
    scene = sr.builtin_scene("sushi-bar")
    kwargs = dict(PRESETS["balanced"], width=a.width, height=a.height)
    frames = {s: sr.render(scene, samples=s, **kwargs) for s in a.samples}  # warm-up
    total: dict[int, list[float]] = {s: [] for s in a.samples}
    stages: dict[int, dict[str, list[float]]] = {s: {} for s in a.samples}
    for _ in range(a.reps):
        for s in a.samples:
            t = time.perf_counter()
            frame = sr.render(scene, samples=s, **kwargs)
            total[s].append(time.perf_counter() - t)
            for k, v in frame.timings.items():
                stages[s].setdefault(k, []).append(v)
    base = statistics.median(total[a.samples[0]])
    print(f"sushi bar {a.width}x{a.height}, balanced preset, median of {a.reps} rounds")
    print("samples | frame s | raster_msaa s | antialias s | edge fragments | ratio")
    for s in a.samples:
        med = {k: statistics.median(v) for k, v in stages[s].items()}
        f = frames[s]
        n = 0 if s == 1 else len(antialias.edge_fragments(f.raster.triangle, f.gbuffer.triangle))
        frame_s = statistics.median(total[s])
        extra = f"{med.get('raster_msaa', 0):.2f} | {med.get('antialias', 0):.2f}"
        print(f"{s} | {frame_s:.2f} | {extra} | {n:,} | {frame_s / base:.2f}")
    if a.crops is not None and 1 in frames and 4 in frames:
        a.crops.mkdir(parents=True, exist_ok=True)
        print("wrote", _crops(frames[1], frames[4], a.crops))


if __name__ == "__main__":
    main()
