"""Two versions of ``softrice/raster.py`` in one process, quiet and with a core busy.

Usage::

    git show main:softrice/raster.py > /tmp/raster_before.py
    python benchmarks/load_ab.py /tmp/raster_before.py [--rows sphere-80k,sushi-bar]
                                 [--size 1024] [--reps 5] [--rounds 4] [--busy 1]
                                 [--pin-busy CPU]
    python benchmarks/load_ab.py --parallel-before MOVE_LATE_AFTER=None [...]

The file given is imported as a module of its own next to the installed ``softrice.raster``
(as ``benchmarks/raster_ab.py`` does). Both rasterize the same workload with every Numba
thread, in rounds that alternate the condition (quiet; ``--busy`` processes spinning a Python
loop, pinned to one CPU with ``--pin-busy`` so that one of softrice's threads surely shares its
core) and, within a condition, the two versions (the order swaps every round), so that both
see the same minutes of the machine. Printed per row and call: the median wall-clock ms of
each version per condition, its slowdown (loaded / quiet), after / before, and whether the
two versions' results are identical (quiet and in the last loaded round). This is the
tightest A/B of a scheduling change on a machine that other work also loads;
``--parallel-before NAME=VALUE`` instead makes "before" the installed rasterizer run with the
setting ``softrice.parallel.NAME`` at ``VALUE`` (a Python literal), "after" with its default;
``benchmarks/under_load.py`` compares one version against llvmpipe instead.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numba

sys.path.insert(0, str(Path(__file__).resolve().parent))

import common  # noqa: E402
from raster_ab import CALLS, load, same  # noqa: E402
from under_load import BUSY_LOOP, start_busy, stop_busy  # noqa: E402


def start_pinned(n: int, cpu: int) -> list[subprocess.Popen]:
    """``n`` busy processes that may only run on ``cpu`` (each pins itself first: no
    ``preexec_fn`` in this process, which runs threads)."""
    code = f"import os; os.sched_setaffinity(0, {{{cpu}}})\n{BUSY_LOOP}"
    return [subprocess.Popen([sys.executable, "-c", code]) for _ in range(n)]


#: The settings of ``softrice.parallel`` that ``--parallel-before`` may change: what is valid.
SETTINGS = {"MOVE_LATE_AFTER": "None or a number of seconds >= 0"}


def _valid(name: str, value: object) -> bool:
    if name == "MOVE_LATE_AFTER":
        number = isinstance(value, int | float) and not isinstance(value, bool)
        return value is None or (number and value >= 0)
    return False


def parse_setting(text: str) -> tuple[str, object]:
    """``NAME=VALUE`` of ``--parallel-before`` as (name, value); ValueError naming what is
    wrong."""
    import ast

    name, eq, value = text.partition("=")
    if not eq:
        raise ValueError(f"--parallel-before: expected NAME=VALUE, got {text!r}")
    if name not in SETTINGS:
        raise ValueError(f"--parallel-before: {name!r} is not one of {', '.join(SETTINGS)}")
    try:
        parsed = ast.literal_eval(value)
    except (ValueError, SyntaxError):
        raise ValueError(f"--parallel-before: {value!r} is not a Python literal") from None
    if not _valid(name, parsed):
        raise ValueError(f"--parallel-before: {name} must be {SETTINGS[name]}, got {value!r}")
    return name, parsed


@contextlib.contextmanager
def parallel_setting(name: str, value: object) -> Iterator[None]:
    """``softrice.parallel.<name>`` set to ``value`` inside the block, restored after it."""
    from softrice import parallel

    default = getattr(parallel, name)
    setattr(parallel, name, value)
    try:
        yield
    finally:
        setattr(parallel, name, default)


def check_load_options(p: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """``--reps``, ``--rounds``, ``--busy`` at least 1 and ``--pin-busy`` a CPU of this
    process, else ``p.error`` naming the option."""
    for name in ("reps", "rounds", "busy"):
        if getattr(args, name) < 1:
            p.error(f"--{name} must be at least 1, got {getattr(args, name)}")
    if args.pin_busy is not None and args.pin_busy not in os.sched_getaffinity(0):
        p.error(f"--pin-busy: CPU {args.pin_busy} is not one of {sorted(os.sched_getaffinity(0))}")


def conditions(args: argparse.Namespace, versions: list[str]) -> Iterator[tuple[str, list[str]]]:
    """``args.rounds`` rounds of ("quiet", order) then ("loaded", order), ``--busy`` processes
    spinning (on ``--pin-busy`` alone if given) while the caller handles "loaded"; ``order``
    is ``versions``, reversed every other round."""
    for r in range(args.rounds):
        order = list(versions) if r % 2 == 0 else list(versions)[::-1]
        for condition in ("quiet", "loaded"):
            busy = []
            if condition == "loaded":
                pinned = args.pin_busy is not None
                busy = start_pinned(args.busy, args.pin_busy) if pinned else start_busy(args.busy)
            try:
                yield condition, order
            finally:
                stop_busy(busy)


def measure(versions: dict, clip, faces, kw: dict, args) -> tuple[dict, bool]:
    """Per version and condition, the median seconds of each round's ``reps`` calls; and
    whether the versions' last loaded results are identical."""
    out = {k: {"quiet": [], "loaded": []} for k in versions}
    last = {}
    size = args.size
    for condition, order in conditions(args, list(versions)):
        for k in order:
            call = lambda m=versions[k]: m.rasterize(clip, faces, size, size, **kw)  # noqa: E731
            out[k][condition].append(statistics.median(common.time_reps(call, args.reps, warmup=1)))
            if condition == "loaded":
                last[k] = call()
    return out, same(*last.values())


class WithSetting:
    """The installed rasterizer, run with ``softrice.parallel.<name>`` set to ``value``."""

    def __init__(self, name: str, value: object) -> None:
        self.name, self.value = name, value

    def rasterize(self, *args, **kw):
        from softrice import raster

        with parallel_setting(self.name, self.value):
            return raster.rasterize(*args, **kw)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("before", nargs="?", help="path of the older raster.py")
    p.add_argument("--parallel-before", metavar="NAME=VALUE",
                   help="the installed rasterizer, softrice.parallel.NAME = VALUE")  # fmt: skip
    p.add_argument("--rows", default="sphere-80k,sushi-bar")
    p.add_argument("--size", type=int, default=1024)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--rounds", type=int, default=4)
    p.add_argument("--busy", type=int, default=1)
    p.add_argument("--pin-busy", type=int, help="the CPU the busy processes may run on")
    args = p.parse_args()
    from softrice import raster as after

    if (args.before is None) == (args.parallel_before is None):
        p.error("give either the older raster.py or --parallel-before NAME=VALUE")
    check_load_options(p, args)
    if args.parallel_before is None:
        before, what = load(args.before), f"before: {args.before}; after: softrice.raster"
    else:
        try:
            name, value = parse_setting(args.parallel_before)
        except ValueError as error:
            p.error(str(error))
        before = WithSetting(name, value)
        from softrice import parallel

        what = f"before: softrice.parallel.{name} = {value!r}; after: {getattr(parallel, name)!r}"
    versions = {"before": before, "after": after}
    pin = "" if args.pin_busy is None else f" on CPU {args.pin_busy}"
    print(what)
    print(f"threads: {numba.get_num_threads()}, busy processes when loaded: {args.busy}{pin}, "
          f"load average at start: {common.load_average()}", flush=True)  # fmt: skip
    print("| row | call | before quiet ms | after quiet ms | before loaded ms | after loaded ms "
          "| before slowdown | after slowdown | after / before quiet | after / before loaded "
          "| same bits |")  # fmt: skip
    print("| --- " * 11 + "|")
    for row in args.rows.split(","):
        clip, faces = common.build_workload(row)
        for call, kw in CALLS.items():
            size = args.size
            results = [m.rasterize(clip, faces, size, size, **kw) for m in versions.values()]
            t, same_loaded = measure(versions, clip, faces, kw, args)
            identical = same(*results) and same_loaded
            med = {(k, c): 1e3 * statistics.median(t[k][c]) for k in t for c in t[k]}
            cells = [med[k, c] for c in ("quiet", "loaded") for k in ("before", "after")]
            slow = [med[k, "loaded"] / med[k, "quiet"] for k in ("before", "after")]
            ratio = [med["after", c] / med["before", c] for c in ("quiet", "loaded")]
            print(f"| {row} | {call} | " + " | ".join(f"{c:.1f}" for c in cells)
                  + " | " + " | ".join(f"{s:.2f}x" for s in slow)
                  + " | " + " | ".join(f"{x:.2f}" for x in ratio)
                  + f" | {'yes' if identical else 'NO'} |", flush=True)  # fmt: skip
    print(f"load average at end: {common.load_average()}")


if __name__ == "__main__":
    main()
