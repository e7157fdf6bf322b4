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


def _taken(worker) -> None:
    """Wait until the pool thread ``worker`` has taken the job handed to it (a wait() before
    then would withdraw it)."""
    while worker.job is not None:
        time.sleep(0.001)


def _interrupt_main_thread_after(seconds: float):
    """Ctrl-C to the main thread in ``seconds``, from a timer thread."""
    import signal
    import threading

    timer = threading.Timer(
        seconds, lambda: signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)
    )
    timer.start()
    return timer


def test_threads_follow_numba_and_are_one_inside_the_pool():
    with _with_threads(1):
        assert parallel.threads() == 1
    assert parallel.threads() == numba.get_num_threads()
    (worker,) = parallel._workers(1)
    seen = []
    worker.hand(lambda: seen.append(parallel.threads()), ())
    _taken(worker)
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

        def wait(self, patience=None):
            return self.worker.wait(patience)

        @property
        def moved_by_wait(self):
            return self.worker.moved_by_wait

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
    _taken(worker)
    error = worker.wait()
    assert isinstance(error, ValueError) and "pool thread" in str(error)
    if numba.config.NUMBA_NUM_THREADS < 2:
        return

    class Failing:
        moved_by_wait = False

        def hand(self, fn, args, keep_off=-1):
            pass

        def wait(self, patience=None):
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
    _taken(worker)
    assert worker.wait() is None
    ran = []
    with worker.state:  # handed, but the thread not woken yet (as hand() before its release)
        worker.job = (lambda: ran.append("first"), (), -1)
    assert worker.wait() is None  # withdrawn
    assert worker.job is None
    worker.hand(lambda: ran.append("second"), ())
    _taken(worker)
    assert worker.wait() is None
    assert ran == ["second"]


def test_an_interrupted_wait_still_waits_for_the_job():
    """Ctrl-C while the caller waits for a pool thread's job: the KeyboardInterrupt comes
    once the job is done, and the thread then serves the next job normally."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals reach the main thread only")
    worker = parallel._Worker()
    log = []

    def job(name, seconds):
        time.sleep(seconds)
        log.append(name)

    worker.hand(job, ("first", 0.4))
    _taken(worker)
    _interrupt_main_thread_after(0.1)
    with pytest.raises(KeyboardInterrupt):
        worker.wait()
    assert log == ["first"]  # raised after the job finished, not while it ran
    worker.hand(job, ("second", 0.2))
    _taken(worker)
    assert worker.wait() is None
    assert log == ["first", "second"]  # waited for the second job too


def _cpu_masks() -> set[int]:
    """This process's CPUs; skips the test where CPU masks or sched_getcpu are missing or
    there is a single CPU."""
    import os

    if not hasattr(os, "sched_getaffinity") or parallel._current_cpu() < 0:
        pytest.skip("needs sched_getaffinity and sched_getcpu (Linux)")
    allowed = os.sched_getaffinity(0)
    if len(allowed) < 2:
        pytest.skip("needs 2 CPUs")
    return allowed


def test_a_pool_thread_runs_off_the_callers_cpu():
    """The pool thread that takes a call's job may run on every allowed CPU but the one the
    caller was on (so that the scheduler cannot stack both on one core)."""
    import os

    allowed = _cpu_masks()
    (worker,) = parallel._workers(1)
    seen = []

    def where():
        seen.append(os.sched_getaffinity(0))

    for cpu in sorted(allowed)[:2]:
        worker.hand(where, (), cpu)
        _taken(worker)
        assert worker.wait() is None
        assert seen[-1] == allowed - {cpu}


def _as_pinned_caller(cpu: int, body) -> dict:
    """Run ``body(seen)`` on a new thread pinned to ``cpu`` (a caller of the pool); what it
    recorded in ``seen``, with any exception it raised under "raised"."""
    import os
    import threading

    seen: dict = {}

    def caller():
        try:
            os.sched_setaffinity(0, {cpu})  # this thread only
            body(seen)
        except BaseException as error:
            seen["raised"] = error

    thread = threading.Thread(target=caller, daemon=True)
    thread.start()
    thread.join(timeout=30)
    assert not thread.is_alive(), "the caller never returned"
    assert "raised" not in seen, seen.get("raised")
    return seen


def test_a_pool_thread_still_running_moves_onto_the_callers_cpu():
    """A pool thread still running its job when the caller's patience runs out may then run
    only on the caller's CPU (which the caller leaves idle while it waits); its next job runs
    off the caller's CPU again. Without the move the job below waits five seconds in vain and
    sees its CPU mask unchanged."""
    import os

    allowed = _cpu_masks()
    worker = parallel._Worker()
    here = sorted(allowed)[0]

    def body(seen):
        def late():
            deadline = time.monotonic() + 5
            while os.sched_getaffinity(0) != {here} and time.monotonic() < deadline:
                time.sleep(0.001)
            seen["late"] = os.sched_getaffinity(0), parallel._current_cpu()

        def next_job():
            seen["next"] = os.sched_getaffinity(0)

        seen["errors"] = []
        for job in (late, next_job):
            worker.hand(job, (), here)
            _taken(worker)
            seen["errors"].append(worker.wait(0.01))

    seen = _as_pinned_caller(here, body)
    assert seen["errors"] == [None, None]
    assert seen["late"] == ({here}, here)
    assert seen["next"] == allowed - {here}


@pytest.mark.parametrize("patience", [1.0, None])
def test_a_pool_thread_done_in_time_or_without_patience_stays_off_the_callers_cpu(patience):
    """A job that ends within the caller's patience (1 s), or one the caller waits for with
    no patience (None: never move), keeps the thread off the caller's CPU throughout."""
    import os

    allowed = _cpu_masks()
    worker = parallel._Worker()
    here = sorted(allowed)[0]

    def body(seen):
        def job():
            time.sleep(0.05)
            seen["mask"] = os.sched_getaffinity(0)

        worker.hand(job, (), here)
        _taken(worker)
        seen["error"] = worker.wait(patience)

    seen = _as_pinned_caller(here, body)
    assert seen["error"] is None
    assert seen["mask"] == allowed - {here}
    assert not worker.moved


def test_a_refused_cpu_mask_leaves_the_pool_thread_serving(monkeypatch):
    """Where the system refuses a CPU mask (OSError), the job still runs and the thread
    serves the next one (an uncaught error would end the thread, and wait() hang)."""
    import os

    def refuse(*args):
        raise OSError(22, "Invalid argument")

    monkeypatch.setattr(os, "sched_setaffinity", refuse, raising=False)
    worker = parallel._Worker()
    while worker.tid < 0:  # started, so that its CPU mask is known
        time.sleep(0.001)
    worker.allowed = {0, 1}  # as if it had two CPUs
    ran = []
    for cpu in (0, 1):
        worker.hand(lambda c=cpu: ran.append(c), (), cpu)
        _taken(worker)
        worker.move_here()
        assert worker.wait() is None
    assert ran == [0, 1]


def test_an_interrupt_within_the_patience_still_waits_for_the_job():
    """Ctrl-C while the caller waits out its patience (1 s here): the KeyboardInterrupt
    comes once the job is done."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals reach the main thread only")
    worker = parallel._Worker()
    log = []
    worker.hand(lambda: (time.sleep(0.4), log.append("done")), ())
    _taken(worker)
    _interrupt_main_thread_after(0.1)
    with pytest.raises(KeyboardInterrupt):
        worker.wait(1.0)
    assert log == ["done"]
    worker.hand(lambda: log.append("next"), ())
    _taken(worker)
    assert worker.wait(1.0) is None
    assert log == ["done", "next"]


def test_an_interrupt_as_the_job_finishes_does_not_hang_the_wait():
    """Ctrl-C arriving just as the pool thread releases ``done``, so that the caller's
    acquire succeeded before the KeyboardInterrupt is raised: wait() must not wait for a
    second release (it hung so). A watchdog releases ``done`` again after 10 s to end a
    hang, and the test then fails."""
    import os
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals reach the main thread only")

    class InterruptingLock:
        """``done``, with a SIGINT to this process right after each release."""

        def __init__(self, lock):
            self.lock = lock

        def acquire(self, *args, **kw):
            return self.lock.acquire(*args, **kw)

        def locked(self):
            return self.lock.locked()

        def release(self):
            self.lock.release()
            os.kill(os.getpid(), signal.SIGINT)

    for patience in (None, 5.0):
        worker = parallel._Worker()
        real = worker.done
        worker.done = InterruptingLock(real)
        worker.hand(lambda: time.sleep(0.2), ())
        _taken(worker)
        hung = []

        def watchdog(real=real, hung=hung):
            hung.append(True)
            real.release()

        timer = threading.Timer(10, watchdog)
        timer.start()
        try:
            with pytest.raises(KeyboardInterrupt):
                worker.wait(patience)
        finally:
            timer.cancel()
        assert not hung, f"wait({patience}) hung after an interrupt"
        assert real.locked()  # the release was taken: the next wait waits for its own job


def test_an_interrupt_while_waiting_for_several_threads_waits_for_all():
    """An interrupt raised by one worker's wait() still lets run() wait for the others, so
    that no job of a call outlives it (with three or more threads)."""
    waited = []

    class Interrupted:
        moved_by_wait = False

        def wait(self, patience=None):
            waited.append("first")
            raise KeyboardInterrupt

    class Finishing:
        moved_by_wait = False

        def wait(self, patience=None):
            waited.append("second")
            return None

    with pytest.raises(KeyboardInterrupt):
        parallel._wait_all([Interrupted(), Finishing()])
    assert waited == ["first", "second"]


def test_of_several_late_workers_only_the_first_is_moved():
    """The caller's CPU is one: once a wait moved a worker there, the others are waited for
    without patience (not moved), so that late workers do not end up sharing one CPU; a
    worker done in time leaves the next one its patience."""

    class Fake:
        def __init__(self, late):
            self.late, self.moved_by_wait, self.patience = late, False, "not waited"

        def wait(self, patience=None):
            self.patience = patience
            self.moved_by_wait = self.late and patience is not None
            return None

    workers = [Fake(late=True), Fake(late=True), Fake(late=True)]
    assert parallel._wait_all(workers) == [None, None, None]
    assert workers[0].patience is not None and workers[0].moved_by_wait
    assert [w.patience for w in workers[1:]] == [None, None]
    workers = [Fake(late=False), Fake(late=True), Fake(late=True)]
    parallel._wait_all(workers)
    assert workers[1].patience is not None and workers[1].moved_by_wait
    assert workers[2].patience is None
