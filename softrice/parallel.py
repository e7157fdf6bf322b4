"""Parallel loops on Python threads: serial Numba kernels that claim blocks of work.

A parallel loop hands its iterations to threads in one of two ways. *Static* scheduling cuts
the range into one equal share per thread before the loop starts; *dynamic* scheduling keeps
the work in a queue, and a thread that finishes a block takes the next one. When every thread
has an idle core both finish together; when another program takes part of one core, a static
loop waits for the slowed thread while a queue lets the others take more blocks. Software
rasterizers schedule their tiles dynamically for this reason and because tiles differ in cost
(Mesa's llvmpipe: each rasterizer thread takes the next bin of the scene).

Numba's ``prange`` splits statically on its OpenMP layer (``tests/test_threading.py``), and
every ``prange`` loop costs 0.4-3 s of compilation of its own: Numba builds a separate
parallel function (a *gufunc*) around the loop's body (benchmarks/RESULTS.md, "Issue 15,
fourth pass"). The parallel stages of the default frame therefore run without ``prange``
(a few others, not in that frame, keep it):

- a *queue* is one int64 counter holding the index of the next unclaimed block
  (:func:`new_queue`);
- :func:`claim`, called inside a kernel, atomically adds one to the counter and returns the
  value before (the fetch-and-add instruction), so every block goes to exactly one thread;
- a kernel is an ordinary serial ``@njit(nogil=True)`` function (:data:`KERNEL` holds the
  options a prange body would get) whose first argument is the queue and which claims
  blocks until the index passes its last one;
- :func:`run` calls that kernel on up to the Numba thread count of threads at once (the
  calling thread and workers of a persistent pool of Python threads), all sharing one new
  queue. The kernels release the GIL, so the threads run on all cores. A worker that has not
  woken by the time the calling thread's kernel returns (every block is claimed then) is
  not waited for: its wake-up would only add latency, milliseconds when another program
  has its core. A worker still running :data:`MOVE_LATE_AFTER` seconds after the calling
  thread's kernel returned is moved onto the calling thread's CPU, which that thread leaves
  idle while it waits (on Linux; see ``_Worker``).
- :func:`guided` sizes the blocks as OpenMP's guided schedule: a share of what is left
  (:func:`claim_many` claims several items at once);
- :func:`arrive` counts finished blocks of a group atomically: the thread that finishes a
  group's last block learns so, and sees what the others wrote in it, so it can go on with
  the whole group (the rasterizer resolves a row of tiles so) without any thread waiting.

The result cannot depend on which thread ran a block as long as blocks write disjoint parts of
the outputs (and a thread reads another's only after :func:`arrive` said they are done), which
keeps softrice's images identical for any thread count.

References: OpenMP Architecture Review Board, *OpenMP Application Programming Interface 5.2*,
the ``schedule`` clause of worksharing loops (static and dynamic schedules); M. Herlihy and
N. Shavit, *The Art of Multiprocessor Programming*, 2nd ed., 2020, ch. 5 (fetch-and-add).
Used by the rasterizer (``softrice/raster.py``: its tiles are such blocks), which
lessons/01_triangles.py introduces, and the frame's stages.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable

import numba
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

_pool: list[_Worker] = []
_pool_lock = threading.Lock()  # guards the pool's growth
_run_lock = threading.Lock()  # one parallel call at a time uses the pool
#: ``numba.njit`` options of a claim kernel: cached, releasing the GIL, and IEEE division
#: (a zero divisor gives inf or NaN), as a ``prange`` loop's body compiles, without the
#: zero-divisor checks that cost serial kernels speed: ``@njit(**parallel.KERNEL)``.
KERNEL = {"cache": True, "nogil": True, "error_model": "numpy"}

#: Tests set this True: every worker takes its job before the calling thread starts its own
#: kernel, so that all threads claim blocks even of a small input (a race between blocks
#: can then fail a test); off, a caller that finishes first withdraws a late worker's job.
START_TOGETHER = False
#: Seconds after the calling thread's kernel returned: a pool thread still running its job
#: then may run only on the calling thread's CPU, which that thread leaves idle while it
#: waits; one thread per call, as that CPU is one (measured with two threads,
#: benchmarks/RESULTS.md "Issue 15, seventh pass"); None: never move a pool thread. See
#: ``_Worker``.
MOVE_LATE_AFTER: float | None = 2e-4
_inside = threading.local()  # marks the pool's own threads: threads() is 1 there


def new_queue(workers: int = 1) -> np.ndarray:
    """A work queue with no block claimed yet, for ``workers`` threads.

    Parameters
    ----------
    workers : int, optional
        How many threads share it (:func:`guided` sizes its blocks by it).

    Returns
    -------
    numpy.ndarray
        int64 ``[0, workers]``: the next unclaimed index, then the thread count. Every
        parallel call needs a new one.

    Examples
    --------
    >>> new_queue(2)
    array([0, 2])
    """
    return np.array([0, workers], np.int64)


def _fetch_add(context, builder, array_type, array, index, amount, ordering):
    """LLVM's atomic ``array[index] += amount``, returning the value before (the shared
    code of :func:`claim`, :func:`claim_many` and :func:`arrive`)."""
    view = context.make_array(array_type)(context, builder, array)
    counter = cgutils.get_item_pointer(context, builder, array_type, view, [index])
    return builder.atomic_rmw("add", counter, amount, ordering)


@intrinsic
def claim(typingctx, queue):
    """The next unclaimed block of ``queue``, taken atomically: each index goes to one caller.

    Callable from Numba-compiled code only: it is one instruction, ``queue[0] += 1``
    done atomically, returning the value before the addition.

    Parameters
    ----------
    queue : numpy.ndarray
        A queue from :func:`new_queue`, shared by the threads of one parallel call.

    Returns
    -------
    int
        0, 1, 2, ... in the order of the calls; a caller stops once the index is past its
        last block.

    Examples
    --------
    >>> @numba.njit
    ... def claim_three(queue):
    ...     return claim(queue), claim(queue), claim(queue)
    >>> q = new_queue()
    >>> claim_three(q), int(q[0])
    ((0, 1, 2), 3)
    """
    if not (isinstance(queue, types.Array) and queue.dtype == types.int64):
        return None

    def codegen(context, builder, signature, args):
        first, one = context.get_constant(types.intp, 0), context.get_constant(types.int64, 1)
        # "monotonic": a claim orders no other memory access (a kernel that reads what
        # another thread wrote orders it with arrive()); run() returns after every thread
        # that claimed a block has finished it
        return _fetch_add(context, builder, signature.args[0], args[0], first, one, "monotonic")

    return types.int64(queue), codegen


@intrinsic
def claim_many(typingctx, queue, n):
    """The next ``n`` unclaimed items of ``queue``, taken atomically: the first of them.

    :func:`claim` for a block of ``n`` items at once (``queue[0] += n`` done atomically,
    returning the value before): callers that take blocks of different sizes still get
    disjoint ranges ``[first, first + n)``. Callable from Numba-compiled code only.

    Examples
    --------
    >>> @numba.njit
    ... def two_blocks(queue):
    ...     return claim_many(queue, 5), claim_many(queue, 2)
    >>> q = new_queue()
    >>> two_blocks(q), int(q[0])
    ((0, 5), 7)
    """
    if not (isinstance(queue, types.Array) and queue.dtype == types.int64):
        return None
    if not isinstance(n, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        first = context.get_constant(types.intp, 0)
        amount = context.cast(builder, args[1], signature.args[1], types.int64)
        return _fetch_add(context, builder, signature.args[0], args[0], first, amount, "monotonic")

    return types.int64(queue, n), codegen


@intrinsic
def arrive(typingctx, counts, i):
    """Count one arrival at ``counts[i]`` atomically: how many arrived there before this one.

    Callable from Numba-compiled code only: ``counts[i] += 1`` done atomically, returning the
    value before, with *acquire-release* order. The thread that sees ``k - 1`` (of ``k``
    expected arrivals) is the last one, and sees every write the others made before they
    arrived: it can go on with their results (a barrier no thread waits at).

    Parameters
    ----------
    counts : numpy.ndarray
        Writable int64 counters, zero before the parallel call, shared by its threads.
    i : int
        Which counter, ``0 <= i < counts.size`` (not checked: the caller's index).

    Returns
    -------
    int
        The arrivals at ``counts[i]`` before this one: 0, 1, 2, ... in the order of the
        calls.

    Examples
    --------
    >>> @numba.njit
    ... def three_arrive(counts):
    ...     return arrive(counts, 1), arrive(counts, 1), arrive(counts, 1)
    >>> counts = np.zeros(2, np.int64)
    >>> three_arrive(counts), counts.tolist()
    ((0, 1, 2), [0, 3])
    """
    if not (isinstance(counts, types.Array) and counts.dtype == types.int64 and counts.mutable):
        return None
    if not isinstance(i, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        index = context.cast(builder, args[1], signature.args[1], types.intp)
        one = context.get_constant(types.int64, 1)
        # acquire-release: the writes before an arrival are seen after a later arrival
        return _fetch_add(context, builder, signature.args[0], args[0], index, one, "acq_rel")

    return types.int64(counts, i), codegen


@numba.njit(inline="always")
def guided(queue, n, smallest):
    """The next block ``[lo, hi)`` of ``n`` items by a *guided* schedule (OpenMP's name):
    each claim takes a share of what is left, ``left / (2 workers)`` items but at least
    ``smallest``. Large contiguous blocks while much is left (few claims, neighbouring items
    on one thread, as a static split), small ones at the end (a slowed thread holds up
    little). ``lo >= n``: nothing is left. The size is computed from an atomic read of the
    counter (adding 0); another thread may claim in between, which changes this block's
    size only: the blocks stay disjoint, since the claim itself is atomic.

    Examples
    --------
    >>> q = new_queue(2)
    >>> [guided(q, 100, 1) for _ in range(4)]
    [(0, 25), (25, 43), (43, 57), (57, 67)]
    """
    size = max((n - claim_many(queue, 0)) // (2 * queue[1]), smallest)
    lo = claim_many(queue, size)
    return lo, min(lo + size, n)


@intrinsic
def borrow(typingctx, array):
    """``array`` without its reference count: the same data, shape and strides.

    Callable from Numba-compiled code only. Numba counts the references to every array a
    compiled function holds; each view, slice or array passed to an inlined function adds
    one and drops it again with an atomic instruction (an atomic add on memory that every
    thread's view of the array shares). A kernel's inner loops can take views per pixel
    run or per triangle, and those counts can cost more than the arithmetic around them.
    Views of a borrowed array count nothing:
    Numba's ``prange`` passes its loop bodies arrays the same way. A kernel borrows its
    array arguments on entry; the caller's arrays keep the memory alive while it runs, so
    a borrowed array must not outlive the call (returned or stored). A function the kernel
    calls (one not inlined) does not know that its arrays are borrowed: it emits a call per
    view that finds no count and does nothing; borrowing them again on its own entry lets
    the compiler drop those calls.

    Parameters
    ----------
    array : numpy.ndarray
        An array argument of the kernel.

    Returns
    -------
    numpy.ndarray
        The same array (same type), with no reference count to update.

    Examples
    --------
    >>> @numba.njit
    ... def total(a):
    ...     a = borrow(a)
    ...     return a[1:].sum() + a[0]
    >>> int(total(np.arange(5)))
    10
    """
    if not isinstance(array, types.Array):
        return None

    def codegen(context, builder, signature, args):
        view = context.make_array(signature.args[0])(context, builder, value=args[0])
        view.meminfo = cgutils.get_null_value(view.meminfo.type)  # no count to update
        view.parent = cgutils.get_null_value(view.parent.type)  # no Python object behind
        return view._getvalue()

    return array(array), codegen


def threads() -> int:
    """How many threads :func:`run` uses from this thread: Numba's thread count.

    ``numba.set_num_threads`` (which ``rasterize(threads=...)`` and ``render(threads=...)``
    use) sets it per calling thread; ``NUMBA_NUM_THREADS`` bounds it.

    Returns
    -------
    int
        1 on a thread of the pool (a Python function it runs, e.g. in a test, runs no
        parallel call of its own), else ``numba.get_num_threads()``.

    Examples
    --------
    >>> 1 <= threads() <= numba.config.NUMBA_NUM_THREADS
    True
    """
    if getattr(_inside, "worker", False):
        return 1
    return numba.get_num_threads()


class _Worker:
    """One thread of the pool: waits for a job, runs it, says it is done.

    Locks hand the job over (the cheapest wake-up CPython has: a released lock wakes the one
    thread blocked on it): ``given`` is released when a job is there (unlocked, a wake-up is
    pending), ``done`` when it has run; ``state`` guards the job itself. A job the thread has
    not taken yet when the caller finishes is withdrawn instead of waited for (:meth:`wait`):
    the caller's own kernel returned, so every block was claimed, and the late thread would find
    nothing left to do; waiting would only cost its wake-up, milliseconds when another program
    has its core. An exception the job raises is kept for :meth:`wait`. The thread runs on any
    CPU but the one the caller was on when it handed the job: woken by the caller while another
    program holds the other core, the scheduler tended to put it on the caller's core, and the
    two threads shared one (a draw loaded took one thread's time; kept off it, 1.4-1.6x instead
    of 1.8x: ``benchmarks/load_stages.py``).

    The other side of keeping it off: a thread's *CPU mask* (the CPUs the scheduler may run it
    on) then leaves out the caller's CPU. Preempted by the other program while it draws its
    last blocks, the thread cannot move to the caller's CPU when the caller finishes and goes
    idle, and the caller waits until the other program's time slice ends. So :func:`run`
    moves the first thread still running :data:`MOVE_LATE_AFTER` seconds after its own kernel
    returned onto its CPU (:meth:`wait`'s ``patience``; one thread, as that CPU is one); the
    thread's next job keeps it off the caller's CPU again. Both need Linux
    (``sched_setaffinity``) and glibc's or musl's ``sched_getcpu``; elsewhere the thread runs
    on any CPU.

    ``finished`` says that the job handed last has run; the thread sets it and releases
    ``done`` together (under ``state``), so that :meth:`wait`, interrupted at any point, can
    tell whether it still has to wait.
    """

    def __init__(self) -> None:
        self.given, self.done, self.state = threading.Lock(), threading.Lock(), threading.Lock()
        self.given.acquire()
        self.done.acquire()
        self.job: tuple[Callable, tuple, int] | None = None
        self.error: BaseException | None = None
        self.finished = False
        self.tid = -1  # the thread's id (for sched_setaffinity), set once it runs
        self.allowed: set[int] = set()  # its CPU mask when it started (empty: unknown)
        self.moved = False  # wait() moved it: its next job sets its CPU mask again
        self.moved_by_wait = False  # the last wait() moved it
        threading.Thread(target=self._serve, name="softrice-parallel", daemon=True).start()

    def _serve(self) -> None:
        _inside.worker = True
        self.tid = threading.get_native_id()
        if hasattr(os, "sched_getaffinity"):
            self.allowed = os.sched_getaffinity(0)
        kept_off = -1
        while True:
            self.given.acquire()
            with self.state:
                job, self.job = self.job, None
            if job is None:  # withdrawn before this thread woke
                continue
            if (job[2] != kept_off or self.moved) and len(self.allowed) > 1:
                kept_off, self.moved = job[2], False
                self._set_cpus((self.allowed - {kept_off}) or self.allowed)
            try:
                job[0](*job[1])
            except BaseException as error:  # handed to the caller by wait()
                self.error = error
            del job  # hold no array of the job while waiting for the next
            with self.state:
                self.finished = True
                self.done.release()

    def _set_cpus(self, cpus: set[int]) -> None:
        """Set the thread's CPU mask; where the system refuses (a CPU gone offline, a
        smaller cpuset since), leave it as it is."""
        try:
            os.sched_setaffinity(self.tid, cpus)
        except OSError:
            pass

    def hand(self, function: Callable, args: tuple, keep_off: int = -1) -> None:
        """Start ``function(*args)`` on this thread, run on any CPU but ``keep_off`` (-1:
        any CPU)."""
        with self.state:
            self.job = (function, args, keep_off)
            self.finished = False
            if self.given.locked():  # else a wake-up is pending: the thread takes this job
                self.given.release()

    def move_here(self) -> bool:
        """Let the thread run only on the CPU the calling thread is on now, if it is one of
        the thread's CPUs; whether it was moved."""
        here = _current_cpu()
        if here in self.allowed and len(self.allowed) > 1 and self.tid > 0:
            self.moved = True  # first: its next job sets its CPU mask again in any case
            self._set_cpus({here})
            return True
        return False

    def wait(self, patience: float | None = None) -> BaseException | None:
        """Withdraw the job if the thread has not taken it yet, else wait for it to finish,
        moving it onto the calling thread's CPU (:meth:`move_here`) if it has not finished
        within ``patience`` seconds (None: never); the exception the job raised, or None.
        An interrupt (Ctrl-C) while waiting is raised once the job is done."""
        self.moved_by_wait = False
        with self.state:
            withdrawn, self.job = self.job is not None, None
        if withdrawn:
            return None
        interrupted = None
        while True:  # the job runs on: wait for it even if this thread is interrupted
            try:
                with self.state:
                    if self.finished:  # take its release of done, unless taken already
                        self.done.acquire(blocking=False)
                        break
                if patience is None:
                    self.done.acquire()
                else:
                    timeout, patience = max(0.0, patience), None
                    if not self.done.acquire(timeout=timeout):
                        self.moved_by_wait = self.move_here()
            except BaseException as signal:  # Ctrl-C: raised once the job is done
                interrupted = signal
        error, self.error = self.error, None
        if interrupted is not None:
            raise interrupted
        return error


_libc_getcpu: Callable[[], int] | None = None


def _current_cpu() -> int:
    """The CPU this thread runs on now (the C library's ``sched_getcpu``: glibc, musl), or
    -1 where unknown."""
    global _libc_getcpu
    if _libc_getcpu is None:
        try:
            import ctypes

            _libc_getcpu = ctypes.CDLL(None).sched_getcpu
        except (OSError, AttributeError, TypeError):  # no such C library function
            _libc_getcpu = lambda: -1  # noqa: E731
    return int(_libc_getcpu())


def _workers(n: int) -> list[_Worker]:
    """``n`` threads of the pool, started on first use."""
    with _pool_lock:
        while len(_pool) < n:
            _pool.append(_Worker())
        return _pool[:n]


def _wait_all(handed: list[_Worker]) -> list[BaseException | None]:
    """Wait for every worker's job, moving the first one still running at the deadline
    (:data:`MOVE_LATE_AFTER`) onto this thread's CPU and no other (several moved there would
    share it); their errors. An interrupt is raised once all are done, so that no job
    outlives the call."""
    deadline = None if MOVE_LATE_AFTER is None else time.monotonic() + MOVE_LATE_AFTER
    errors, interrupted = [], None
    for worker in handed:
        patience = None if deadline is None else deadline - time.monotonic()
        try:
            errors.append(worker.wait(patience))
        except BaseException as signal:  # raised by wait() after its job was done
            interrupted = interrupted or signal
        if worker.moved_by_wait:
            deadline = None
    if interrupted is not None:
        raise interrupted
    return errors


def run(kernel: Callable, *args: object) -> None:
    """Call ``kernel(queue, *args)`` on up to :func:`threads` threads, sharing one queue.

    The calling thread is one of them; the others come from a pool of Python threads
    started on the first parallel call. Returns when the calling thread's call and every
    worker's that started have returned (a worker that had not started by then is not
    waited for, and will not start: the blocks were all claimed); an exception raised in
    any of them is raised here. While one call uses the pool, a call from another Python
    thread runs on its own thread alone. A kernel's first call in a process compiles it (or
    loads it from the cache) on the calling thread before the others start, so the first
    compilation is timed on that thread; a later call with new argument types compiles on
    whichever thread reaches it first (Numba's compiler lock lets one compile).

    Parameters
    ----------
    kernel : numba dispatcher
        A serial ``@njit(nogil=True)`` function whose first argument is a queue: it claims
        blocks with :func:`claim` until the index passes its last block. Its outputs are
        the arrays in ``args``, each block writing its own part.
    *args : object
        The kernel's other arguments, the same for every thread.

    Raises
    ------
    TypeError
        If ``kernel`` is not a Numba function compiled with ``nogil=True`` (it would hold
        the GIL, and the threads would take turns).

    Examples
    --------
    >>> @numba.njit(nogil=True)
    ... def squares(queue, out):
    ...     while True:
    ...         i = claim(queue)
    ...         if i >= out.size:
    ...             return
    ...         out[i] = i * i
    >>> out = np.zeros(5, np.int64)
    >>> run(squares, out)
    >>> out
    array([ 0,  1,  4,  9, 16])
    """
    if not getattr(kernel, "targetoptions", {}).get("nogil", False):
        raise TypeError(f"kernel must be a Numba function compiled with nogil=True, got {kernel!r}")
    n = threads()
    if n == 1 or not _run_lock.acquire(blocking=False):  # alone, or the pool is busy
        kernel(new_queue(), *args)
        return
    try:
        queue = new_queue(n)
        if not kernel.signatures:  # its first call here: compile or load it on this thread
            kernel.compile(tuple(kernel.typeof_pyval(a) for a in (queue, *args)))
        handed: list[_Worker] = []
        try:
            here = _current_cpu()
            for worker in _workers(n - 1):
                worker.hand(kernel, (queue, *args), here)
                handed.append(worker)
            if START_TOGETHER:
                for worker in handed:
                    while worker.job is not None:  # not taken yet
                        time.sleep(0)
            kernel(queue, *args)
        finally:
            errors = _wait_all(handed)
        for error in errors:
            if error is not None:
                raise error
    finally:
        _run_lock.release()
