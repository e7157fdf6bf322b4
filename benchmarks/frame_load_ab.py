"""The whole frame quiet and with a core busy, with a setting of ``softrice.parallel`` changed
and as installed, in one process.

Usage::

    python benchmarks/frame_load_ab.py [--parallel-before MOVE_LATE_AFTER=None]
                                       [--presets fast,balanced] [--size 1280x720]
                                       [--reps 3] [--rounds 4] [--busy 1] [--pin-busy CPU]

``benchmarks/load_ab.py`` does this for the rasterizer alone; here each preset renders the
built-in sushi bar (``softrice.render``, as ``benchmarks/render.py``). Rounds alternate the
condition (quiet; ``--busy`` processes spinning a Python loop, on ``--pin-busy`` alone if
given; one untimed frame of each version first) and, within a condition, "before" (the
setting at ``VALUE``, a Python literal) and "after" (the installed default), the order
swapping every round. Printed per preset: the median seconds of each version quiet and
loaded, its slowdown (loaded / quiet), after / before, and whether both rendered the same
image (quiet, and in every loaded round).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import softrice as sr  # noqa: E402  (first: its environment defaults, as `softrice render`)

# isort: split
import numpy as np  # noqa: E402
from common import format_table, load_average  # noqa: E402
from load_ab import check_load_options, conditions, parallel_setting, parse_setting  # noqa: E402

from softrice import parallel  # noqa: E402
from softrice.pipeline import PRESETS  # noqa: E402


def render(scene, preset: str, size: tuple[int, int], name: str, value: object):
    """One frame with ``softrice.parallel.<name>`` at ``value``: (seconds, image)."""
    with parallel_setting(name, value):
        t0 = time.perf_counter()
        frame = sr.render(scene, *size, **PRESETS[preset])
        return time.perf_counter() - t0, frame.image


def measure(scene, preset, args, name, before) -> tuple[dict, bool]:
    """Per version and condition the median seconds of each round; whether both versions
    rendered the same image, quiet and loaded (an untimed frame of each after the busy
    processes start)."""
    values = {"before": before, "after": getattr(parallel, name)}
    images = [render(scene, preset, args.size, name, v)[1] for v in values.values()]
    same = np.array_equal(*images, equal_nan=True)  # NaN where empty
    out = {k: {"quiet": [], "loaded": []} for k in values}
    for condition, order in conditions(args, list(values)):
        if condition == "loaded":
            loaded = [render(scene, preset, args.size, name, values[k])[1] for k in order]
            same = same and np.array_equal(*loaded, equal_nan=True)
        times = {k: [] for k in values}
        for _ in range(args.reps):
            for k in order:
                times[k].append(render(scene, preset, args.size, name, values[k])[0])
        for k in values:
            out[k][condition].append(statistics.median(times[k]))
    return out, bool(same)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--parallel-before", default="MOVE_LATE_AFTER=None", metavar="NAME=VALUE")
    p.add_argument("--presets", default="fast,balanced")
    p.add_argument("--size", default="1280x720", help="WIDTHxHEIGHT")
    p.add_argument("--reps", type=int, default=3, help="timed frames per version and round")
    p.add_argument("--rounds", type=int, default=4, help="quiet/loaded alternations")
    p.add_argument("--busy", type=int, default=1)
    p.add_argument("--pin-busy", type=int, help="the CPU the busy processes may run on")
    p.add_argument("--markdown", action="store_true")
    args = p.parse_args(argv)
    try:
        name, before = parse_setting(args.parallel_before)
    except ValueError as error:
        p.error(str(error))
    check_load_options(p, args)
    presets = args.presets.split(",")
    if bad := [x for x in presets if x not in PRESETS]:
        p.error(f"unknown presets {bad}; choose from {','.join(PRESETS)}")
    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        p.error(f"--size: {args.size!r} is not WIDTHxHEIGHT, e.g. 1280x720")
    args.size = (width, height)
    scene = sr.builtin_scene("sushi-bar")
    print(f"before: softrice.parallel.{name} = {before!r}; after: {getattr(parallel, name)!r}; "
          f"busy processes when loaded: {args.busy}"
          f"{'' if args.pin_busy is None else f' on CPU {args.pin_busy}'}; "
          f"load average at start: {load_average()}", flush=True)  # fmt: skip
    header = ["preset", "before quiet s", "after quiet s", "before loaded s", "after loaded s",
              "before slowdown", "after slowdown", "after / before quiet",
              "after / before loaded", "same image"]  # fmt: skip
    rows = []
    for preset in presets:
        t, same = measure(scene, preset, args, name, before)
        med = {(k, c): statistics.median(t[k][c]) for k in t for c in t[k]}
        cells = [f"{med[k, c]:.3f}" for c in ("quiet", "loaded") for k in ("before", "after")]
        slow = [f"{med[k, 'loaded'] / med[k, 'quiet']:.2f}x" for k in ("before", "after")]
        ratio = [f"{med['after', c] / med['before', c]:.2f}" for c in ("quiet", "loaded")]
        rows.append([preset, *cells, *slow, *ratio, "yes" if same else "NO"])
    print(f"load average at end: {load_average()}")
    print(f"\n{width}x{height}, median of {args.rounds} rounds x {args.reps} frames:\n")
    print(format_table(header, rows, markdown=args.markdown))


if __name__ == "__main__":
    main()
