"""The round trip of an empty parallel call, median of 2000: what ``parallel.run`` costs.

    python benchmarks/parallel_cost.py

``run``: parallel.run of a kernel that claims nothing, on numba.get_num_threads() threads
(the caller is done at once, so a worker that has not woken yet is withdrawn: what an empty
call costs), and the same with ``parallel.START_TOGETHER`` (every worker wakes and runs it:
the wake-up's round trip);
``prange``: an njit(parallel=True) loop of 2 iterations; ``direct``: the kernel called on
this thread alone.
"""

import time

import numpy as np
from numba import njit, prange

from softrice import parallel
from softrice.parallel import claim


@njit(nogil=True)
def nothing(queue, out):
    while claim(queue) < 0:
        pass


@njit(parallel=True)
def two(out):
    for i in prange(2):
        out[i] = 1


out = np.zeros(2)


def together():
    """run with every pool thread taking part: the wake-up's round trip."""
    parallel.START_TOGETHER = True
    try:
        parallel.run(nothing, out)
    finally:
        parallel.START_TOGETHER = False


calls = {
    "run (a worker not woken yet is withdrawn)": lambda: parallel.run(nothing, out),
    "run, every worker taking part": together,
    "prange": lambda: two(out),
    "direct": lambda: nothing(parallel.new_queue(), out),
}
for name, call in calls.items():
    for _ in range(50):
        call()
    ts = []
    for _ in range(2000):
        t = time.perf_counter()
        call()
        ts.append(time.perf_counter() - t)
    ts.sort()
    print(f"{name}: median {1e6 * ts[1000]:.1f} us, p90 {1e6 * ts[1800]:.1f} us")
