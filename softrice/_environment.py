"""The environment settings ``import softrice`` makes before NumPy and Numba start.

Importing this module applies them (``softrice/__init__.py`` imports it first). Each is a
default: a variable the user has set stays as it is.

- ``OPENBLAS_NUM_THREADS=1``: softrice asks BLAS only for tall, thin products (N x 3 vertices
  times a 3 x 3 matrix), where OpenBLAS's threads spin-wait and compete with Numba's: ~10x
  the CPU time of one thread for the same bits (``benchmarks/startup.py``).
- ``NUMPY_MADVISE_HUGEPAGE=0``: NumPy asks the kernel for transparent huge pages on large
  arrays; where the kernel then compacts memory on the page fault (THP defrag "madvise", as
  on this project's machine), a frame's fresh temporaries stall: MBVO in the balanced frame
  took 0.29-0.31 s with them and 0.21-0.22 s without (``NUMPY_MADVISE_HUGEPAGE=1`` or ``=0
  python benchmarks/render.py --quick``; benchmarks/RESULTS.md, "Issue 15, second pass").

Both take effect only if NumPy is not imported yet. And always:

- ``OMP_WAIT_POLICY=PASSIVE``: Numba's OpenMP threads sleep when idle instead of spinning:
  with other work on the cores, spinning threads take CPU the frame's own threads need (a
  frame under load: median 13.9 s passive, 18.4 s default, 22.5 s active;
  benchmarks/RESULTS.md, "Under load").
"""

from __future__ import annotations

import os
import sys

BEFORE_NUMPY = {"OPENBLAS_NUM_THREADS": "1", "NUMPY_MADVISE_HUGEPAGE": "0"}
ALWAYS = {"OMP_WAIT_POLICY": "PASSIVE"}


def apply() -> None:
    """Set the defaults above that the environment does not set yet.

    Examples
    --------
    >>> apply()
    >>> os.environ["OMP_WAIT_POLICY"] in ("PASSIVE", "passive", "ACTIVE", "active")
    True
    """
    settings = {**BEFORE_NUMPY, **ALWAYS} if "numpy" not in sys.modules else ALWAYS
    for name, value in settings.items():
        os.environ.setdefault(name, value)


apply()
