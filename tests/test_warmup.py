"""The cold start's two compiling processes (softrice/warmup.py).

What must hold: each part is compiled only when the render needs it and its kernels are not
cached; the second process really leaves its kernels in the shared on-disk cache; after the
parts and the tiny render, the real render compiles nothing more (else the two processes
did the work twice); and nothing is left running when the first process is interrupted.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from softrice import warmup
from softrice.settings import PRESETS


def python(code: str, **env: str) -> str:
    """Run ``code`` in a fresh interpreter (its own Numba dispatchers); its stdout."""
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                         text=True, env={**os.environ, **env}, check=True)  # fmt: skip
    return out.stdout


@pytest.mark.parametrize(
    ("options", "parts"),
    [
        ({}, ["gbuffer", "pcf", "cascades"]),  # render()'s defaults: PCF, no obscurance
        (PRESETS["balanced"], ["gbuffer", "pcf", "cascades", "mbvo"]),
        (PRESETS["fast"], ["gbuffer", "pcf", "cascades", "mbvo"]),
        ({"shadow_filter": "vsm", "obscurance": "mbvo"}, ["gbuffer", "cascades", "mbvo"]),
        ({"shadow_filter": None, "obscurance": "ls"}, ["gbuffer"]),
    ],
)
def test_parts_follow_the_stages_the_render_runs(monkeypatch, options, parts):
    monkeypatch.setattr(warmup, "cached", lambda module, kernel: False)
    assert warmup.parts_to_compile(options) == parts


def test_cached_parts_are_not_compiled_again(monkeypatch):
    monkeypatch.setattr(warmup, "cached", lambda module, kernel: kernel == "_lookup")
    assert warmup.parts_to_compile(PRESETS["balanced"]) == ["gbuffer", "cascades", "mbvo"]


def test_no_second_process_when_asked_or_on_one_core(monkeypatch):
    monkeypatch.setattr(warmup, "cached", lambda module, kernel: False)
    monkeypatch.setenv("SOFTRICE_COMPILE_PROCESSES", "1")
    assert warmup.start(PRESETS["balanced"]) is None
    monkeypatch.delenv("SOFTRICE_COMPILE_PROCESSES")
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    assert warmup.start(PRESETS["balanced"]) is None


def test_an_empty_cache_is_cold_and_the_second_process_fills_it(tmp_path):
    env = {"NUMBA_CACHE_DIR": str(tmp_path)}
    probe = """
        from softrice import warmup
        print(warmup.cached("softrice.shadows.cascades", "_footprints"),
              warmup.cached("softrice.no_such_module", "kernel"))
    """
    assert python(probe, **env).split() == ["False", "True"]  # a doubt counts as cached
    record = json.dumps(warmup._settings(PRESETS["balanced"]).record())
    subprocess.run([sys.executable, "-m", "softrice.warmup", record, "cascades"],
                   env={**os.environ, **env}, check=True)  # fmt: skip
    assert python(probe, **env).split() == ["True", "True"]


def test_unknown_part_is_refused(capsys):
    assert warmup.main(["{}", "pcf", "nope"]) == 2
    assert (
        "unknown part 'nope': give some of gbuffer, pcf, cascades, mbvo" in capsys.readouterr().err
    )


SIGNATURES = """
    import json, sys
    from numba.core.registry import CPUDispatcher

    def signatures():
        return {f"{name}.{k}": sorted(map(str, v.signatures))
                for name, module in list(sys.modules.items()) if name.startswith("softrice")
                for k, v in vars(module).items() if isinstance(v, CPUDispatcher) and v.signatures}
"""


def test_after_the_parts_the_render_compiles_nothing():
    """In a fresh process: the parts and the first process's share of ``compile_first``,
    then the real render; no kernel may gain a signature in it (it would compile then)."""
    code = (
        SIGNATURES
        + """
    import softrice as sr
    from softrice import warmup

    scene = sr.builtin_scene("sushi-bar")
    for preset in ("balanced", "fast"):
        options = dict(sr.pipeline.PRESETS[preset])
        warmup.compile_parts(options, list(warmup.PARTS))
        sr.render(scene, 40, 24, **warmup._tiny(options))
        warmup._warm_here(warmup._settings(options))
        before = signatures()
        sr.render(scene, 65, 37, **options)
        new = sorted(n for n, s in signatures().items() if set(s) - set(before.get(n, ())))
        print(preset, len(before), new)
    """
    )
    lines = python(code).splitlines()
    assert [line.split(" ", 2)[0] for line in lines] == ["balanced", "fast"]
    for line in lines:
        preset, known, new = line.split(" ", 2)
        assert int(known) > 20, line  # the dispatchers were found
        assert new == "[]", f"{preset}: the render compiled {new} after the warm-up"


@pytest.mark.parametrize("preset", ["balanced", "fast"])
def test_the_two_processes_compile_disjoint_kernels(preset):
    """Each process alone, as in ``compile_first``: no kernel compiled in both (Numba
    rewrites a kernel's cache index without a lock; two processes saving one could lose an
    entry), and the G-buffer's, which both call, with the signature the first loads."""
    second = (
        SIGNATURES
        + f"""
    from softrice import warmup
    from softrice.settings import PRESETS

    warmup.compile_parts(PRESETS["{preset}"], list(warmup.PARTS))
    print(json.dumps(signatures()))
    """
    )
    first = (
        SIGNATURES
        + f"""
    import softrice as sr
    from softrice import warmup

    options = sr.pipeline.PRESETS["{preset}"]
    sr.render(sr.builtin_scene("sushi-bar"), 40, 24, **warmup._tiny(options))
    warmup._warm_here(warmup._settings(options))
    print(json.dumps(signatures()))
    """
    )
    in_second = json.loads(python(second).splitlines()[-1])
    in_first = json.loads(python(first).splitlines()[-1])
    assert "softrice.shadows.pcf._lookup" in in_second
    assert "softrice.raster._raster_tiles" in in_first
    # the one kernel both call: the G-buffer's, which the second compiles first (seconds in)
    # and the first loads from the cache ~10 s later; it must be the very same signature
    assert sorted(set(in_first) & set(in_second)) == ["softrice.gbuffer._interpolate"]
    shared = "softrice.gbuffer._interpolate"
    assert in_first[shared] == in_second[shared]


def test_every_part_names_kernels_that_exist(tmp_path):
    """A renamed kernel would read as cached (a doubt) and silently switch its part off."""
    s = warmup._settings({**PRESETS["fast"], "shadow_filter": "pcf"})
    probes = [probe for _, _, names in warmup.PARTS.values() for probe in names(s)]
    code = f"""
        import importlib
        from softrice import warmup
        for module, kernel in {probes!r}:
            dispatcher = getattr(importlib.import_module(module), kernel)
            assert dispatcher._cache is not None, kernel
            print(warmup.cached(module, kernel))
    """
    out = python(code, NUMBA_CACHE_DIR=str(tmp_path)).split()
    assert out == ["False"] * len(probes)  # an empty cache: every part cold
    assert ("softrice.obscurance.upsample", "_upsample_kernel") in probes  # the fast preset


def test_the_tiny_render_takes_any_command_line_options():
    """It keeps the rasterizer's options only: ``shadow_msaa`` needs a shadow filter."""
    options = {"shadow_filter": "vsm", "shadow_msaa": 4, "samples": 4, "threads": 1}
    assert warmup._tiny(options) == {"samples": 4, "threads": 1, "shadow_filter": None,
                                     "obscurance": None}  # fmt: skip
    warmup._settings(warmup._tiny(options))  # valid settings


def test_an_interrupted_first_render_leaves_no_process(monkeypatch):
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    sleeper.parts = ["pcf"]
    monkeypatch.setattr(warmup, "start", lambda options: sleeper)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("softrice.pipeline.render", interrupted)
    with pytest.raises(KeyboardInterrupt):
        warmup.compile_first(None, 64, 36, {})
    assert sleeper.poll() is not None  # killed and reaped


def test_a_failing_warm_up_does_not_fail_the_render(monkeypatch):
    failing = subprocess.Popen([sys.executable, "-c", "raise SystemExit(3)"])
    failing.parts = ["pcf"]
    monkeypatch.setattr(warmup, "start", lambda options: failing)

    def broken(*args, **kwargs):
        raise ValueError("not this one")

    monkeypatch.setattr("softrice.pipeline.render", broken)
    said = []
    assert warmup.compile_first(None, 64, 36, {}, said.append) is True  # it tried
    assert failing.returncode == 3
    assert said[-1].startswith("the second compiling process failed (")
