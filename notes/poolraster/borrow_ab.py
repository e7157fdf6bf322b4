"""Scratch (poolraster): the resolve's barycentric pass three ways, one thread, in one process.

    python notes/poolraster/borrow_ab.py sphere-80k     # from the repository root

- ``prange``: the loop over rows as main had it (a prange gufunc: its body gets arrays
  without reference counts);
- ``serial``: the same loop in a plain serial kernel: every pixel run's views and the inlined
  ``_bary_run``'s array arguments update reference counts (atomic adds);
- ``borrowed``: the serial kernel borrowing its arrays on entry (``parallel.borrow``).
Prints the minimum thread CPU ms of 15 alternating calls; all three give the same bits.
"""

import sys
import time

sys.path.insert(0, "benchmarks")
import common  # noqa: E402
import numba  # noqa: E402
import numpy as np  # noqa: E402
from numba import njit, prange  # noqa: E402

from softrice import raster as R  # noqa: E402
from softrice.parallel import borrow  # noqa: E402
from softrice.raster import _bary_run  # noqa: E402


def _rows(sub_id, faces, clip_v, fx, fy, fq, vb, ox0, oy0, bary):
    """The resolve's barycentrics (prange is range outside a parallel=True kernel)."""
    width = sub_id.shape[2]
    for row in prange(sub_id.shape[1]):
        row_bary = bary[row]
        col = 0
        while col < width:
            s = sub_id[0, row, col]
            end = col + 1
            while end < width and sub_id[0, row, end] == s:
                end += 1
            if s < 0:
                row_bary[col:end] = np.nan
            else:
                _bary_run(s, row, col, end, faces, clip_v, fx, fy, fq, vb, ox0, oy0, row_bary)
            col = end


with_prange = njit(parallel=True, error_model="numpy")(_rows)
serial = njit(nogil=True, error_model="numpy")(_rows)
_inner = njit(error_model="numpy", inline="always")(_rows)


@njit(nogil=True, error_model="numpy")
def borrowed(sub_id, faces, clip_v, fx, fy, fq, vb, ox0, oy0, bary):
    sub_id, faces, clip_v, fx = borrow(sub_id), borrow(faces), borrow(clip_v), borrow(fx)
    fy, fq, vb, bary = borrow(fy), borrow(fq), borrow(vb), borrow(bary)
    _inner(sub_id, faces, clip_v, fx, fy, fq, vb, ox0, oy0, bary)


row = sys.argv[1] if len(sys.argv) > 1 else "sphere-80k"
size = 1024
numba.set_num_threads(1)
clip, faces = R._validate_geometry(*common.build_workload(row))
st = R._prepare(clip, faces, size, size, 1, "none")
depth, sub_id, _, bary = R._targets(None, size, size, 1, True, True, len(st.clip_v) > 0)
R._run_tiles(st, size, size, depth, sub_id, np.zeros((0, 0, 0), np.int32))
args = (sub_id, st.faces, st.clip_v, st.fx, st.fy, st.fq, st.vb, st.ox[0], st.oy[0], bary)
kernels = {"prange": with_prange, "serial": serial, "borrowed": borrowed}
reference = None
for f in kernels.values():
    f(*args)
    reference = bary.copy() if reference is None else reference
    assert np.array_equal(reference, bary, equal_nan=True)
times = {k: [] for k in kernels}
for _ in range(15):
    for k, f in kernels.items():
        t = time.thread_time()
        f(*args)
        times[k].append(time.thread_time() - t)
print(row, {k: round(1e3 * min(v), 2) for k, v in times.items()}, "ms; load", common.load_average())
