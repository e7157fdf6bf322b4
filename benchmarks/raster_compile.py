"""Cold compile of the rasterizer: CPU seconds per kernel of ``raster.warm_up()``.

Usage::

    python benchmarks/raster_compile.py [--raster PATH] [--markdown]

A child process with an empty ``NUMBA_CACHE_DIR`` imports the rasterizer (``softrice.raster``,
or the file given with ``--raster``, e.g. an older version from ``git show``) and runs its
``warm_up()`` with every ``numba:compile`` event recorded. Times are the CPU seconds of the
compiling thread (``time.thread_time``), so the load of other processes hardly matters. A
kernel's "own" seconds exclude the functions compiled inside it; "library" seconds are the
Numba library functions (``np.zeros``, error formatting, ...) compiled on its behalf.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import common  # noqa: E402


def child(path: str | None) -> None:
    if path:
        spec = importlib.util.spec_from_file_location("raster_under_test", path)
        raster = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = raster
        spec.loader.exec_module(raster)
    else:
        from softrice import raster
    ours = raster.__name__
    with common.compile_spans() as spans:
        c0 = time.thread_time()
        raster.warm_up()
        total = time.thread_time() - c0
    rows, detail = {}, []
    for span in spans:
        start, end, name, sig = span
        own = common.own_seconds(span, spans)
        owners = [sp for sp in spans if sp[0] <= start and end <= sp[1] and sp[2].startswith(ours)]
        owner = min(owners, key=lambda sp: sp[1] - sp[0])[2] if owners else name
        row = rows.setdefault(owner.removeprefix(ours + "."), [set(), 0.0, 0.0])
        if name == owner:
            row[0].add(sig)
            row[1] += own
        else:
            row[2] += own
        detail.append((name, sig, own))
    rows = {k: [len(v[0]), v[1], v[2]] for k, v in rows.items()}
    print(json.dumps({"total": total, "rows": rows, "detail": detail}))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--raster", help="path of a raster.py to profile instead of softrice.raster")
    p.add_argument("--markdown", action="store_true")
    p.add_argument("--detail", action="store_true", help="every compilation, own seconds")
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.child:
        child(args.raster)
        return
    with tempfile.TemporaryDirectory(prefix="softrice-numba-cache-") as cache:
        cmd = [sys.executable, __file__, "--child"] + (
            ["--raster", args.raster] if args.raster else []
        )
        out = subprocess.run(cmd, env={**os.environ, "NUMBA_CACHE_DIR": cache}, check=True,
                             capture_output=True, text=True).stdout  # fmt: skip
    data = json.loads(out.strip().splitlines()[-1])
    rows = sorted(data["rows"].items(), key=lambda kv: -(kv[1][1] + kv[1][2]))
    sep, end = (" | ", " |") if args.markdown else ("  ", "")
    head = ["kernel", "signatures", "own s", "library s", "total s"]
    print(("| " if args.markdown else "") + sep.join(head) + end)
    if args.markdown:
        print("| " + " | ".join("---" for _ in head) + " |")
    for name, (n_sig, own, lib) in rows:
        cells = [name, str(n_sig), f"{own:.2f}", f"{lib:.2f}", f"{own + lib:.2f}"]
        print(("| " if args.markdown else "") + sep.join(cells) + end)
    compiled = sum(own + lib for _, (_, own, lib) in rows)
    if args.detail:
        for name, sig, own in sorted(data["detail"], key=lambda r: -r[2]):
            print(f"{own:6.2f}  {name}  {sig[:150]}")
    print(f"warm_up: {data['total']:.2f} s CPU of the main thread, compiling {compiled:.2f} s")


if __name__ == "__main__":
    main()
