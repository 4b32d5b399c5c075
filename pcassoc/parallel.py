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

import multiprocessing
import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import TypeVar

from threadpoolctl import threadpool_limits

from .errors import PcassocError

__all__ = ["available_cores", "batches", "ordered_map", "resolve_processes", "warm_up"]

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


def warm_up(processes: int | None, task: Callable[[], None]) -> None:
    """Start the children of a later :func:`ordered_map` now, each running ``task`` (a
    module-level function: the imports the work will need).

    Returns at once; does nothing for one process (or inside a daemonic process).
    """
    helpers = resolve_processes(processes) - 1
    if helpers >= 1:
        pool = _pool(helpers)
        for _ in range(helpers):  # one task per child: each submit starts one
            pool.submit(task)


def ordered_map(func: Callable[[Item], Result], items: Iterable[Item], processes: int,
                on_result: Callable[[Result], None] | None = None) -> list[Result]:
    """``list(map(func, items))`` on ``processes`` processes, results in input order.

    This process is one of them: ``processes - 1`` spawned children (kept for later calls;
    see :func:`warm_up`) take items from the front, two each in flight, while this process
    works from the back, so no process idles while another still starts.  ``func`` must be
    a module-level function and items and results picklable.  With one process it all
    runs here, without a pool, taking the items one at a time; a pool takes an item when
    it is submitted, so a :class:`~collections.abc.Sequence` that makes its items on
    indexing keeps only those in flight in memory (any other iterable is listed first).
    ``on_result`` is called once per result, in the order they finish (a progress bar).
    BLAS runs one thread per process meanwhile.

    Raises
    ------
    PcassocError
        When a child process dies (killed, out of memory); the pool is then dropped.
    """
    global _POOL
    report = on_result or (lambda result: None)
    if processes <= 1:
        out = []
        with threadpool_limits(1, user_api="blas"):
            for item in items:
                out.append(func(item))
                report(out[-1])
        return out
    if not isinstance(items, Sequence):
        items = list(items)
    results: list = [None] * len(items)
    front, back = 0, len(items)
    helpers = processes - 1
    pool = _pool(helpers)
    in_flight: dict = {}

    def harvest(block: bool) -> None:
        nonlocal front
        finished = wait(in_flight, return_when=FIRST_COMPLETED)[0] if block else \
            [f for f in in_flight if f.done()]
        for future in finished:
            results[in_flight.pop(future)] = future.result()
            report(future.result())
        while front < back and len(in_flight) < 2 * helpers:
            in_flight[pool.submit(func, items[front])] = front
            front += 1

    try:
        with threadpool_limits(1, user_api="blas"):
            harvest(block=False)
            while front < back:
                back -= 1
                results[back] = func(items[back])
                report(results[back])
                harvest(block=False)
            while in_flight:
                harvest(block=True)
    except BrokenProcessPool:
        _POOL = None
        raise PcassocError("a worker process died (out of memory, or killed); run with "
                           "one process to see its error") from None
    finally:
        for future in in_flight:  # an error here: do not leave work queued in the pool
            future.cancel()
    return results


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
