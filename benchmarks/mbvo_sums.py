"""MBVO's summed-area tables: double-double against int64 fixed point, on the sushi bar.

Renders the built-in sushi bar once with the balanced preset (``softrice.pipeline.PRESETS``)
at ``--width`` x ``--height`` for its view depth and obscurance radius, then times ``mbvo``
(the preset's ``sphere`` ramp) with ``sums="double-double"`` and ``sums="fixed"``
alternately, ``--reps`` rounds, so a burst of load from other processes hits both alike:
median wall seconds, median CPU seconds of every thread (steadier under load), and the
median CPU seconds of the two table kernels alone (summed-area table, box lookups). Then
the difference of the two obscurance images: max, 99.99th percentile and RMS over the
covered pixels, for float64 and float32 moments.

Usage::

    python benchmarks/mbvo_sums.py                    # 1280 x 720, 5 rounds
    python benchmarks/mbvo_sums.py --reps 9 --markdown

Timings are never part of the tests; the difference's bound is (tests/test_mbvo.py).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import format_table, load_average  # noqa: E402

import softrice as sr  # noqa: E402
from softrice.obscurance import area_sampling as AS  # noqa: E402
from softrice.obscurance import default_radius  # noqa: E402
from softrice.obscurance import mbvo as M  # noqa: E402
from softrice.obscurance._common import pixel_radius  # noqa: E402
from softrice.parallel import run  # noqa: E402
from softrice.pipeline import PRESETS  # noqa: E402

SUMS = ("double-double", "fixed")


def _cpu(fn) -> float:
    c0 = time.process_time()
    fn()
    return time.process_time() - c0


def _kernels(d: np.ndarray, radius: float, fov: float, sums: str) -> tuple[float, float]:
    """CPU seconds of the SAT kernel and of the box kernel on MBVO's five channels."""
    wp = M.Warp(d, M.WARP_BY_DTYPE[np.dtype(np.float64)])
    covered = ~np.isnan(d)
    u = np.where(covered, wp.to_u(np.where(covered, d, 1.0)), 0.0)
    ch = np.ascontiguousarray(np.stack([covered * u**k for k in range(5)], axis=-1))
    half = AS.SAT_HALF_WIDTH * pixel_radius(d, radius, fov)
    out = np.empty(ch.shape)
    h, w, n = ch.shape
    if sums == "fixed":
        scale, table = AS.fixed_point_scales(ch), np.zeros((h + 1, w + 1, n), np.int64)
        sat = _cpu(lambda: AS._fixed_sat(ch, scale, table))
        return sat, _cpu(lambda: run(AS._fixed_box_kernel, ch, scale, table, half, out))
    hi, lo = np.zeros((h + 1, w + 1, n)), np.zeros((h + 1, w + 1, n))
    sat = _cpu(lambda: AS._sat(ch, hi, lo))
    return sat, _cpu(lambda: AS._box_kernel(ch, hi, lo, half, out))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=720)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args(argv)
    scene = sr.builtin_scene("sushi-bar")
    frame = sr.render(scene, args.width, args.height, **PRESETS["balanced"])
    d, fov = frame.gbuffer.view_depth, scene.camera.fov_y
    radius = default_radius(d)
    ramp = PRESETS["balanced"]["obscurance_ramp"]
    for s in SUMS:  # warm-up
        M.mbvo(d, radius, fov, ramp=ramp, sums=s)
    wall, cpu, sat, box = ({s: [] for s in SUMS} for _ in range(4))
    for _ in range(args.reps):
        for s in SUMS:
            t0, c0 = time.perf_counter(), time.process_time()
            M.mbvo(d, radius, fov, ramp=ramp, sums=s)
            cpu[s].append(time.process_time() - c0)
            wall[s].append(time.perf_counter() - t0)
            k = _kernels(d, radius, fov, s)
            sat[s].append(k[0])
            box[s].append(k[1])
    med = statistics.median
    print(f"# {args.width}x{args.height}, {args.reps} rounds, load {load_average()}")
    head = ["sums", "mbvo wall s", "mbvo CPU s", "SAT kernel CPU s", "box kernel CPU s"]
    body = [[s, f"{med(wall[s]):.3f}", f"{med(cpu[s]):.3f}", f"{med(sat[s]):.3f}",
             f"{med(box[s]):.3f}"] for s in SUMS]  # fmt: skip
    print(format_table(head, body, args.markdown))
    covered = ~np.isnan(d)
    rows = []
    for dt in (np.float64, np.float32):
        a, b = (M.mbvo(d, radius, fov, ramp=ramp, dtype=dt, sums=s)[covered] for s in SUMS)
        diff = np.abs(a.astype(np.float64) - b)
        stats = (diff.max(), np.percentile(diff, 99.99), np.sqrt((diff**2).mean()))
        rows.append([np.dtype(dt).name, *(f"{x:.2e}" for x in stats)])
    print(format_table(["moments", "max |diff|", "99.99 %", "RMS"], rows, args.markdown))


if __name__ == "__main__":
    main()
