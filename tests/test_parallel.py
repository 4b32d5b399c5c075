"""Local process parallelism: results in input order, whoever computed them."""

from __future__ import annotations

import math

import pytest

from pcassoc.parallel import batches, ordered_map, resolve_processes


@pytest.mark.parametrize("processes", [1, 2, 3])
def test_ordered_map_keeps_input_order(processes):
    items = list(range(40))
    seen = []
    assert ordered_map(math.factorial, items, processes, on_result=seen.append) == \
        [math.factorial(i) for i in items]
    assert sorted(seen) == sorted(math.factorial(i) for i in items)


def test_ordered_map_raises_the_error_of_a_failed_item():
    with pytest.raises(ValueError):
        ordered_map(math.factorial, [3, -1, 4, 5, 6], 2)


def test_resolve_processes():
    assert resolve_processes(1) == 1
    assert resolve_processes(None) >= 1
    with pytest.raises(ValueError):
        resolve_processes(0)


def test_batches_cover_every_item_once():
    sizes = [7, 1, 30, 2, 2, 2, 9, 0, 5]
    spans = batches(sizes, 10)
    covered = [i for span in spans for i in range(len(sizes))[span]]
    assert covered == list(range(len(sizes)))
    assert all(sum(sizes[span]) >= 10 for span in spans[:-1])
    assert batches([], 10) == []


def test_a_kept_pool_whose_child_died_is_replaced():
    import os
    import signal
    import time

    import pcassoc.parallel as parallel

    assert ordered_map(math.factorial, list(range(8)), 2) == [math.factorial(i) for i in range(8)]
    pool = parallel._POOL[1]
    for process in list(pool._processes.values()):  # kill the kept child behind its back
        os.kill(process.pid, signal.SIGKILL)
        process.join()
    for _ in range(100):  # until the executor has seen it (its management thread)
        if pool._broken:
            break
        time.sleep(0.05)
    assert pool._broken
    assert ordered_map(math.factorial, list(range(8)), 2) == [math.factorial(i) for i in range(8)]


def pid_after(seconds: float) -> tuple[int, float]:
    """A slow item: the process that computed it and when it was done."""
    import os
    import time

    time.sleep(seconds)
    return os.getpid(), time.monotonic()


def test_a_wait_takes_from_the_back_of_what_it_waits_for():
    # while this process waits for the first items, it computes none of the items after
    # them: those are the children's, from the front (it may take some later, from the
    # back, when it waits for them all)
    import os
    import time

    from pcassoc.parallel import SharedWork

    ordered_map(math.factorial, list(range(8)), 2)  # the kept pool started
    work = SharedWork(pid_after, [0.1] * 12, 2)
    first = work.wait_for(range(4))
    waited = time.monotonic()
    assert os.getpid() in [pid for pid, _ in first]  # it helped with the first ones
    everything = work.results()
    assert everything[:4] == first
    assert all(when > waited for pid, when in everything[4:] if pid == os.getpid())
    assert {pid for pid, _ in everything[4:]} - {os.getpid()}  # the child had some
