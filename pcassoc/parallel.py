"""Local process parallelism for independent, deterministic work items.

Used where a step is a long list of independent pieces (the buildings and ground cells of
facet extraction) whose Python-level work holds the GIL, so threads do not help (measured:
2 threads gave 1.08x on the ground cells of a 400 m tile).  Results come back in input
order and each piece is computed the same way in any process, so the output does not
depend on the number of processes.

Processes are started with ``spawn``: the parent may have run threaded native code
(open3d, OpenBLAS, numba) and ``fork`` after threads can deadlock a child.  Inside a
daemonic process (a Dask worker, a multiprocessing pool) no children can be started, and
the work runs in the calling process.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import TypeVar

from threadpoolctl import threadpool_limits

from .errors import PcassocError

__all__ = ["SharedWork", "available_cores", "batches", "on_one_core", "one_core", "ordered_map",
           "resolve_processes", "warm_up"]

Item = TypeVar("Item")
Result = TypeVar("Result")


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity, not the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def resolve_processes(processes: int | None) -> int:
    """The number of processes to use: ``None`` means every available core.

    One inside a daemonic process, which may not start children.

    >>> resolve_processes(1)
    1
    """
    if processes is not None and processes < 1:
        raise ValueError(f"processes: expected at least 1, got {processes}")
    if multiprocessing.current_process().daemon:
        return 1
    return available_cores() if processes is None else int(processes)


def _one_blas_thread() -> None:
    """Pool initializer: one BLAS thread in each child (the children are the parallelism)."""
    import numpy  # noqa: F401  (load BLAS, so that the limit applies to it)

    threadpool_limits(1, user_api="blas")


#: The pool this process keeps between calls, with its number of children: spawning a
#: child (imports) costs ~2-3 s, paid once per process, and :func:`warm_up` pays it
#: while other work (reading the LiDAR) runs.
_POOL: tuple[int, ProcessPoolExecutor] | None = None


def _pool(helpers: int) -> ProcessPoolExecutor:
    global _POOL
    if _POOL is not None and _POOL[0] == helpers:
        return _POOL[1]
    if _POOL is not None:
        _POOL[1].shutdown(wait=False, cancel_futures=True)
    pool = ProcessPoolExecutor(helpers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_one_blas_thread)
    _POOL = (helpers, pool)
    return pool


def _submit_each(helpers: int, calls: Sequence[tuple]) -> list[Future]:
    """Futures of ``calls`` ((func, *args) each) on the kept pool of ``helpers`` children.

    A kept pool whose child died since its last use refuses work: it is replaced once.
    """
    global _POOL
    for _ in range(2):
        pool = _pool(helpers)
        futures: list[Future] = []
        try:
            for func, *args in calls:
                futures.append(pool.submit(func, *args))
            return futures
        except BrokenProcessPool:
            for future in futures:
                future.cancel()
            _POOL = None
    raise PcassocError("could not start worker processes (out of memory?); run with one "
                       "process")


#: set by :func:`one_core` for the thread running its block (per thread: a threaded Dask
#: worker runs several tile jobs, each on its own thread)
_ONE_CORE = threading.local()


@contextlib.contextmanager
def one_core() -> Iterator[None]:
    """Run the block on one thread: numba's parallel kernels, BLAS and LAZ decoding.

    For work that shares a machine with other processes doing the same (Dask workers,
    one per core): their threads would otherwise outnumber the cores, and OpenMP's
    waiting threads spin.  Results do not change (the kernels do not depend on the thread
    count).  numba's setting is per thread and restored after; the LAZ readers ask
    :func:`on_one_core` (lazrs's parallel decoder has no thread count of its own).
    """
    from ._numba import numba

    before = numba.get_num_threads()
    was = on_one_core()
    numba.set_num_threads(1)
    _ONE_CORE.active = True
    try:
        with threadpool_limits(1, user_api="blas"):
            yield
    finally:
        numba.set_num_threads(before)
        _ONE_CORE.active = was


def on_one_core() -> bool:
    """True inside a :func:`one_core` block of this thread."""
    return getattr(_ONE_CORE, "active", False)


def warm_up(processes: int | None, task: Callable[[], None]) -> None:
    """Start the children of a later :func:`ordered_map` now, each running ``task`` (a
    module-level function: the imports the work will need).

    Returns at once; does nothing for one process (or inside a daemonic process).
    """
    helpers = resolve_processes(processes) - 1
    if helpers >= 1:
        _submit_each(helpers, [(task,)] * helpers)  # one task per child: each starts one


class SharedWork:
    """Items of ``func`` computed by spawned children from the front and by this process
    from the back, results kept in input order.

    Every item is submitted to the pool at once (``processes - 1`` children, kept for
    later calls, see :func:`warm_up`); the children take them from the front, and this
    process, whenever it waits, takes from the back of what it waits for (:meth:`wait_for`,
    :meth:`results`), by cancelling their pending futures, so no process idles while
    another still starts or works.  Between waits it can do other work that needs the
    first items only: the children go on with the items after them meanwhile.  With one
    process every item is computed here, when it is waited for.  ``func`` must be a
    module-level function and items and results picklable; ``on_result`` is called once
    per result (possibly from a pool thread: a progress bar).  BLAS runs one thread in
    each child; wrap the waits in ``threadpool_limits(1)`` for this process.

    Raises
    ------
    PcassocError
        From a wait, when a child process dies (killed, out of memory); the pool is then
        dropped.
    """

    def __init__(self, func: Callable[[Item], Result], items: Sequence[Item], processes: int,
                 on_result: Callable[[Result], None] | None = None) -> None:
        self._func = func
        self._items = items
        self._report = on_result or (lambda result: None)
        self._results: list = [None] * len(items)
        self._done = [False] * len(items)
        self._futures: dict[int, Future] = {}
        self._claimed = [False] * len(items)  # computed here, their futures cancelled
        if processes > 1 and len(items) > 1:
            futures = _submit_each(processes - 1, [(func, item) for item in items])
            for k, future in enumerate(futures):
                future.add_done_callback(self._child_done)
                self._futures[k] = future

    def _child_done(self, future: Future) -> None:
        if not future.cancelled() and future.exception() is None:
            self._report(future.result())

    def _compute_here(self, k: int) -> None:
        self._results[k] = self._func(self._items[k])
        self._report(self._results[k])
        self._done[k] = True

    @staticmethod
    def _result_of(future: Future):
        global _POOL
        try:
            return future.result()
        except BrokenProcessPool:
            _POOL = None
            raise PcassocError("a worker process died (out of memory, killed, or a script "
                               "that calls pcassoc without an `if __name__ == \"__main__\":` "
                               "guard); run with one process to see its error") from None

    def _steal(self, below: int) -> bool:
        """Compute the last item before ``below`` that no child has started; False when
        there is none (the children start items in order: one started, all before it
        are)."""
        k = below - 1
        while k >= 0 and self._claimed[k]:
            k -= 1
        if k < 0:
            return False
        future = self._futures.get(k)
        if future is not None and not future.cancel():
            return False  # running or done in a child: so are the ones before it
        self._claimed[k] = True
        self._futures.pop(k, None)
        if not self._done[k]:
            self._compute_here(k)
        return True

    def wait_for(self, indices: Iterable[int]) -> list:
        """The results of ``indices``; meanwhile this process computes the last of them
        (up to the highest index) that no child has started."""
        indices = list(indices)
        below = max(indices, default=-1) + 1
        for k in indices:
            if self._done[k]:
                continue
            future = self._futures.get(k)
            if future is None:  # one process
                self._compute_here(k)
                continue
            while not future.done() and self._steal(below):
                pass
            if not self._done[k]:
                self._results[k] = self._result_of(future)
                self._futures.pop(k, None)
                self._done[k] = True
        return [self._results[k] for k in indices]

    def results(self) -> list:
        """Every result, in input order."""
        try:
            return self.wait_for(range(len(self._items)))
        finally:
            for future in self._futures.values():  # after an error: nothing left queued
                future.cancel()


def ordered_map(func: Callable[[Item], Result], items: Iterable[Item], processes: int,
                on_result: Callable[[Result], None] | None = None) -> list[Result]:
    """``list(map(func, items))`` on ``processes`` processes, in input order (see
    :class:`SharedWork`); BLAS runs one thread in every process meanwhile."""
    if not isinstance(items, Sequence):
        items = list(items)
    with threadpool_limits(1, user_api="blas"):
        return SharedWork(func, items, processes, on_result).results()


def batches(sizes: Iterable[int], target: int) -> list[slice]:
    """Consecutive slices of items whose summed ``sizes`` reach about ``target`` each.

    Batching keeps the per-task overhead of a pool (pickling, a round trip) small
    against the work of each task.

    >>> batches([5, 5, 5, 20, 1], 10)
    [slice(0, 2, None), slice(2, 4, None), slice(4, 5, None)]
    """
    out, start, total = [], 0, 0
    sizes = list(sizes)
    for i, size in enumerate(sizes):
        total += size
        if total >= target:
            out.append(slice(start, i + 1))
            start, total = i + 1, 0
    if start < len(sizes):
        out.append(slice(start, len(sizes)))
    return out
