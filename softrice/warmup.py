"""Compile a first render's Numba kernels on two processes instead of one.

On an empty Numba cache the first ``softrice render`` spends most of its time compiling:
~23 s CPU for ~75 kernels, one after another, because Numba compiles under one lock per
process. Four parts call none of the rasterizer's kernels: the G-buffer's interpolation
(``gbuffer.py``), the PCF lookup (``shadows/pcf.py``), the shadow fit
(``shadows/cascades.py`` and ``reduce.py``: the partitions' light-space bounds, the casters'
boxes, culling and renumbering) and MBVO (``obscurance/mbvo.py``, its summed-area tables and
moment kernels). So while this process compiles the rasterizer's kernels (a tiny render
without shadows and obscurance), a second Python process compiles those parts (the same
public functions on a tiny made-up input) and writes them into the same on-disk cache. This
process waits for it, then renders: the later stages load their kernels from the cache.
Nothing compiles in the background of a render and nothing is left running: the render
starts once both processes are done. The compile's CPU time is spread over two cores, a
little more of it than in one process (each imports softrice; benchmarks/RESULTS.md, "Issue
15, third pass").

A part is compiled only if the render needs it (its stage is on) and its kernels are not
cached yet. ``python -m softrice.warmup '<settings JSON>' gbuffer pcf cascades mbvo`` is the second
process; ``SOFTRICE_COMPILE_PROCESSES=1`` keeps everything in one. The signatures a part
compiles must be those the render calls: ``tests/test_warmup.py`` renders after the parts
and checks that nothing more was compiled.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Callable, Mapping
from types import SimpleNamespace

import numpy as np

#: The size of the warm-up calls' tiny view depth (a tilted floor, a box on it and an empty
#: corner): what is compiled depends on the arguments' types, not on their values.
_WARM_SIZE = (19, 33)


def _warm_depth() -> np.ndarray:
    h, w = _WARM_SIZE
    depth = np.repeat(4.0 + 0.2 * np.arange(h, dtype=np.float32)[:, None], w, axis=1)
    depth[5:12, 10:20] -= 1.0  # a box nearer than the floor: depth edges
    depth[:3, :4] = np.nan  # no surface
    return depth.astype(np.float32)


def _settings(options: Mapping[str, object]):
    from softrice.pipeline import _settings

    options = dict(options)
    bias = options.pop("bias", None)
    return _settings(options, bias)


def _warm_gbuffer(s) -> None:
    """``gbuffer.gbuffer_at`` as ``build_gbuffer`` calls it (a merged scene's read-only
    arrays, the rasterizer's writable ids and barycentrics)."""
    from softrice.gbuffer import gbuffer_at
    from softrice.scene import merge_meshes
    from softrice.scenes.primitives import plane

    h, w = _WARM_SIZE
    triangle = np.where(np.isnan(_warm_depth()), -1, 0).astype(np.int32)
    bary = np.full((h, w, 3), 1 / 3, np.float32)
    eye = np.zeros(3)
    eye.flags.writeable = False  # as a camera's position (a read-only array is its own type)
    gbuffer_at(triangle, bary, np.full((h, w), 0.5, np.float32), merge_meshes([plane(2.0)]),
               np.eye(4), eye)  # fmt: skip


def _warm_pcf(s) -> None:
    """``pcf.shadow_visibility`` as the shadow stage calls it (``cascade_visibility``)."""
    from softrice.shadows.pcf import shadow_visibility

    h, w = _WARM_SIZE
    depth = _warm_depth()
    position = np.stack([np.tile(np.linspace(-1, 1, w), (h, 1)), depth * 0.1,
                         np.repeat(np.linspace(-1, 1, h), w).reshape(h, w)], axis=-1)  # fmt: skip
    normal = np.zeros((h, w, 3), np.float32)
    normal[..., 1] = 1.0
    cascade = np.where(np.isnan(depth), -1, (np.arange(w) * 3 // w)[None, :]).astype(np.int8)
    c, size = 3, 16
    matrices = np.repeat(np.eye(4)[None], c, axis=0)
    maps = np.full((c, size, size), 0.5, np.float32)
    texel, depth_range = np.full(c, 0.1), np.full(c, 4.0)
    sh = s.shadows
    shadow_visibility(
        position.astype(np.float32), normal, cascade, matrices, maps, texel, depth_range,
        np.array([0.3, -1.0, 0.2]), sh.shadow_filter, kernel=sh.pcf_kernel,
        radius=sh.pcf_radius, taps=sh.pcf_taps, bias=sh.bias, seed=sh.seed, tap=sh.pcf_tap,
        radius_m=sh.pcf_radius_m, basis=np.eye(3), shear=(0.1, -0.2),
    )  # fmt: skip


def _warm_cascades(s) -> None:
    """The shadow fit's kernels as ``cascades.build_cascades`` calls them: the partitions'
    bounds (``reduce.partition_bounds``), each pixel's cascade, the auto size's footprints,
    the faces' light-space boxes, caster culling and renumbering."""
    from softrice.shadows import cascades
    from softrice.shadows.reduce import partition_bounds

    depth = _warm_depth()
    light = np.stack([depth, depth * 0.5, -depth], axis=-1).astype(np.float64)
    index = cascades._pixel_index(depth, np.array([3.0, 4.5, 6.0, 9.0]))
    partition_bounds(light, index, 3)
    box = (np.full(3, -9.0), np.full(3, 9.0))
    cascades.auto_shadow_size(light, index, [box] * 3)
    points, faces = light.reshape(-1, 3), np.array([[0, 1, 2], [2, 3, 40], [5, 6, 7]])
    faces.flags.writeable = False  # as a scene's (a read-only array is another signature)
    lo, hi = cascades.triangle_boxes(points, faces)
    cascades.cull_casters(lo, hi, *box)
    cascades.caster_vertices(faces, len(points))


def _warm_mbvo(s) -> None:
    """The pipeline's obscurance stage on a tiny G-buffer (MBVO and the remap)."""
    from softrice.pipeline import _obscurance_stage

    depth = _warm_depth()
    gbuffer = SimpleNamespace(view_depth=depth, mask=~np.isnan(depth))
    scene = SimpleNamespace(camera=SimpleNamespace(fov_y=60.0))  # degrees
    _obscurance_stage(scene, gbuffer, s.obscurance, {}, lambda message: None)


#: part name -> (does a render with these settings need it?, the call that compiles it,
#: the kernels (module, name) whose cache entries tell whether it is compiled already).
PARTS: dict[str, tuple[Callable, Callable, Callable]] = {
    # first: the first process's tiny render needs it after the rasterizer's ~11 s
    "gbuffer": (
        lambda s: True,
        _warm_gbuffer,
        lambda s: [("softrice.gbuffer", "_interpolate")],
    ),
    "pcf": (
        lambda s: s.shadows.shadow_filter is not None and not s.shadows.moments,
        _warm_pcf,
        lambda s: [("softrice.shadows.pcf", "_lookup")],
    ),
    "cascades": (
        lambda s: s.shadows.shadow_filter is not None,
        _warm_cascades,
        lambda s: [("softrice.shadows.cascades", "_footprints")],
    ),
    "mbvo": (
        lambda s: s.obscurance.obscurance == "mbvo",
        _warm_mbvo,
        lambda s: (
            [("softrice.obscurance.mbvo", "_expectation")]
            + [("softrice.obscurance.upsample", "_upsample_kernel")]
            * (s.obscurance.obscurance_scale > 1)
        ),
    ),
}


def cached(module: str, kernel: str) -> bool:
    """Whether Numba's on-disk cache holds a compiled ``module.kernel`` for the current
    source (False for an empty or stale cache; True if the cache cannot be read, so that a
    doubt never starts a second process)."""
    import importlib

    try:
        dispatcher = getattr(importlib.import_module(module), kernel)
        return bool(dispatcher._cache._cache_file._load_index())
    except Exception:  # Numba's cache internals: any surprise means "do not bother"
        return True


def parts_to_compile(options: Mapping[str, object]) -> list[str]:
    """The parts a render with ``options`` (``render``'s keyword arguments) needs whose
    kernels are not cached yet.

    Examples
    --------
    Without shadows and obscurance at most the G-buffer's part is left (none once cached):

    >>> set(parts_to_compile({"shadow_filter": None, "obscurance": None})) <= {"gbuffer"}
    True
    """
    return _parts(_settings(options))


def _parts(s) -> list[str]:
    return [name for name, (needed, _, probes) in PARTS.items()
            if needed(s) and not all(cached(*probe) for probe in probes(s))]  # fmt: skip


def compile_parts(options: Mapping[str, object], parts: list[str]) -> None:
    """Compile ``parts`` (names of :data:`PARTS`) for a render with ``options`` here."""
    s = _settings(options)
    for name in parts:
        PARTS[name][1](s)


def start(options: Mapping[str, object]) -> subprocess.Popen | None:
    """Start the second process for the parts a render with ``options`` still needs; None
    if there are none, the machine has one core, or ``SOFTRICE_COMPILE_PROCESSES=1``. The
    process's ``parts`` attribute names the parts it compiles."""
    if os.environ.get("SOFTRICE_COMPILE_PROCESSES", "2") == "1" or (os.cpu_count() or 1) < 2:
        return None
    s = _settings(options)
    parts = _parts(s)
    if not parts:
        return None
    command = [sys.executable, "-m", "softrice.warmup", json.dumps(s.record()), *parts]
    errors = tempfile.TemporaryFile()  # its last line is shown if it fails
    try:
        second = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=errors)
    except OSError:  # no second process: this one compiles everything, as before
        errors.close()
        return None
    second.parts = parts
    return second


def compile_first(
    scene,
    width: int,
    height: int,
    options: Mapping[str, object],
    progress: Callable[[str], None] | None = None,
) -> bool:
    """Before a render on a cold cache: compile its kernels on two processes; True if it
    did, False (and nothing done) when the later stages' kernels are cached already.

    Starts the second process (:func:`start`), compiles the rasterizer's and shading's
    kernels here with a tiny render of ``scene`` without shadows and obscurance (and, with
    shadows, the G-buffer samples' transform into light space), and waits for the second
    process. The two compile disjoint sets of kernels (``tests/test_warmup.py``; Numba
    updates a kernel's cache index without a lock): the G-buffer's, which both call, the
    second compiles first and the first loads it from the cache ~10 s later. Neither can
    fail the render: if one fails, the render compiles what is missing itself (and reports
    its own errors). ``progress`` gets one line saying what runs where, and one if the
    second process failed.
    """
    from softrice.pipeline import render

    second = start(options)
    if second is None:
        return False
    say = progress or (lambda message: None)
    say(f"compiling on two processes: the rasterizer here, {' and '.join(second.parts)} "
        "in a second one")  # fmt: skip
    try:
        try:
            render(scene, min(width, 40), min(height, 24), **_tiny(options))
            _warm_here(_settings(options))
        except Exception:  # the real render reports its own errors
            pass
        if second.wait() != 0:
            say(f"the second compiling process failed ({_last_line(second.stderr)}); the "
                "render compiles what it did not")  # fmt: skip
    finally:
        if second.poll() is None:  # interrupted: leave nothing running
            second.kill()
            second.wait()
        if second.stderr is not None:
            second.stderr.close()
    return True


def _tiny(options: Mapping[str, object]) -> dict[str, object]:
    """The options of the tiny render: the rasterizer's (camera samples, threads), without
    shadows and obscurance (the others may need a shadow filter, e.g. ``shadow_msaa``)."""
    kept = {k: options[k] for k in ("samples", "threads") if k in options}
    return {**kept, "shadow_filter": None, "obscurance": None}


def _warm_here(s) -> None:
    """The two kernels of the shadow stage this process compiles, each a second signature
    of one the tiny render compiled (so both in one process): the G-buffer's float32
    samples into light space (``cascades._apply``; the camera's clip coordinates are
    float64) and the check of the shadow maps' int32 faces (``raster._validate_geometry``;
    the camera's merged faces are int64)."""
    if s.shadows.shadow_filter is None:
        return
    from softrice import raster
    from softrice.shadows import cascades

    samples = np.zeros((4, 3), np.float32)
    samples.flags.writeable = False  # as the G-buffer's
    cascades._apply(np.eye(4), samples)
    raster._validate_geometry(np.zeros((3, 4)), np.zeros((1, 3), np.int32))


def _last_line(stream) -> str:
    if stream is None:
        return "no message"
    stream.seek(0)
    lines = stream.read().decode(errors="replace").strip().splitlines()
    return lines[-1] if lines else "no message"


def main(argv: list[str]) -> int:
    """``python -m softrice.warmup SETTINGS_JSON PART...`` (the second process)."""
    options, parts = json.loads(argv[0]), argv[1:]
    unknown = [p for p in parts if p not in PARTS]
    if unknown:
        print(f"softrice.warmup: unknown part {unknown[0]!r}: give some of {', '.join(PARTS)}",
              file=sys.stderr)  # fmt: skip
        return 2
    compile_parts(options, parts)
    return 0


if __name__ == "__main__":  # ``-m`` imports the package first: its defaults hold
    sys.exit(main(sys.argv[1:]))
