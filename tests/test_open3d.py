import threading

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


def test_one_thread_blocks_in_many_threads_leave_the_limit_as_it_was():
    utility = open3d().utility
    before = utility.get_max_threads()
    start = threading.Barrier(4)

    def job():
        start.wait()
        for _ in range(50):
            with one_open3d_thread():
                assert utility.get_max_threads() == 1

    threads = [threading.Thread(target=job) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert utility.get_max_threads() == before
