"""Test-suite settings.

Hypothesis draws its examples from a fixed seed by default ("repeatable"), so a CI run and a
developer's run test the same cases and a failure reproduces. To search for new
counterexamples, run ``HYPOTHESIS_PROFILE=explore python -m pytest``: random examples, more
of them, with the example database kept between runs.
"""

from __future__ import annotations

import os

import numba
import pytest
from hypothesis import settings

settings.register_profile("repeatable", derandomize=True, database=None)
settings.register_profile("explore", max_examples=500)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))


@pytest.fixture
def at_threads():
    """``at_threads(n, fn, *args, **kwargs)``: ``fn``'s result with Numba's thread count set
    to ``n`` (which ``softrice.parallel.run`` uses) and every pool thread taking its job
    before the caller starts (``parallel.START_TOGETHER``), restored afterwards."""

    from softrice import parallel

    def call(n, fn, *args, **kwargs):
        previous, together = numba.get_num_threads(), parallel.START_TOGETHER
        numba.set_num_threads(n)
        parallel.START_TOGETHER = True  # every thread takes part, also on small inputs
        try:
            return fn(*args, **kwargs)
        finally:
            numba.set_num_threads(previous)
            parallel.START_TOGETHER = together

    return call
