"""Tests of softrice.parallel: claimed blocks cover the work exactly once on any thread count,
a slowed thread takes fewer blocks, and errors reach the caller."""

from __future__ import annotations

import sys
import time

import numba
import numpy as np
import pytest
from numba import njit

from softrice import parallel
from softrice.parallel import claim, claim_many, new_queue, run


@njit(nogil=True)
def _visit_blocks(queue, n, block, visits, worker_queue, worker):
    """Claims blocks of ``block`` items until none is left; every item counts its visits and
    records which call (numbered from a second queue) visited it."""
    me = claim(worker_queue)
    while True:
        lo = claim(queue) * block
        if lo >= n:
            return
        for i in range(lo, min(lo + block, n)):
            visits[i] += 1
            worker[i] = me


def _with_threads(n: int):
    class _Threads:
        def __enter__(self):
            self.previous = numba.get_num_threads()
            numba.set_num_threads(n)

        def __exit__(self, *exc):
            numba.set_num_threads(self.previous)

    return _Threads()


@pytest.mark.parametrize("n", [1, 7, 4097, 10_007])
@pytest.mark.parametrize("block", [1, 3, 4096])
def test_blocks_cover_every_item_exactly_once(n, block):
    for n_threads in range(1, numba.config.NUMBA_NUM_THREADS + 1):
        visits, worker = np.zeros(n, np.int64), np.full(n, -1, np.int64)
        workers = new_queue()
        with _with_threads(n_threads):
            run(_visit_blocks, n, block, visits, workers, worker)
        np.testing.assert_array_equal(visits, np.ones(n, np.int64))
        # one call per thread at most: a thread that wakes after the work is gone is not waited for
        assert 1 <= workers[0] <= n_threads
        # a block is one call's: the visiting call only changes at block boundaries
        changes = np.flatnonzero(np.diff(worker)) + 1
        assert np.all(changes % block == 0)


def test_claims_hand_out_consecutive_indices():
    @njit
    def claims(queue, k):
        out = np.empty(k, np.int64)
        for i in range(k):
            out[i] = claim(queue)
        return out

    queue = new_queue()
    queue[0] = 5
    np.testing.assert_array_equal(claims(queue, 4), [5, 6, 7, 8])
    assert queue[0] == 9


@njit(nogil=True)
def _uneven(queue, n_blocks, slow_spin, worker_queue, taken, sink):
    """Blocks cost ``slow_spin`` loop steps in the first call to start and almost nothing in
    the others, as when another program shares that thread's core."""
    me = claim(worker_queue)
    while True:
        b = claim(queue)
        if b >= n_blocks:
            return
        taken[me] += 1
        acc = 0.0
        for k in range(slow_spin if me == 0 else 1):
            acc += np.sqrt(k + b + 1.0)
        sink[me] += acc


def test_a_slow_thread_takes_fewer_blocks():
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs at least 2 Numba threads")
    taken, sink = np.zeros(2, np.int64), np.zeros(2)
    with _with_threads(2):
        run(_uneven, 64, 2_000_000, new_queue(), taken, sink)
    assert taken.sum() == 64
    # a static split would give each thread 32; the slow thread's blocks take ~10^6x longer
    assert taken[1] > 48


@njit(nogil=True)
def _fails(queue, n):
    while True:
        i = claim(queue)
        if i >= n:
            return
        if i == n - 1:
            raise ValueError("block failed")


@pytest.mark.parametrize("n_threads", [1, 2])
def test_an_error_in_any_thread_reaches_the_caller(n_threads):
    if n_threads > numba.config.NUMBA_NUM_THREADS:
        pytest.skip("needs 2 Numba threads")
    with _with_threads(n_threads), pytest.raises(ValueError, match="block failed"):
        run(_fails, 9)


def test_a_kernel_holding_the_gil_is_refused():
    @njit
    def holds_gil(queue):
        claim(queue)

    with pytest.raises(TypeError, match="nogil=True"):
        run(holds_gil)
    with pytest.raises(TypeError, match="nogil=True"):
        run(lambda queue: None)


def test_threads_follow_numba_and_are_one_inside_the_pool():
    with _with_threads(1):
        assert parallel.threads() == 1
    assert parallel.threads() == numba.get_num_threads()
    (worker,) = parallel._workers(1)
    seen = []
    worker.hand(lambda: seen.append(parallel.threads()), ())
    while worker.job is not None:  # not taken yet (wait() would withdraw it)
        time.sleep(0.001)
    assert worker.wait() is None
    assert seen == [1]


@njit(nogil=True)
def _reverse_rows_borrowed(queue, a, out):
    """Each claimed row of ``a`` written reversed into ``out`` through views of borrowed
    arrays (a row view and a reversed slice per row)."""
    a, out = parallel.borrow(a), parallel.borrow(out)
    while True:
        i = claim(queue)
        if i >= a.shape[0]:
            return
        row = a[i]
        out[i, :] = row[::-1]


@pytest.mark.parametrize("n_threads", [1, 2])
def test_borrowed_arrays_are_the_arrays_themselves(n_threads):
    """Views of a borrowed array read and write the caller's memory (odd sizes, strided and
    read-only inputs) and leave the caller's arrays intact, references and all."""
    if n_threads > numba.config.NUMBA_NUM_THREADS:
        pytest.skip("needs 2 Numba threads")
    rng = np.random.default_rng(7)
    a = rng.integers(-1000, 1000, (37, 23)).astype(np.float64)[:, ::2]  # strided
    a.flags.writeable = False
    out = np.zeros_like(a)
    with _with_threads(n_threads):
        run(_reverse_rows_borrowed, a, out)  # compiles: the compiler may keep references
        np.testing.assert_array_equal(out, a[:, ::-1])
        out[:] = 0
        before = sys.getrefcount(a), sys.getrefcount(out)
        for _ in range(3):
            run(_reverse_rows_borrowed, a, out)
    np.testing.assert_array_equal(out, a[:, ::-1])
    assert (sys.getrefcount(a), sys.getrefcount(out)) == before


@njit(nogil=True)
def _group_sums(queue, values, groups, arrivals, sums, last_seen):
    """Items claimed one by one: each writes its value, arrives at its group (item %
    groups); the group's last arrival sums the group's values, which it must see whole."""
    n = values.size
    while True:
        i = claim(queue)
        if i >= n:
            return
        values[i] = i + 1
        g = i % groups
        if parallel.arrive(arrivals, g) == -(-(n - g) // groups) - 1:
            last_seen[g] += 1
            for k in range(g, n, groups):
                sums[g] += values[k]


@pytest.mark.parametrize("n", [1, 5, 97, 5003, 200_003])
def test_the_last_arrival_of_a_group_is_one_and_sees_the_whole_group(n, monkeypatch):
    """Every thread takes part (``START_TOGETHER``), often enough that a counter updated
    without the atomic instruction would lose arrivals (it did in 3 of 5 runs at n = 5003)."""
    monkeypatch.setattr(parallel, "START_TOGETHER", True)
    groups = 7
    for n_threads in [*range(1, numba.config.NUMBA_NUM_THREADS + 1)] * 3:
        values = np.zeros(n, np.int64)
        arrivals, sums = np.zeros(groups, np.int64), np.zeros(groups, np.int64)
        last_seen = np.zeros(groups, np.int64)
        with _with_threads(n_threads):
            run(_group_sums, values, groups, arrivals, sums, last_seen)
        members = [np.arange(g, n)[::groups] + 1 for g in range(groups)]
        np.testing.assert_array_equal(arrivals, [len(m) for m in members])
        np.testing.assert_array_equal(last_seen, [int(len(m) > 0) for m in members])
        np.testing.assert_array_equal(sums, [int(m.sum()) for m in members])


def test_borrow_takes_arrays_only():
    @njit
    def borrow_a_number(x):
        return parallel.borrow(x)

    with pytest.raises(numba.TypingError):
        borrow_a_number(1.0)


def test_a_first_call_compiles_before_the_pool_starts(monkeypatch):
    """A kernel's first call is compiled (or loaded) on the calling thread before any pool
    thread gets it, so compilation never runs on (or is timed in) another thread."""
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 Numba threads")

    @njit(nogil=True)
    def fresh(queue, out):
        while True:
            i = claim(queue)
            if i >= out.size:
                return
            out[i] = 2 * i

    seen = []
    workers = parallel._workers

    class Watching:
        def __init__(self, worker):
            self.worker = worker

        def hand(self, fn, args, keep_off=-1):
            seen.append(len(fn.signatures))  # what the pool thread would find
            self.worker.hand(fn, args, keep_off)

        def wait(self):
            return self.worker.wait()

    monkeypatch.setattr(parallel, "_workers", lambda n: [Watching(w) for w in workers(n)])
    out = np.zeros(9, np.int64)
    with _with_threads(2):
        run(fresh, out)
    np.testing.assert_array_equal(out, 2 * np.arange(9))
    assert seen == [1]


@njit(nogil=True)
def _hold(queue, release):
    """Keeps its parallel call (and so the pool) busy until ``release[0]`` is set."""
    claim(queue)
    while claim_many(release, 0) == 0:  # an atomic read: it cannot be hoisted
        pass


def test_a_call_while_the_pool_is_busy_runs_alone():
    """A parallel call from another Python thread while one uses the pool runs on its own
    thread alone (one call of the kernel) and gets every item; the first call then ends."""
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 Numba threads")
    import threading

    n = 64
    release = np.zeros(1, np.int64)
    visits, worker, workers = np.zeros(n, np.int64), np.full(n, -1, np.int64), new_queue()
    with _with_threads(2):
        first = threading.Thread(target=run, args=(_hold, release))
        first.start()
        deadline = time.monotonic() + 30
        while not parallel._run_lock.locked():
            assert time.monotonic() < deadline, "the first call never took the pool"
        run(_visit_blocks, n, 1, visits, workers, worker)
        release[0] = 1
        first.join(timeout=30)
    assert not first.is_alive()
    np.testing.assert_array_equal(visits, np.ones(n, np.int64))
    assert workers[0] == 1  # ran alone
    assert not parallel._run_lock.locked()


@njit(nogil=True)
def _together(queue, arrived, out):
    """Every caller waits for the other before it claims: both threads take part."""
    claim_many(arrived, 1)
    while claim_many(arrived, 0) < 2:  # an atomic read
        pass
    while True:
        i = claim(queue)
        if i >= out.size:
            return
        out[i] += 1


def test_the_pool_keeps_no_array_of_a_finished_call(monkeypatch):
    """After a parallel call in which the pool thread took part returns, no pool thread
    holds its arrays (a frame's large temporaries must be freed when the frame drops them)."""
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 Numba threads")
    import gc
    import weakref

    monkeypatch.setattr(parallel, "START_TOGETHER", True)
    out, arrived = np.zeros(4096, np.int64), new_queue()
    with _with_threads(2):
        run(_together, arrived, out)
    assert arrived[0] == 2  # both threads ran the kernel
    np.testing.assert_array_equal(out, np.ones(4096, np.int64))
    alive = weakref.ref(out)
    del out
    gc.collect()
    assert alive() is None


def test_a_pool_thread_hands_its_error_to_the_caller(monkeypatch):
    """A job that raises on a pool thread: wait() returns the error, and run() raises an
    error a worker reports."""
    (worker,) = parallel._workers(1)

    def fails():
        raise ValueError("on the pool thread")

    worker.hand(fails, ())
    while worker.job is not None:  # taken
        time.sleep(0.001)
    error = worker.wait()
    assert isinstance(error, ValueError) and "pool thread" in str(error)
    if numba.config.NUMBA_NUM_THREADS < 2:
        return

    class Failing:
        def hand(self, fn, args, keep_off=-1):
            pass

        def wait(self):
            return ValueError("reported by a worker")

    monkeypatch.setattr(parallel, "_workers", lambda n: [Failing() for _ in range(n)])
    out = np.zeros(9, np.int64)
    with _with_threads(2), pytest.raises(ValueError, match="reported by a worker"):
        run(_visit_blocks, out.size, 1, out, new_queue(), np.full(9, -1, np.int64))
    np.testing.assert_array_equal(out, np.ones(9, np.int64))  # the caller did every block


def test_a_job_not_taken_yet_is_withdrawn_and_never_runs():
    """wait() on a job the thread has not taken returns at once and the job never runs;
    the thread then runs the next job it is handed."""
    (worker,) = parallel._workers(1)
    worker.hand(lambda: None, ())  # first let the thread take and finish a job: it is idle
    while worker.job is not None:
        time.sleep(0.001)
    assert worker.wait() is None
    ran = []
    with worker.state:  # handed, but the thread not woken yet (as hand() before its release)
        worker.job = (lambda: ran.append("first"), (), -1)
    assert worker.wait() is None  # withdrawn
    assert worker.job is None
    worker.hand(lambda: ran.append("second"), ())
    while worker.job is not None:
        time.sleep(0.001)
    assert worker.wait() is None
    assert ran == ["second"]


def test_an_interrupted_wait_still_waits_for_the_job():
    """Ctrl-C while the caller waits for a pool thread's job: the KeyboardInterrupt comes
    once the job is done, and the thread then serves the next job normally."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals reach the main thread only")
    worker = parallel._Worker()
    log = []

    def job(name, seconds):
        time.sleep(seconds)
        log.append(name)

    worker.hand(job, ("first", 0.4))
    while worker.job is not None:
        time.sleep(0.001)
    timer = threading.Timer(
        0.1, lambda: signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)
    )
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        worker.wait()
    assert log == ["first"]  # raised after the job finished, not while it ran
    worker.hand(job, ("second", 0.2))
    while worker.job is not None:
        time.sleep(0.001)
    assert worker.wait() is None
    assert log == ["first", "second"]  # waited for the second job too


def test_a_pool_thread_runs_off_the_callers_cpu():
    """The pool thread that takes a call's job may run on every allowed CPU but the one the
    caller was on (so that the scheduler cannot stack both on one core)."""
    import os

    allowed = os.sched_getaffinity(0)
    if len(allowed) < 2 or numba.config.NUMBA_NUM_THREADS < 2 or parallel._current_cpu() < 0:
        pytest.skip("needs 2 CPUs, 2 Numba threads and sched_getcpu")
    (worker,) = parallel._workers(1)
    seen = []

    def where():
        seen.append(os.sched_getaffinity(0))

    for cpu in sorted(allowed)[:2]:
        worker.hand(where, (), cpu)
        while worker.job is not None:
            time.sleep(0.001)
        assert worker.wait() is None
        assert seen[-1] == allowed - {cpu}


def test_a_pool_thread_still_running_moves_onto_the_callers_cpu(monkeypatch):
    """A pool thread still running its job ``MOVE_LATE_AFTER`` seconds after the caller began
    to wait may then run only on the caller's CPU (which the caller leaves idle while it
    waits); its next job runs off the caller's CPU again. Without the move the job below
    waits five seconds in vain and sees its CPUs unchanged."""
    import os
    import threading

    allowed = os.sched_getaffinity(0)
    if len(allowed) < 2 or parallel._current_cpu() < 0:
        pytest.skip("needs 2 CPUs and sched_getcpu")
    monkeypatch.setattr(parallel, "MOVE_LATE_AFTER", 0.01)
    worker = parallel._Worker()
    here = sorted(allowed)[0]
    seen = {}

    def late():
        deadline = time.monotonic() + 5
        while os.sched_getaffinity(0) != {here} and time.monotonic() < deadline:
            time.sleep(0.001)
        seen["late"] = os.sched_getaffinity(0), parallel._current_cpu()

    def next_job():
        seen["next"] = os.sched_getaffinity(0)

    def caller():
        os.sched_setaffinity(0, {here})  # this thread only
        for job in (late, next_job):
            worker.hand(job, (), here)
            while worker.job is not None:  # taken
                time.sleep(0.001)
            seen.setdefault("errors", []).append(worker.wait())

    thread = threading.Thread(target=caller)
    thread.start()
    thread.join(timeout=30)
    assert seen["errors"] == [None, None]
    assert seen["late"] == ({here}, here)
    assert seen["next"] == allowed - {here}
