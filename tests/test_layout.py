"""The package layout: moved modules keep their old import paths (the public API contract)."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import softrice

MOVED = {
    **{
        f"softrice.{m}": f"softrice.shadows.{m}"
        for m in (
            "lightspace",
            "splits",
            "reduce",
            "cascades",
            "pcf",
            "vsm",
            "msm",
            "filtering",
            "filterable",
        )
    },
    "softrice.cli": "softrice.tools.cli",
    "softrice.tradeoff": "softrice.tools.tradeoff",
    "softrice.llvmpipe": "softrice.tools.llvmpipe",
}


@pytest.mark.parametrize(("old", "new"), sorted(MOVED.items()))
def test_old_import_path_is_the_same_module(old, new):
    assert importlib.import_module(old) is importlib.import_module(new)
    assert importlib.import_module(new).__spec__.name == new


def test_from_import_of_old_names_in_a_fresh_interpreter():
    code = (
        "from softrice.msm import hamburger\n"
        "from softrice import tradeoff, cli\n"
        "import softrice.cascades as c, softrice.shadows.cascades as d\n"
        "from softrice.scene import load_scene\n"
        "from softrice.reference import exhaustive_obscurance, ray_traced_visibility\n"
        "assert c is d and cli.__name__ == 'softrice.tools.cli'\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "ok"


def test_public_modules_are_attributes_of_the_package():
    for name in ("msm", "vsm", "pcf", "cascades", "splits", "reduce", "lightspace", "reference"):
        assert getattr(softrice, name).__name__.endswith(name)


def test_unknown_old_name_still_fails():
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("softrice.no_such_module")


def test_every_subpackage_is_listed_for_installation():
    """pyproject.toml lists packages by name, so ``pip install .`` (not ``-e``) ships only those."""
    root = Path(__file__).resolve().parents[1]
    listed = set(
        tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    found = {
        ".".join(init.parent.relative_to(root).parts)
        for init in (root / "softrice").rglob("__init__.py")
    }
    assert found - listed == set()


@pytest.mark.parametrize(("given", "expected"), [(None, "False"), ("1", "True")])
def test_import_turns_numpy_huge_pages_off_unless_the_user_chose(given, expected):
    env = {k: v for k, v in os.environ.items() if k != "NUMPY_MADVISE_HUGEPAGE"}
    if given is not None:
        env["NUMPY_MADVISE_HUGEPAGE"] = given
    code = ("import softrice, numpy._core.multiarray as m, os; "
            "print(m._get_madvise_hugepage(), os.environ['OPENBLAS_NUM_THREADS'])")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.split() == [expected, env.get("OPENBLAS_NUM_THREADS", "1")], out.stderr


@pytest.mark.skipif(sys.platform != "linux", reason="glibc's allocator")
@pytest.mark.parametrize(("setting", "faults_at_most"), [(None, 1_000), ("0", None)])
def test_import_lets_a_freed_large_array_be_reused(setting, faults_at_most):
    """A 40 MB array allocated again after it was freed: from the heap it needs no page faults;
    as glibc's own fresh mapping (SOFTRICE_MALLOC_REUSE=0) it faults every 4 kB page again."""
    env = {k: v for k, v in os.environ.items() if k != "SOFTRICE_MALLOC_REUSE"}
    if setting is not None:
        env["SOFTRICE_MALLOC_REUSE"] = setting
    code = ("import softrice, numpy as np, resource\n"
            "a = np.ones(5_000_000); del a\n"
            "f = resource.getrusage(resource.RUSAGE_SELF).ru_minflt\n"
            "a = np.ones(5_000_000)\n"
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f)")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    faults = int(out.stdout.strip() or -1)
    if faults_at_most is None:
        assert faults >= 5_000, out.stderr  # 9,766 pages of 4 kB, touched afresh
    else:
        assert 0 <= faults <= faults_at_most, out.stderr
