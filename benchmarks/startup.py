"""Start-up, memory and frame time of `softrice render`: the figures of README's start-up lines.

Each measurement of a whole command runs in a fresh process (``python -m softrice.tools.cli
render --quiet``, what the ``softrice`` script runs), timed from the parent (wall clock,
Python's start included) with its peak resident set size from ``os.wait4``:

- **import**: ``python -c "import softrice"`` (median of 5) with Python's bytecode cache
  (``__pycache__/*.pyc``, written by an untimed first import, as any user's Python keeps it;
  ``PYTHONDONTWRITEBYTECODE`` is removed from the children's environment), as every other
  command here;
- **cold**: ``softrice render`` with an empty Numba cache (a fresh ``NUMBA_CACHE_DIR``, so
  nothing of the package's own cache is deleted); the kernels are compiled and cached there,
  on two processes (``softrice/warmup.py``); **cold, one process** is the same with
  ``SOFTRICE_COMPILE_PROCESSES=1`` on another empty cache, everything compiled in one;
- **cached**: the same command again with that cache (median of 3);
- **tiny**: ``softrice render --width 64 --height 36`` with the cache (peak memory);
- **frame**: the fast and balanced presets at 1280x720 inside one warm process, seconds per
  stage (``frame.timings``), median of ``--reps``.

``--profile`` adds where the cold start's compile time goes: every Numba compilation of the
default render, by kernel and signature, its own seconds (the time of the kernels it
compiles on the way, e.g. a ``@njit`` helper it calls, is given to them), from Numba's
``numba:compile`` events (every kernel in the one process: ``SOFTRICE_COMPILE_PROCESSES=1``).

``--breakdown`` adds where a cached render's time and memory go, in a fresh process on the
warm cache: wall and CPU seconds and resident memory (now and peak, from ``/proc``) at the
end of each phase (Python and Numba start, ``import softrice``, building the scene, each
render stage, writing the PNGs, process exit), and the load of every cached Numba kernel
(``numba.core.caching.Cache.load_overload``, timed), the slowest first. The child calls the
steps of ``cli.main`` itself, so its exit is without ``main``'s ``gc.freeze`` (``--exit``).

``--exit`` times a cached render's exit (its last line to the parent's ``wait``): as the
program (``python -m softrice.tools.cli``, which skips the final garbage collection with
``gc.freeze``) and as a call ``cli.main([...])``, which does not, alternately.

``--png`` compares PNG encoders on a default frame's views (the uint8 arrays
``views.write_views`` writes): ``images.write_png``'s own encoder at zlib levels 1, 3 and 6
and Pillow's (adaptive filter per row) at level 3, CPU seconds on one thread and megabytes,
and checks that Pillow decodes the own files to the same pixels.

Usage::

    python benchmarks/startup.py                 # everything (about a minute on 2 cores)
    python benchmarks/startup.py --profile       # and the compile profile
    python benchmarks/startup.py --no-cold       # skip the cold start (the slow part)
    python benchmarks/startup.py --only-extras --breakdown --png  # where a cached start goes

Timings are wall-clock and never part of the tests. Results: benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import compile_spans, cpu_model, format_table, load_average, own_seconds  # noqa: E402

RENDER = [sys.executable, "-m", "softrice.tools.cli", "render", "--quiet"]
IMPORT = [sys.executable, "-c", "import softrice"]


def run(argv: list[str], env: dict[str, str]) -> tuple[float, float, float]:
    """(wall seconds, CPU seconds, peak RSS in MB) of one child process; raises if it fails."""
    t0 = time.perf_counter()
    child = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(child.pid, 0)
    seconds = time.perf_counter() - t0
    err = child.stderr.read().decode()
    child.stderr.close()
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode:
        raise RuntimeError(f"{' '.join(argv)} failed ({child.returncode}):\n{err}")
    cpu = usage.ru_utime + usage.ru_stime
    return seconds, cpu, usage.ru_maxrss / 1024  # ru_maxrss is in KiB on Linux


def measure_commands(out: Path, cold: bool, reps: int) -> list[list[str]]:
    with tempfile.TemporaryDirectory(prefix="softrice-numba-cache-") as cache, \
         tempfile.TemporaryDirectory(prefix="softrice-numba-cache-") as cache_one:  # fmt: skip
        # Python's own bytecode cache as a user's Python keeps it (a sandbox may turn it off:
        # then every softrice module is compiled from source on every start, ~0.1 s more)
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        render = [*RENDER, "--out", str(out / "default")]
        tiny = [*RENDER, "--out", str(out / "tiny"), "--width", "64", "--height", "36"]
        rows = []
        run(IMPORT, env)  # writes the bytecode cache (__pycache__/*.pyc)
        imports = [run(IMPORT, env) for _ in range(5)]
        rows.append(["import softrice", *_stats(imports)])
        if cold:
            rows.append(["cold softrice render (empty cache)", *_stats([run(render, env)])])
            one = {**env, "NUMBA_CACHE_DIR": cache_one, "SOFTRICE_COMPILE_PROCESSES": "1"}
            rows.append(["cold, one compiling process", *_stats([run(render, one)])])
        else:
            run(render, env)  # fill the cache
        rows.append(["cached softrice render", *_stats([run(render, env) for _ in range(reps)])])
        rows.append(["cached softrice render 64x36",
                     *_stats([run(tiny, env) for _ in range(reps)])])  # fmt: skip
    return rows


def readme_lines(rows: list[list[str]]) -> str:
    """The start-up sentences of README.md (Quick start) with this run's figures."""
    r = {row[0]: row for row in rows}
    cold = r.get("cold softrice render (empty cache)")
    cached, tiny, imp = (r["cached softrice render"], r["cached softrice render 64x36"],
                         r["import softrice"])  # fmt: skip
    one = r.get("cold, one compiling process")
    first = (f"The first run compiles the Numba kernels, on two processes "
             f"([`softrice/warmup.py`](softrice/warmup.py)): `softrice render` took "
             f"{float(cold[1]):.0f} s with an empty cache ({float(one[1]):.0f} s compiling in "
             "one process) and says so while it compiles. "
             if cold else "")  # fmt: skip
    return (
        f"{first}They are cached (`cache=True`), so the same command then took "
        f"{float(cached[1]):.1f} s (peak memory {cached[4]} MB; {tiny[4]} MB at 64x36) and "
        f"`import softrice` {float(imp[1]):.2f} s with Python's bytecode cache written "
        "(`python benchmarks/startup.py`)."
    )


def _stats(results: list[tuple[float, float, float]]) -> list[str]:
    seconds = [s for s, _, _ in results]
    return [f"{statistics.median(seconds):.2f}", f"{min(seconds):.2f}-{max(seconds):.2f}",
            f"{statistics.median(c for _, c, _ in results):.2f}",
            f"{max(m for *_, m in results):.0f}"]  # fmt: skip


def measure_frames(reps: int) -> str:
    """The fast and balanced presets at 1280x720 in this (warm) process, per stage."""
    import render as bench  # benchmarks/render.py

    import softrice as sr

    scene = sr.builtin_scene("sushi-bar")
    settings = [("fast", (1280, 720)), ("balanced", (1280, 720))]
    return bench.table(bench.measure(scene, settings, reps), markdown=False)


# --- where a cached start goes ------------------------------------------------------------


def breakdown_child(out: str, options: list[str]) -> None:
    """A cached ``softrice render`` in phases, in this fresh process; prints JSON."""
    marks = []  # (phase, epoch seconds, cpu, rss MB, peak MB)

    def mark(phase: str) -> None:
        with open("/proc/self/status") as f:  # VmRSS and its high-water mark VmHWM, in kB
            kb = {k: int(v.split()[0]) for k, v in (line.split(":", 1) for line in f)
                  if k in ("VmRSS", "VmHWM")}  # fmt: skip
        marks.append((phase, time.time(), time.process_time(), kb["VmRSS"] / 1024,
                      kb["VmHWM"] / 1024))  # fmt: skip

    mark("python start")
    import numba.core.caching as caching

    loads = []  # (kernel, wall s, cpu s)
    load = caching.Cache.load_overload

    def timed_load(self, sig, target_context):
        t, c = time.perf_counter(), time.process_time()
        result = load(self, sig, target_context)
        name = str(self._name).split()[1] if " " in str(self._name) else str(self._name)
        loads.append((name, time.perf_counter() - t, time.process_time() - c))
        return result

    caching.Cache.load_overload = timed_load
    mark("import numba")
    import softrice as sr

    mark("import softrice")
    from softrice.tools import cli

    args = cli.parse(["render", "--out", out, *options])
    scene = cli._load(args.scene, args.seed)
    mark("build the scene")
    stage = ["merge the meshes"]

    def progress(message: str) -> None:
        mark(stage[0])
        stage[0] = "stage " + message.split(":")[0]

    frame = sr.render(scene, args.width, args.height, progress=progress, **cli.render_kwargs(args))
    mark(stage[0])
    sr.images.release_free_memory()
    cli.save(frame, out)
    mark("write the PNGs")
    print(json.dumps({"marks": marks, "loads": loads}))


def breakdown(options: list[str]) -> str:
    from softrice import _environment  # not at the top: the child imports numba first

    with tempfile.TemporaryDirectory() as out:
        argv = [sys.executable, __file__, "--breakdown-child", out, *options]
        t0 = time.time()
        # the child imports numba (NumPy) before softrice, too late for the settings
        # `import softrice` makes before NumPy starts (softrice/_environment.py): given here
        env = {**_environment.BEFORE_NUMPY, **os.environ}
        child = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True, env=env)
        text = child.communicate()[0]
        t1 = time.time()
    data = json.loads(text.strip().splitlines()[-1])
    first = data["marks"][0]
    rows, prev = [["start Python (to the first line of the child)", f"{first[1] - t0:.3f}",
                   f"{first[2]:.3f}", f"{first[3]:.0f}", f"{first[4]:.0f}"]], first  # fmt: skip
    for phase, t, cpu, rss, peak in data["marks"][1:]:
        rows.append([phase, f"{t - prev[1]:.3f}", f"{cpu - prev[2]:.3f}", f"{rss:.0f}",
                     f"{peak:.0f}"])  # fmt: skip
        prev = (phase, t, cpu)
    rows.append(["exit, no gc.freeze (last line to wait)", f"{t1 - prev[1]:.3f}", "", "", ""])
    wall = t1 - t0
    loads = data["loads"]
    kernels = sorted(loads, key=lambda r: -r[1])
    load_rows = [[k, f"{1000 * w:.1f}", f"{1000 * c:.1f}"] for k, w, c in kernels[:8]]
    return (
        f"cached `softrice render {' '.join(options)}` in phases ({wall:.2f} s wall in all, "
        "child process):\n"
        + format_table(["phase", "wall s", "CPU s", "RSS MB", "peak MB"], rows, False)
        + f"\n\n{len(loads)} cached kernels loaded: {sum(w for _, w, _ in loads):.3f} s wall, "
        f"{sum(c for *_, c in loads):.3f} s CPU in all; the slowest:\n"
        + format_table(["kernel", "load ms", "CPU ms"], load_rows, False)
    )


def exit_seconds(reps: int) -> str:
    """A cached render's exit, with and without the final collection, median of ``reps``."""
    tail = "sys.stderr.write(repr(time.time()))\n"
    codes = {
        "as the program (gc.freeze)": "import runpy, sys, time\nsys.argv[0] = 'softrice'\n"
        "try:\n    runpy.run_module('softrice.tools.cli', run_name='__main__')\n"
        "except SystemExit:\n    pass\n" + tail,
        "as a call cli.main([...])": "import sys, time\nfrom softrice.tools import cli\n"
        "cli.main(sys.argv[1:])\n" + tail,
    }
    seconds: dict[str, list[float]] = {name: [] for name in codes}
    with tempfile.TemporaryDirectory() as out:
        for _ in range(reps):
            for name, code in codes.items():
                argv = [sys.executable, "-c", code, "render", "--quiet", "--out", out]
                child = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                         text=True)  # fmt: skip
                err = child.communicate()[1]
                seconds[name].append(time.time() - float(err.strip().splitlines()[-1]))
    rows = [[name, f"{statistics.median(s):.3f}", f"{min(s):.3f}-{max(s):.3f}"]
            for name, s in seconds.items()]  # fmt: skip
    return f"exit of a cached render (median of {reps}, alternating):\n" + format_table(
        ["softrice render", "exit s", "min-max s"], rows, False
    )


def png_encoders() -> str:
    """Own encoder at levels 1, 3, 6 and Pillow's at level 3 on a default frame's views."""
    import io

    import numpy as np
    from PIL import Image

    import softrice as sr
    from softrice import images, views

    frame = sr.render(sr.builtin_scene("sushi-bar"), 1280, 720, **sr.pipeline.PRESETS["balanced"])
    arrays = [views._keyed(build(), encode=images._encode_float)
              for build in views._view_builders(frame).values()]  # fmt: skip
    rows, level = [], images.PNG_COMPRESS_LEVEL
    for k in (1, 3, 6):
        images.PNG_COMPRESS_LEVEL = k
        c = time.process_time()
        files = [images._png_bytes(a) for a in arrays]
        seconds = time.process_time() - c
        same = all(np.array_equal(np.asarray(Image.open(io.BytesIO(f))), a)
                   for f, a in zip(files, arrays, strict=True))  # fmt: skip
        rows.append([f"own, Up filter, zlib {k}", f"{seconds:.3f}",
                     f"{sum(map(len, files)) / 1e6:.2f}", "yes" if same else "NO"])  # fmt: skip
    images.PNG_COMPRESS_LEVEL = level
    c, size = time.process_time(), 0
    for a in arrays:
        buffer = io.BytesIO()
        Image.fromarray(a).save(buffer, format="PNG", compress_level=3)
        size += buffer.tell()
    rows.append(["Pillow, adaptive filter, zlib 3", f"{time.process_time() - c:.3f}",
                 f"{size / 1e6:.2f}", "(reference)"])  # fmt: skip
    pixels = sum(a.shape[0] * a.shape[1] for a in arrays) / 1e6
    return f"PNG encoders on the {len(arrays)} views of a default frame ({pixels:.1f} Mpx):\n" + (
        format_table(["encoder", "CPU s", "MB", "same pixels"], rows, False)
    )


# --- the compile profile -------------------------------------------------------------------


def profile_child() -> None:
    """In a fresh process on an empty cache: the default render with every Numba compile
    event recorded; prints JSON rows (kernel, signature, own seconds, with callees)."""
    from softrice.tools import cli

    with compile_spans() as spans, tempfile.TemporaryDirectory() as d:
        t0, c0 = time.perf_counter(), time.process_time()
        cli.main(["render", "--quiet", "--out", d])
        total, cpu = time.perf_counter() - t0, time.process_time() - c0
    rows = []
    for span in spans:
        start, end, name, sig = span
        around = [sp for sp in spans if sp[0] < start and end < sp[1]]
        parent = min(around, key=lambda sp: sp[1] - sp[0])[2] if around else ""
        ours = [sp for sp in around if sp[2].startswith("softrice.")]
        owner = name if name.startswith("softrice.") or not ours else min(
            ours, key=lambda sp: sp[1] - sp[0])[2]  # fmt: skip
        rows.append({"kernel": name, "signature": sig, "parent": parent, "owner": owner,
                     "own_s": own_seconds(span, spans), "with_callees_s": end - start})  # fmt: skip
    print(json.dumps({"total_s": total, "cpu_s": cpu, "rows": rows}))


def compile_profile(markdown: bool = False) -> str:
    with tempfile.TemporaryDirectory(prefix="softrice-numba-cache-") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "SOFTRICE_COMPILE_PROCESSES": "1"}
        out = subprocess.run([sys.executable, __file__, "--profile-child"], env=env,
                             check=True, capture_output=True, text=True).stdout  # fmt: skip
    data = json.loads(out.strip().splitlines()[-1])
    rows = data["rows"]
    compiled = sum(r["own_s"] for r in rows)
    kernels: dict[str, list] = {}  # softrice kernel -> [signatures, own s, Numba internals s]
    for r in rows:
        k = kernels.setdefault(r["owner"], [set(), 0.0, 0.0])
        if r["kernel"] == r["owner"]:
            k[0].add(r["signature"])
            k[1] += r["own_s"]
        else:  # a Numba library function compiled for this kernel (np.zeros, str, ...)
            k[2] += r["own_s"]
    order = sorted(kernels, key=lambda n: -(kernels[n][1] + kernels[n][2]))
    body = []
    for n in order:
        signatures, own, library = kernels[n]
        body.append([n.removeprefix("softrice."), str(len(signatures)), f"{own:.2f}",
                     f"{library:.2f}", f"{own + library:.2f}"])  # fmt: skip
    head = ["kernel", "signatures", "own s", "Numba library s", "total s"]
    return (
        f"cold render in-process: {data['total_s']:.1f} s wall, {data['cpu_s']:.1f} s CPU, "
        f"of which compiling {compiled:.1f} s CPU (main thread) in {len(rows)} "
        "compilations (CPU s of the compiling thread):\n" + format_table(head, body, markdown)
    )


def commands_and_frames(args: argparse.Namespace) -> None:
    with tempfile.TemporaryDirectory() as out:
        rows = measure_commands(Path(out), not args.no_cold, args.reps)
    print(format_table(["command", "median s", "min-max s", "CPU s", "peak RSS MB"], rows, False))
    print("\nREADME's start-up lines, from these figures:\n" + readme_lines(rows))
    print(f"\nframe seconds per stage (median of {args.reps}), sushi bar, in a warm process:")
    print(measure_frames(args.reps))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--no-cold", action="store_true", help="skip the cold start")
    p.add_argument("--profile", action="store_true", help="add the compile profile")
    p.add_argument("--reps", type=int, default=3, help="cached runs and frames (3)")
    p.add_argument("--markdown", action="store_true", help="the compile profile in Markdown")
    p.add_argument(
        "--only-extras",
        action="store_true",
        help="only the tables of --breakdown, --exit, --png and --profile",
    )
    p.add_argument("--breakdown", action="store_true", help="add a cached render's phases")
    p.add_argument("--exit", action="store_true", help="add the exit's time")
    p.add_argument("--png", action="store_true", help="add the PNG encoders' comparison")
    p.add_argument("--profile-child", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--breakdown-child", metavar="OUT", help=argparse.SUPPRESS)
    args, rest = p.parse_known_args(argv)
    if rest and not args.breakdown_child:
        p.error(f"unrecognized arguments: {' '.join(rest)}")
    if args.profile_child:
        profile_child()
        return 0
    if args.breakdown_child:
        breakdown_child(args.breakdown_child, rest)
        return 0
    print(f"cpu: {cpu_model()}, {os.cpu_count()} CPUs, load average: {load_average()}")
    if not args.only_extras:
        commands_and_frames(args)
    if args.breakdown:
        print("\n" + breakdown([]))
        print("\n" + breakdown(["--width", "64", "--height", "36"]))
    if args.exit:
        print("\n" + exit_seconds(args.reps))
    if args.png:
        print("\n" + png_encoders())
    if args.profile:
        print("\n" + compile_profile(args.markdown))
    print(f"\nload average at the end: {load_average()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
