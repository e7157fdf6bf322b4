"""Shared pieces of the benchmarks: workloads, timing statistics, memory and worker plumbing.

A *workload* is a pair of arrays ``clip`` (N, 4) float64 and ``faces`` (M, 3) int64: the
clip-space positions a renderer rasterizes. Both renderers get exactly the same arrays
(the parent process builds them once and saves them as ``.npy``; the workers load them).

This module imports neither softrice nor Numba at the top, so that a llvmpipe worker's memory
is Mesa's alone. Workers are fresh Python processes, one per (renderer, workload), so that
the peak resident set size (``VmHWM``, see :func:`peak_rss_mb`) is that one row's. They write
their results as JSON to a file (stdout stays free for warnings from Numba or Mesa).
"""

from __future__ import annotations

import contextlib
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

# Icosphere subdivision level per row name; 20 * 4**s triangles.
SPHERES = {"sphere-20k": 5, "sphere-80k": 6, "sphere-330k": 7, "sphere-1.3m": 8}
ROWS = [*SPHERES, "sushi-bar"]
QUICK_ROWS = ["sphere-20k", "sphere-80k", "sphere-330k", "sushi-bar"]


def available_threads() -> int:
    """CPUs this process may run on (what ``nproc`` prints)."""
    return len(os.sched_getaffinity(0))


# --- workloads -----------------------------------------------------------------------------


def sphere_workload(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """A unit icosphere seen orthographically down -z, filling ~70 % of the square target."""
    import trimesh

    from softrice import transforms

    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    view = transforms.look_at((0.3, 0.4, 3.0), (0.0, 0.0, 0.0))
    proj = transforms.orthographic(-1.05, 1.05, -1.05, 1.05, 1.0, 5.0)
    clip = transforms.to_clip(np.asarray(mesh.vertices, dtype=np.float64), proj @ view)
    return clip, np.asarray(mesh.faces, dtype=np.int64)


def light_basis_up(direction: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """An ``up`` for :func:`look_at` that lays the long side of the box [lo, hi] along x.

    The principal axis of the 8 box corners, projected onto the plane across the light, becomes
    light-space x, so a long scene (the sushi bar is 40x longer than wide) fills the fitted
    shadow map instead of crossing it on a diagonal.
    """
    corners = np.array(
        [[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1]) for c in (lo[2], hi[2])]
    )
    flat = corners - np.outer(corners @ direction, direction)
    flat -= flat.mean(axis=0)
    axis = np.linalg.eigh(flat.T @ flat)[1][:, -1]
    x = axis - np.dot(axis, direction) * direction
    if np.linalg.norm(x) < 1e-9:  # a cube seen along its diagonal: any x will do
        x = np.cross(direction, [1.0, 0.0, 0.0] if abs(direction[0]) < 0.9 else [0.0, 1.0, 0.0])
    return np.cross(x / np.linalg.norm(x), direction)


def light_view_projection(positions: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Orthographic light matrix fitted to the bounds of ``positions``, as for a shadow map."""
    from softrice import transforms

    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    lo, hi = positions.min(axis=0), positions.max(axis=0)
    centre, radius = (lo + hi) / 2.0, float(np.linalg.norm(hi - lo)) / 2.0 + 1e-6
    up = light_basis_up(d, lo, hi)
    view = transforms.look_at(centre - 2.0 * radius * d, centre, up)
    v = transforms.to_clip(positions, view)[:, :3]
    vlo, vhi = v.min(axis=0), v.max(axis=0)
    pad = 1e-3 * (vhi - vlo).max()
    near, far = -vhi[2] - pad, -vlo[2] + pad
    proj = transforms.orthographic(vlo[0], vhi[0], vlo[1], vhi[1], near, far)
    return proj @ view


def scene_workload(name: str) -> tuple[np.ndarray, np.ndarray]:
    """A built-in scene rendered from its light, with an orthographic fit to its bounds."""
    import softrice
    from softrice import transforms

    scene = softrice.builtin_scene(name)
    merged = scene.merged()
    positions = np.asarray(merged.positions, dtype=np.float64)
    matrix = light_view_projection(positions, scene.light.direction)
    return transforms.to_clip(positions, matrix), np.asarray(merged.faces, dtype=np.int64)


def tiny_workload() -> tuple[np.ndarray, np.ndarray]:
    """One triangle over the lower half of the target (warms a renderer up)."""
    clip = np.array([[-1.0, -1.0, 0.0, 1.0], [1.0, -1.0, 0.0, 1.0], [0.0, 1.0, 0.0, 1.0]])
    return clip, np.array([[0, 1, 2]], dtype=np.int64)


def build_workload(row: str) -> tuple[np.ndarray, np.ndarray]:
    """The clip positions and faces of one benchmark row."""
    if row in SPHERES:
        return sphere_workload(SPHERES[row])
    return scene_workload(row)


def save_workload(row: str, directory: Path) -> Path:
    """Build ``row`` and store it as ``<row>.clip.npy`` / ``<row>.faces.npy``; returns the stem."""
    stem = directory / row
    clip, faces = build_workload(row)
    np.save(f"{stem}.clip.npy", clip)
    np.save(f"{stem}.faces.npy", faces)
    return stem


def load_workload(stem: str | Path) -> tuple[np.ndarray, np.ndarray]:
    return np.load(f"{stem}.clip.npy"), np.load(f"{stem}.faces.npy")


# --- timing and memory ---------------------------------------------------------------------


def time_reps(fn: Callable[[], object], reps: int, warmup: int = 1) -> list[float]:
    """Wall-clock seconds of ``reps`` calls of ``fn`` after ``warmup`` untimed calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return times


@contextlib.contextmanager
def compile_spans() -> Iterator[list[tuple[float, float, str, str]]]:
    """Every Numba compilation while the block runs, as ``(start, end, kernel, signature)``
    in CPU seconds of the compiling thread (``time.thread_time``: the load hardly moves it);
    ``kernel`` is ``module.qualname``. The list is filled as the block runs."""
    from numba.core import event

    spans: list[tuple[float, float, str, str]] = []
    opened: dict[int, float] = {}

    class Recorder(event.Listener):
        def on_start(self, ev):
            opened[id(ev.data)] = time.thread_time()

        def on_end(self, ev):
            t = time.thread_time()
            d = ev.data["dispatcher"]
            name = f"{d.py_func.__module__}.{d.py_func.__qualname__}"
            spans.append((opened.pop(id(ev.data)), t, name, str(ev.data["args"])))

    with event.install_listener("numba:compile", Recorder()):
        yield spans


def own_seconds(span: tuple, spans: list[tuple]) -> float:
    """A compilation's own time: its span minus the spans of the compilations directly
    inside it (the kernels and library functions it compiled on the way)."""
    start, end = span[0], span[1]
    inside = [sp for sp in spans if start < sp[0] and sp[1] < end]
    direct = [a for a in inside if not any(b[0] < a[0] and a[1] < b[1] for b in inside)]
    return end - start - sum(e - s for s, e, *_ in direct)


def summarize(times: list[float]) -> dict[str, float]:
    """Median, min and max of a list of seconds."""
    return {"median": statistics.median(times), "min": min(times), "max": max(times)}


def peak_rss_mb() -> float:
    """Peak resident set size of this process so far, in MiB.

    Linux's ``VmHWM`` (``/proc/self/status``) when available: ``getrusage().ru_maxrss`` of a
    freshly exec'd worker is at least the RSS its parent had when it forked (the high-water
    mark survives ``fork`` + ``exec``), so it would count the parent's workload arrays.
    """
    status = Path("/proc/self/status")
    if status.exists():
        for line in status.read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def thread_count(prefix: str) -> int:
    """Threads of this process whose name starts with ``prefix`` (llvmpipe's: "llvmpipe-")."""
    names = [Path(f"/proc/self/task/{t}/comm").read_text() for t in os.listdir("/proc/self/task")]
    return sum(name.startswith(prefix) for name in names)


# --- worker plumbing -----------------------------------------------------------------------


def run_worker(script: Path, args: list[str], env: dict[str, str], timeout: float) -> dict:
    """Run ``script --worker ...`` in a fresh interpreter; return its JSON result.

    On failure the result is ``{"error": "..."}`` with the tail of stderr.
    """
    out = Path(env["SOFTRICE_BENCH_TMP"]) / f"result-{time.monotonic_ns()}.json"
    cmd = [sys.executable, str(script), *args, "--result", str(out)]
    try:
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"error": f"timed out after {timeout:.0f} s"}
    if proc.returncode != 0 or not out.exists():
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:]
        return {"error": " | ".join(tail) or f"exit code {proc.returncode}"}
    return json.loads(out.read_text())


def write_result(path: str, result: dict) -> None:
    Path(path).write_text(json.dumps(result))


# --- reporting (shared by shadows.py and filterable.py) ---------------------------------


def cpu_model() -> str:
    from softrice.tools.tradeoff import cpu_model as model  # one definition, shared with tradeoff

    return model()


def load_average() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def format_table(head: list[str], body: list[list[str]], markdown: bool) -> str:
    if markdown:
        lines = [head, ["---"] * len(head), *body]
        return "\n".join("| " + " | ".join(cells) + " |" for cells in lines)
    widths = [max(len(row[i]) for row in [head, *body]) for i in range(len(head))]
    lines = [head, ["-" * w for w in widths], *body]
    return "\n".join("  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in lines)


def ratio(value: float, base: float) -> str:
    return f"{value / base:.2f}" if base > 0 and np.isfinite(value) else "—"


def same_view(a, b) -> bool:
    """Do two frames have bit-identical G-buffers (so one ground truth serves both)?"""
    ga, gb = a.gbuffer, b.gbuffer
    return (
        np.array_equal(ga.position, gb.position, equal_nan=True)
        and np.array_equal(ga.normal, gb.normal, equal_nan=True)
        and np.array_equal(ga.triangle, gb.triangle)
    )
