import threading

import pytest

from pcassoc._open3d import one_open3d_thread, open3d


def test_one_thread_blocks_overlapping_in_threads_restore_the_limit_once():
    """Two tile jobs on threads of one worker: A opens, B opens, A closes, B closes.
    The limit stays 1 while either is open and is the old one after both."""
    utility = open3d().utility
    before = utility.get_max_threads()
    a, b = one_open3d_thread(), one_open3d_thread()
    a.__enter__()
    b.__enter__()
    assert utility.get_max_threads() == 1
    a.__exit__(None, None, None)
    assert utility.get_max_threads() == 1  # B still runs on one thread
    b.__exit__(None, None, None)
    assert utility.get_max_threads() == before


def run_in_threads(job, n_threads: int) -> None:
    """Run ``job`` on ``n_threads`` threads at once; the first exception raised in any of
    them is re-raised here, in the test's thread (an exception left in a worker thread
    is only a warning to pytest, so a failing check there would pass unseen)."""
    start = threading.Barrier(n_threads)
    errors: list[BaseException] = []

    def guarded():
        try:
            start.wait()
            job()
        except BaseException as error:  # noqa: BLE001  handed to the main thread
            errors.append(error)

    threads = [threading.Thread(target=guarded) for _ in range(n_threads)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    if errors:
        raise errors[0]


def test_run_in_threads_reraises_a_failure_of_a_worker_thread():
    def job():
        assert threading.current_thread() is threading.main_thread(), "in a worker"

    with pytest.raises(AssertionError, match="in a worker"):
        run_in_threads(job, 2)


def test_one_thread_blocks_in_many_threads_leave_the_limit_as_it_was():
    utility = open3d().utility
    before = utility.get_max_threads()

    def job():
        for _ in range(50):
            with one_open3d_thread():
                assert utility.get_max_threads() == 1

    run_in_threads(job, 4)
    assert utility.get_max_threads() == before
