"""Rasterization benchmark: softrice's Numba rasterizer against Mesa's llvmpipe.

Usage::

    python benchmarks/raster.py [--quick] [--size 2048] [--reps N] [--rows sphere-20k,...]
                                [--calls depth,id] [--threads T] [--markdown] [--no-startup]

Rows: icospheres of 20k, 80k, 330k and 1.3M triangles seen orthographically (the sphere fills
~70 % of the square target) and the built-in sushi bar rendered from its light with an
orthographic projection fitted to the scene bounds, as a shadow map would be. The parent builds
each row's clip-space positions in float64 once; both renderers get the same arrays.

Every (renderer, row) runs in a fresh subprocess so its peak RSS (``VmHWM``) is its own.
Two calls per row: ``depth`` times softrice ``rasterize(..., bary=False, ids=False)`` (the whole
call) against llvmpipe drawing depth alone; ``id`` ("depth + id") times softrice's default call
``rasterize(...)`` (depth, triangle ids and barycentrics: the visibility buffer) against llvmpipe
drawing depth plus ``gl_PrimitiveID`` into an R32I colour texture. llvmpipe times clear + draw +
``glFinish`` (buffer upload reported separately). Both use the same thread count (``--threads``,
default ``nproc``) via ``NUMBA_NUM_THREADS`` and ``LP_NUM_THREADS``. Start-up: a subprocess with
an empty ``NUMBA_CACHE_DIR`` times ``import softrice`` plus the first call (compile), a second
one with the now warm cache times the cached start-up. See benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import common  # noqa: E402

SCRIPT = Path(__file__).resolve()
DEPTH_TOLERANCE = 1e-5
CALLS = {"depth": "depth", "id": "depth + id"}  # --calls name: what the table calls it
WORKER_TIMEOUT_S = 900.0


# --- workers (run in a fresh subprocess each) ----------------------------------------------


def softrice_worker(args: argparse.Namespace) -> dict:
    """Time softrice on one saved workload; save its depth image next to the workload."""
    clip, faces = common.load_workload(args.stem)
    import numba

    import softrice

    numba.set_num_threads(args.threads)
    tiny_clip, tiny_faces = common.tiny_workload()
    _rasterize(softrice, tiny_clip, tiny_faces, 16, args.call)  # kernels loaded: baseline
    baseline = common.peak_rss_mb()
    size = args.size

    stages = []

    def call():
        result = _rasterize(softrice, clip, faces, size, args.call)
        stages.append(dict(getattr(result, "timings", None) or {}))
        return result

    times = common.time_reps(call, args.reps, warmup=1)
    result = call()
    np.save(f"{args.stem}.softrice.npy", np.asarray(result.depth, dtype=np.float32))
    if result.triangle is not None:
        np.save(f"{args.stem}.softrice.ids.npy", result.triangle)
    return {
        "times": times,
        "covered": int((result.depth < 1.0).sum()),
        "threads": numba.get_num_threads(),
        "threading_layer": numba.threading_layer(),
        "timings": _stage_medians(stages[1 : 1 + args.reps], times),
        "stats": {str(k): int(v) for k, v in dict(getattr(result, "stats", {})).items()},
        "baseline_mb": baseline,
        "peak_mb": common.peak_rss_mb(),
    }


def _rasterize(softrice, clip: np.ndarray, faces: np.ndarray, size: int, call: str = "depth"):
    """The benchmarked call, one sample, no culling: ``depth`` draws depth alone (no triangle
    ids, no barycentrics, as a shadow map is drawn); ``id`` is the default call (depth,
    triangle ids and barycentrics, the visibility buffer of the camera view)."""
    visibility = call == "id"
    return softrice.rasterize(
        clip, faces, size, size, samples=1, cull="none", bary=visibility, ids=visibility
    )


def _stage_medians(stages: list[dict], times: list[float]) -> dict[str, float]:
    """Median seconds per stage over the timed calls, if the rasterizer reports them.

    "other" is the rest of each call (validation, allocating the outputs); "total" the call.
    """
    if not stages or not stages[0]:
        return {}
    rows = [
        {**s, "other": t - sum(s.values()), "total": t} for s, t in zip(stages, times, strict=True)
    ]
    return {k: statistics.median(float(r[k]) for r in rows) for k in rows[0]}


def llvmpipe_worker(args: argparse.Namespace) -> dict:
    """Time llvmpipe on one saved workload; save its depth image next to the workload."""
    from softrice import llvmpipe

    llvmpipe.configure_environment(args.threads)
    clip, faces = common.load_workload(args.stem)
    tiny = llvmpipe.LlvmpipeDepth(16, 16, threads=args.threads)
    tiny.upload(*common.tiny_workload())
    tiny.draw()  # Mesa, LLVM and the rasterizer threads are up: baseline
    tiny.release()
    baseline = common.peak_rss_mb()
    gl = llvmpipe.LlvmpipeDepth(args.size, args.size, threads=args.threads, ids=args.call == "id")
    upload_s = gl.upload(clip, faces)
    times = common.time_reps(gl.draw, args.reps, warmup=1)
    depth = gl.read_depth()
    np.save(f"{args.stem}.llvmpipe.npy", depth)
    if gl.ids:
        np.save(f"{args.stem}.llvmpipe.ids.npy", gl.read_ids())
    return {
        "times": times,
        "covered": int((depth < 1.0).sum()),
        "upload_s": upload_s,
        "startup_s": tiny.startup_s,  # the first context: loads Mesa and LLVM
        "renderer": gl.renderer,
        "version": gl.version,
        "threads": common.thread_count("llvmpipe-"),
        "baseline_mb": baseline,
        "peak_mb": common.peak_rss_mb(),
    }


def startup_worker(args: argparse.Namespace) -> dict:
    """Time ``import softrice`` + first call and a steady-state call (numpy already loaded)."""
    clip, faces = common.load_workload(args.stem)
    size = args.size
    t0 = time.perf_counter()
    import softrice

    t1 = time.perf_counter()
    _rasterize(softrice, clip, faces, size)
    t2 = time.perf_counter()
    steady = common.time_reps(lambda: _rasterize(softrice, clip, faces, size), reps=3, warmup=0)
    return {"import_s": t1 - t0, "first_s": t2 - t1, "steady_s": min(steady)}


WORKERS = {"softrice": softrice_worker, "llvmpipe": llvmpipe_worker, "startup": startup_worker}


# --- the parent: run workers, compare, print -----------------------------------------------


def worker_env(tmp: Path, threads: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(
        SOFTRICE_BENCH_TMP=str(tmp),
        NUMBA_CACHE_DIR=str(tmp / "numba-cache"),
        NUMBA_NUM_THREADS=str(threads),
        LP_NUM_THREADS=str(threads),
        LIBGL_ALWAYS_SOFTWARE="1",
        GALLIUM_DRIVER="llvmpipe",
    )
    # what `import softrice` sets when it comes before NumPy (softrice/__init__.py); the
    # workers import NumPy first, so it is set here (a value in the environment wins)
    env.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    return env


def run(
    kind: str, stem: Path, args: argparse.Namespace, env: dict[str, str], call: str = "depth"
) -> dict:
    worker_args = ["--worker", kind, "--stem", str(stem), "--size", str(args.size)]
    worker_args += ["--call", call]
    worker_args += ["--reps", str(args.reps), "--threads", str(args.threads)]
    return common.run_worker(SCRIPT, worker_args, env, WORKER_TIMEOUT_S)


def measure_startup(stem: Path, args: argparse.Namespace, env: dict[str, str]) -> dict:
    """Cold (empty ``NUMBA_CACHE_DIR``) and warm start-up of softrice, one subprocess each."""
    cold = run("startup", stem, args, env)
    if "error" in cold:
        return {"cold": cold, "warm": cold}
    warm = run("startup", stem, args, env)
    if "error" not in warm and warm["first_s"] > 0.5 * cold["first_s"]:
        print(
            "warning: the warm-cache start-up compiled again (did softrice's source change "
            "between the two runs?)",
            flush=True,
        )
    return {"cold": cold, "warm": warm}


def cross_check(stem: Path) -> dict[str, float]:
    """Fractions of pixels whose coverage differs, and whose depth (and triangle id, when both
    drew ids) differs where both cover."""
    a, b = np.load(f"{stem}.softrice.npy"), np.load(f"{stem}.llvmpipe.npy")
    cov_a, cov_b = a < 1.0, b < 1.0
    both = cov_a & cov_b
    depth_diff = (np.abs(a.astype(np.float64) - b) > DEPTH_TOLERANCE) & both
    check = {
        "coverage": float((cov_a != cov_b).mean()),
        "depth": float(depth_diff.sum() / max(1, both.sum())),
        "max_depth": float(np.abs(a.astype(np.float64) - b)[both].max(initial=0.0)),
    }
    ids = Path(f"{stem}.softrice.ids.npy"), Path(f"{stem}.llvmpipe.ids.npy")
    if ids[0].exists() and ids[1].exists():
        id_a, id_b = np.load(ids[0]), np.load(ids[1])
        check["ids"] = float(((id_a != id_b) & both).sum() / max(1, both.sum()))
    return check


def bench_row(row: str, tmp: Path, args: argparse.Namespace, env: dict[str, str]) -> dict:
    try:
        stem = common.save_workload(row, tmp)
    except Exception as exc:  # e.g. the scene is not there yet: report it, run the rest
        error = {"error": f"cannot build the workload: {exc!r}"}
        return [{"row": row, "call": "—", "triangles": 0, "softrice": error, "llvmpipe": None}]
    clip, faces = common.load_workload(stem)
    results = []
    for call in args.calls:
        for old in stem.parent.glob(f"{stem.name}.*.ids.npy"):
            old.unlink()
        result = {"row": row, "call": CALLS[call], "triangles": len(faces), "vertices": len(clip)}
        result["softrice"] = run("softrice", stem, args, env, call)
        result["llvmpipe"] = run("llvmpipe", stem, args, env, call) if args.llvmpipe else None
        if _ok(result["softrice"]) and _ok(result["llvmpipe"]):
            result["check"] = cross_check(stem)
        results.append(result)
    return results


def _ok(r: dict | None) -> bool:
    return r is not None and "error" not in r


def probe_llvmpipe(tmp: Path, args: argparse.Namespace, env: dict[str, str]) -> str | None:
    """Why llvmpipe cannot run here (moderngl or EGL missing), or None when it works."""
    stem = tmp / "probe"
    clip, faces = common.tiny_workload()
    np.save(f"{stem}.clip.npy", clip)
    np.save(f"{stem}.faces.npy", faces)
    probe = argparse.Namespace(**{**vars(args), "size": 16, "reps": 1})
    r = run("llvmpipe", stem, probe, env)
    if "error" in r:
        return r["error"]
    print(f"llvmpipe: {r['renderer']} | OpenGL {r['version']} | {r['threads']} threads", flush=True)
    return None


# --- table formatting ----------------------------------------------------------------------


def _ms(r: dict | None) -> str:
    if not _ok(r):
        return "—"
    s = common.summarize(r["times"])
    return f"{1e3 * s['median']:.1f} ({1e3 * s['min']:.1f}–{1e3 * s['max']:.1f})"


def _rate(r: dict | None, amount: float) -> str:
    return f"{amount / common.summarize(r['times'])['median'] / 1e6:.1f}" if _ok(r) else "—"


def _ratio(a: dict | None, b: dict | None) -> str:
    """softrice / llvmpipe of the medians, and of the minima in parentheses."""
    if not (_ok(a) and _ok(b)):
        return "—"
    sa, sb = common.summarize(a["times"]), common.summarize(b["times"])
    return f"{sa['median'] / sb['median']:.2f} ({sa['min'] / sb['min']:.2f})"


def _mem(r: dict | None) -> str:
    return f"{r['peak_mb']:.0f} (+{r['peak_mb'] - r['baseline_mb']:.0f})" if _ok(r) else "—"


def speed_table(results: list[dict], size: int) -> tuple[list[str], list[list[str]]]:
    header = [
        "row", "call", "triangles", "covered px", "softrice ms", "llvmpipe ms",
        "ratio sr/gl (of min)", "sr Mtris/s", "gl Mtris/s", "sr Mpix/s", "gl Mpix/s",
        "gl upload ms",
    ]  # fmt: skip
    rows = []
    for r in results:
        sr, gl = r["softrice"], r["llvmpipe"]
        covered = (sr if _ok(sr) else gl or {}).get("covered", 0)
        upload = f"{1e3 * gl['upload_s']:.1f}" if _ok(gl) else "—"
        rows.append([
            r["row"], r["call"], f"{r['triangles']:,}", f"{covered / size**2:.0%}", _ms(sr),
            _ms(gl), _ratio(sr, gl), _rate(sr, r["triangles"]), _rate(gl, r["triangles"]),
            _rate(sr, covered), _rate(gl, covered), upload,
        ])  # fmt: skip
    return header, rows


def detail_table(results: list[dict], size: int) -> tuple[list[str], list[list[str]]]:
    header = [
        "row", "call", "sr target Mpix/s", "gl target Mpix/s", "sr peak MiB (+work)",
        "gl peak MiB (+work)", "coverage differs", "depth differs > 1e-5", "max Δdepth",
        "id differs",
    ]  # fmt: skip
    rows = []
    for r in results:
        sr, gl, check = r["softrice"], r["llvmpipe"], r.get("check")
        diffs = (
            [f"{check['coverage']:.4%}", f"{check['depth']:.4%}", f"{check['max_depth']:.2g}"]
            + [f"{check['ids']:.4%}" if "ids" in check else "—"]
            if check
            else ["—"] * 4
        )
        rates = [_rate(sr, size**2), _rate(gl, size**2), _mem(sr), _mem(gl)]
        rows.append([r["row"], r["call"], *rates, *diffs])
    return header, rows


def stage_table(results: list[dict]) -> tuple[list[str], list[list[str]]] | None:
    """Per-stage softrice times (ms, last call) when the rasterizer reports them; a stage
    that is 0 on every row (``resolve``, which now runs inside ``raster``) is left out."""
    stages = [r["softrice"].get("timings", {}) if _ok(r["softrice"]) else {} for r in results]
    names = [
        n for n in dict.fromkeys(k for s in stages for k in s) if any(s.get(n) for s in stages)
    ]
    if not names:
        return None
    rows = [
        [r["row"], r["call"], *(f"{1e3 * s[n]:.1f}" if n in s else "—" for n in names),
         _entries(r)]
        for r, s in zip(results, stages, strict=True)
    ]  # fmt: skip
    return ["row", "call", *(f"{n} ms" for n in names), "tile entries / triangle"], rows


def _entries(r: dict) -> str:
    stats = r["softrice"].get("stats", {}) if _ok(r["softrice"]) else {}
    if "tile_entries" not in stats or not r["triangles"]:
        return "—"
    return f"{stats['tile_entries'] / r['triangles']:.2f}"


def startup_table(startup: dict | None, gl_startup: float | None) -> tuple[list, list] | None:
    if startup is None:
        return None
    cold, warm = startup["cold"], startup["warm"]
    if "error" in cold:
        return ["start-up", "error"], [["softrice", cold["error"]]]

    def line(name: str, r: dict) -> list[str]:
        extra = r["import_s"] + r["first_s"] - r["steady_s"]
        cells = [r["import_s"], r["first_s"], r["steady_s"], extra]
        return [name, *(f"{v:.2f}" for v in cells)]

    header = ["start-up", "import s", "first call s", "steady call s", "import + first − steady s"]
    rows = [line("softrice, empty Numba cache", cold), line("softrice, warm Numba cache", warm)]
    if gl_startup is not None:
        rows.append(["llvmpipe context + shaders", "—", "—", "—", f"{gl_startup:.2f}"])
    return header, rows


def format_table(header: list[str], rows: list[list[str]], markdown: bool) -> str:
    if markdown:
        lines = [header, ["---"] * len(header), *rows]
        return "\n".join("| " + " | ".join(cells) + " |" for cells in lines)
    widths = [max(len(str(c)) for c in col) for col in zip(header, *rows, strict=True)]
    lines = [header, ["-" * w for w in widths], *rows]
    pad = [[str(c).rjust(w) for c, w in zip(cells, widths, strict=True)] for cells in lines]
    return "\n".join("  ".join(cells) for cells in pad)


SPEED_CAPTION = (
    "Orthographic, {s}x{s}; call depth: depth only (softrice bary=False, ids=False; llvmpipe "
    "a depth attachment alone); depth + id: softrice's default call (depth, ids, "
    "barycentrics) against llvmpipe writing gl_PrimitiveID to an R32I target too. Times "
    "are median (min–max) of {n} reps after one warm-up; ratio = softrice / llvmpipe median, "
    "in parentheses of the fastest reps (below 1: softrice faster). Mpix/s counts covered "
    "pixels. llvmpipe times clear + draw + glFinish; its buffer upload is not part of that "
    "and is listed separately."
)
DETAIL_CAPTION = (
    "Target Mpix/s = {s}² pixels per second. Peak MiB = peak RSS (VmHWM) of the row's "
    "subprocess (+work = above the peak after a one-triangle 16² draw, i.e. without the "
    "runtime itself). Differences are fractions of all pixels (coverage) and of the pixels "
    "both cover (depth, triangle id)."
)

STAGE_CAPTION = (
    "softrice stages as RasterResult.timings reports them, median ms over the timed calls "
    "(other = the rest of the call: validation, allocating the outputs)."
)


def report(results: list[dict], startup: dict | None, args: argparse.Namespace) -> None:
    sr = next((r["softrice"] for r in results if _ok(r["softrice"])), None)
    if sr:
        print(f"softrice: {sr['threads']} Numba threads, threading layer {sr['threading_layer']}")
    gl_startup = next((r["llvmpipe"]["startup_s"] for r in results if _ok(r["llvmpipe"])), None)
    tables = [
        (SPEED_CAPTION, speed_table(results, args.size)),
        (DETAIL_CAPTION, detail_table(results, args.size)),
        (STAGE_CAPTION, stage_table(results)),
        ("Start-up, sphere-20k at {s}x{s}.", startup_table(startup, gl_startup)),
    ]
    for caption, table in tables:
        if table is None:
            continue
        print()
        print(caption.format(s=args.size, n=args.reps))
        print()
        print(format_table(*table, markdown=args.markdown))
    for r in results:
        for kind in ("softrice", "llvmpipe"):
            if r[kind] is not None and "error" in r[kind]:
                print(f"\n{r['row']}: {kind} failed: {r[kind]['error']}")


# --- command line --------------------------------------------------------------------------


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="1024², 5 reps, no 1.3M sphere")
    p.add_argument("--size", type=int, help="target width = height (default 2048)")
    p.add_argument("--reps", type=int, help="timed calls after one warm-up (default 15, --quick 5)")
    p.add_argument("--rows", help=f"comma-separated subset of {','.join(common.ROWS)}")
    p.add_argument(
        "--calls", default="depth,id",
        help="comma-separated: depth (depth only) and/or id (depth + id: softrice's default "
        "call with ids and barycentrics, llvmpipe with an R32I gl_PrimitiveID target)",
    )  # fmt: skip
    p.add_argument("--call", choices=sorted(CALLS), default="depth", help=argparse.SUPPRESS)
    p.add_argument("--threads", type=int, default=common.available_threads())
    p.add_argument("--markdown", action="store_true", help="print Markdown tables")
    p.add_argument("--no-startup", action="store_true", help="skip the start-up measurement")
    p.add_argument("--worker", choices=sorted(WORKERS), help=argparse.SUPPRESS)
    p.add_argument("--stem", help=argparse.SUPPRESS)
    p.add_argument("--result", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    args.size = args.size or (1024 if args.quick else 2048)
    args.reps = args.reps or (5 if args.quick else 15)
    default_rows = common.QUICK_ROWS if args.quick else common.ROWS
    args.rows = args.rows.split(",") if args.rows else default_rows
    args.calls = args.calls.split(",")
    if [c for c in args.calls if c not in CALLS]:
        p.error(f"unknown calls {args.calls}; choose from {','.join(CALLS)}")
    unknown = [r for r in args.rows if r not in common.ROWS]
    if unknown:
        p.error(f"unknown rows {unknown}; choose from {','.join(common.ROWS)}")
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    if args.worker:
        common.write_result(args.result, WORKERS[args.worker](args))
        return
    print(f"threads: {args.threads} (NUMBA_NUM_THREADS = LP_NUM_THREADS)", flush=True)
    print(f"load average at start: {_load()}", flush=True)
    with tempfile.TemporaryDirectory(prefix="softrice-bench-") as name:
        tmp = Path(name)
        env = worker_env(tmp, args.threads)
        reason = probe_llvmpipe(tmp, args, env)
        args.llvmpipe = reason is None
        if reason:
            print(f"llvmpipe unavailable, running softrice alone: {reason}", flush=True)
        startup = None
        if not args.no_startup:
            startup = measure_startup(common.save_workload("sphere-20k", tmp), args, env)
        results = []
        for row in args.rows:
            print(f"running {row} ...", file=sys.stderr, flush=True)
            results.extend(bench_row(row, tmp, args, env))
    print(f"load average at end: {_load()}", flush=True)
    report(results, startup, args)


def _load() -> str:
    """1, 5 and 15 minute load averages (other processes on the machine disturb timings)."""
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


if __name__ == "__main__":
    main()
