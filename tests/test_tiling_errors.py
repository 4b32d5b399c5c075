"""Tiled runs' one error policy, in this process and on Dask worker processes alike: an
unreadable tile is that tile's failure, with the same report; a bug stops the run with
its own exception and traceback (the worker's, sent back by Dask)."""

from __future__ import annotations

import csv
import logging
import os
import struct
import subprocess

import laspy
import numpy as np
import pytest
from distributed import LocalCluster, WorkerPlugin

from cli_run import PCASSOC
from conftest import REPO
from pcassoc.errors import PcassocError
from pcassoc.tiling import associate_tiles
from pcassoc.workflow import AssociationOptions

SAMPLE = REPO / "samples" / "delft" / "delft_lidar.laz"
#: two 40 m x 48 m tiles of the sample (row houses, ground), 80 m apart: more than the
#: halo, so neither job reads the other tile
WEST = (84400.0, 447350.0, 84440.0, 447398.0)
EAST = (84520.0, 447350.0, 84560.0, 447398.0)
#: scatterers per tile, each on one of its LiDAR points
PS_PER_TILE = 12


def _garbage_points(path, rng) -> None:
    """Garbage in a LAZ file's first chunk of compressed points (past the 8 bytes of the
    chunk table's position): its header is sound, so it is indexed; decoding fails."""
    start = laspy.read(str(path)).header.offset_to_point_data + 8 + 200
    data = bytearray(path.read_bytes())
    data[start:start + 5000] = rng.integers(0, 256, 5000, dtype=np.uint8).tobytes()
    path.write_bytes(bytes(data))


def _corrupt_record(path) -> None:
    """A LAS file's 101st point record moved over 1000 km east, far past the header's
    xmax: indexed by its header, refused when read."""
    header = laspy.read(str(path)).header
    data = bytearray(path.read_bytes())
    struct.pack_into("<i", data, header.offset_to_point_data + 100 * header.point_format.size,
                     2**30)
    path.write_bytes(bytes(data))


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """{west tile, and the east tile made unreadable two ways: "east.laz" (garbage
    compressed points) and "east.las" (a corrupt point record)}, and the scatterer table
    (as many in each tile)."""
    folder = tmp_path_factory.mktemp("scene")
    las = laspy.read(str(SAMPLE))
    x, y, z = np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)
    rng = np.random.default_rng(5)
    paths, rows = {}, []
    for name, (xmin, ymin, xmax, ymax), suffixes in (("west", WEST, [".laz"]),
                                                     ("east", EAST, [".laz", ".las"])):
        keep = (x >= xmin) & (x < xmax) & (y >= ymin) & (y < ymax)
        part = laspy.LasData(las.header)
        part.points = las.points[keep].copy()
        for suffix in suffixes:
            path = folder / f"{name}{suffix}"
            part.write(str(path))
            paths[path.name] = path
        for k in rng.choice(np.flatnonzero(keep), PS_PER_TILE, replace=False):
            rows.append((x[k], y[k], z[k]))
    _garbage_points(paths["east.laz"], rng)
    _corrupt_record(paths["east.las"])
    table = folder / "ps.csv"
    with open(table, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["id", "x", "y", "z", "cxx", "cxy", "cxz", "cyy", "cyz", "czz"])
        for k, p in enumerate(rows):
            writer.writerow([f"P{k:02d}", *(f"{v:.3f}" for v in p), 0.25, 0, 0, 0.25, 0, 1.0])
    return paths, table


@pytest.fixture(scope="module")
def scheduler():
    """The address of a local Dask cluster: one single-threaded worker process (which
    does not log the errors of its tasks: they come back here)."""
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=logging.CRITICAL,
                      scheduler_kwargs={"dashboard_address": ":0"}) as cluster:
        yield cluster.scheduler_address


#: links to the LiDAR points only: what these tests check happens before the facets would
POINTS_ONLY = AssociationOptions(facets=None)


def _outcome(sources, table, out, scheduler):
    """(the message that stopped the run, the report and links.csv of the run with
    keep_going) of a tiled run that has a failing tile; checks the first wrote nothing."""
    with pytest.raises(PcassocError) as stop:
        associate_tiles(sources, table, out / "stop", POINTS_ONLY, scheduler=scheduler)
    assert not (out / "stop" / "links.csv").exists()
    going = associate_tiles(sources, table, out / "going", POINTS_ONLY, scheduler=scheduler,
                            keep_going=True)
    return str(stop.value), going.report, going.outputs["csv"].read_text()


def test_an_unreadable_tile_fails_alike_in_process_and_on_dask(scene, scheduler, tmp_path):
    paths, table = scene
    east = paths["east.las"]
    sources = [paths["west.laz"], east]
    here = _outcome(sources, table, tmp_path / "here", None)
    message, report, links = here
    # the reader's one-line reason, after the tile's name
    reason = f"{east}: the points reach x = "
    assert message.startswith(reason) and "\n" not in message, message
    assert message.endswith("(--keep-going to go on with the other tiles)"), message
    assert f"\n  failed: {reason}" in report, report
    # the failed tile's scatterers unlinked, reason tile_failed; the other tile's linked
    rows = list(csv.DictReader(links.splitlines()))
    east_rows = [r for r in rows if float(r["ps_x"]) >= EAST[0]]
    west_rows = [r for r in rows if float(r["ps_x"]) < WEST[2]]
    assert len(east_rows) == len(west_rows) == PS_PER_TILE
    assert all(r["reason"] == "tile_failed" for r in east_rows)
    assert sum(r["status"] == "linked" for r in west_rows) >= PS_PER_TILE // 2
    # the same message, report and table on a Dask worker process
    assert _outcome(sources, table, tmp_path / "dask", scheduler) == here


def test_an_undecodable_laz_tile_fails_alike_in_process_and_on_dask(scene, scheduler,
                                                                    tmp_path):
    """The same error type and message, up to the LAZ decoder's own words in brackets:
    lazrs decodes in parallel in this process ('IoError: failed to fill whole buffer')
    and on one thread in a Dask worker's job ('failed to fill whole buffer')."""
    paths, table = scene
    east = paths["east.laz"]
    failures = []
    for name, address in (("here", None), ("dask", scheduler)):
        with pytest.raises(PcassocError) as stop:
            associate_tiles([east], table, tmp_path / name, POINTS_ONLY, scheduler=address)
        failures.append((type(stop.value), str(stop.value).split(" (")[0]))
    assert failures[0] == failures[1]
    assert failures[0][1] == f"{east}: corrupt or truncated point data"


def _broken_downsample(*args, **kwargs):
    """Stands in for the downsampling step of a tile job: a bug, raised on purpose."""
    raise ZeroDivisionError(f"broken on purpose in process {os.getpid()}")


class BreakDownsample(WorkerPlugin):
    """Replaces the downsampling step of tile jobs by :func:`_broken_downsample` on every
    worker, until the plugin is unregistered."""

    name = "break-downsample"

    def setup(self, worker):
        import pcassoc.tiling

        self.original = pcassoc.tiling.voxel_downsample
        pcassoc.tiling.voxel_downsample = _broken_downsample

    def teardown(self, worker):
        import pcassoc.tiling

        pcassoc.tiling.voxel_downsample = self.original


def _raised_by_the_broken_function(error: pytest.ExceptionInfo) -> int:
    """The process the bug was raised in, checked to be the broken function's with its
    traceback."""
    names = [entry.name for entry in error.traceback]
    assert "_broken_downsample" in names and "_run_tile_job" in names, names
    return int(str(error.value).rsplit(" ", 1)[1])


def test_a_bug_in_a_tile_job_stops_the_run_in_process(scene, tmp_path, monkeypatch):
    import pcassoc.tiling

    paths, table = scene
    monkeypatch.setattr(pcassoc.tiling, "voxel_downsample", _broken_downsample)
    with pytest.raises(ZeroDivisionError) as error:  # with keep_going too
        associate_tiles([paths["west.laz"]], table, tmp_path / "out", keep_going=True)
    assert _raised_by_the_broken_function(error) == os.getpid()
    assert not (tmp_path / "out" / "links.csv").exists()


def _greedy_downsample(*args, **kwargs):
    """Stands in for the downsampling step of a tile job: it runs out of memory (asks for
    an exbibyte, which no allocator gives)."""
    return np.empty((2**30, 2**27))


def test_a_tile_job_out_of_memory_fails_its_tile(scene, tmp_path, monkeypatch):
    """A MemoryError is the tile's failure (too large for this machine), as a Dask
    worker's death is: reported, and the run goes on with keep_going."""
    import pcassoc.tiling

    paths, table = scene
    west = paths["west.laz"]
    monkeypatch.setattr(pcassoc.tiling, "voxel_downsample", _greedy_downsample)
    with pytest.raises(PcassocError) as stop:
        associate_tiles([west], table, tmp_path / "stop", POINTS_ONLY)
    assert str(stop.value).startswith(f"{west}: out of memory (Unable to allocate "), stop.value
    going = associate_tiles([west], table, tmp_path / "going", POINTS_ONLY, keep_going=True)
    assert f"\n  failed: {west}: out of memory (Unable to allocate " in going.report
    rows = list(csv.DictReader(open(going.outputs["csv"])))
    assert len(rows) == 2 * PS_PER_TILE and all(r["reason"] == "tile_failed" for r in rows)


@pytest.fixture
def broken_scheduler(scheduler):
    """The address of the local Dask cluster whose worker runs :class:`BreakDownsample`
    (until the test ends)."""
    from distributed import Client

    with Client(scheduler) as client:
        client.register_plugin(BreakDownsample())
        try:
            yield scheduler
        finally:
            client.unregister_worker_plugin(BreakDownsample.name)


def test_a_bug_in_a_tile_job_on_a_dask_worker_stops_the_run(scene, broken_scheduler,
                                                            tmp_path):
    paths, table = scene
    with pytest.raises(ZeroDivisionError) as error:  # with keep_going too
        associate_tiles([paths["west.laz"]], table, tmp_path / "out",
                        scheduler=broken_scheduler, keep_going=True)
    # raised in the worker's process, and its traceback came with it
    assert _raised_by_the_broken_function(error) != os.getpid()
    assert not (tmp_path / "out" / "links.csv").exists()


def _pcassoc_at_once(*runs: list, env=None) -> list[tuple[int, str]]:
    """(exit code, stderr) of each ``pcassoc RUN``, run at the same time."""
    processes = [subprocess.Popen([*PCASSOC, *map(str, args)], stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True, env=env)
                 for args in runs]
    stderrs = [process.communicate(timeout=300)[1] for process in processes]
    return [(process.returncode, stderr) for process, stderr in zip(processes, stderrs)]


def _assert_the_bug_stopped_the_command(plain, debug, message: str) -> None:
    """Without --debug one line, with it the traceback through the broken function (on a
    worker: Dask's copy of the worker's traceback)."""
    assert plain == (1, f"pcassoc: internal error: ZeroDivisionError: {message} (rerun "
                        "with --debug for the traceback)\n"), plain
    code, stderr = debug
    assert code == 1, stderr
    assert "Traceback (most recent call last)" in stderr
    assert "in _broken_downsample" in stderr and "in _run_tile_job" in stderr, stderr
    assert stderr.rstrip().endswith(f"ZeroDivisionError: {message}"), stderr


def test_a_bug_on_a_dask_worker_through_the_command_line(scene, broken_scheduler, tmp_path):
    paths, table = scene
    link = ["link", "--lidar", paths["west.laz"], "--ps", table, "--keep-going",
            "--scheduler", broken_scheduler]
    plain, debug = _pcassoc_at_once(["-q", *link, "--out", tmp_path / "plain"],
                                    ["-q", "--debug", *link, "--out", tmp_path / "debug"])
    _, stderr = plain
    worker = stderr.split(" in process ")[-1].split(" ")[0]
    assert worker.isdigit() and int(worker) != os.getpid(), stderr
    _assert_the_bug_stopped_the_command(plain, debug, f"broken on purpose in process {worker}")


#: run by every Python process of a command-line run (a sitecustomize module on
#: PYTHONPATH): the command and the Dask workers it starts
_BREAK_EVERYWHERE = '''\
import pcassoc.tiling


def _broken_downsample(*args, **kwargs):
    raise ZeroDivisionError("broken on purpose")


pcassoc.tiling.voxel_downsample = _broken_downsample
'''


@pytest.mark.parametrize("workers", [
    pytest.param(None, id="in-process"),
    pytest.param(1, id="local-cluster", marks=pytest.mark.slow)])  # ~10 s: a cluster's start
def test_a_bug_in_a_tile_job_through_the_command_line(scene, tmp_path, workers):
    """In this process, and on the command's own LocalCluster (--workers), whose
    workers' logs of the bug must not reach the command's stderr."""
    paths, table = scene
    tiles = tmp_path / "tiles"  # a folder: a tiled run, in this process without --workers
    tiles.mkdir()
    (tiles / "west.laz").write_bytes(paths["west.laz"].read_bytes())
    (tmp_path / "sitecustomize.py").write_text(_BREAK_EVERYWHERE)
    # with -q, dask.distributed's own INFO and WARNING lines (cluster start and close) stay
    # out of stderr too: the command's level holds for its loggers
    env = {k: v for k, v in os.environ.items() if k != "DASK_LOGGING__DISTRIBUTED"}
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path),
                                         *filter(None, [os.environ.get("PYTHONPATH")])])
    link = ["link", "--lidar", tiles, "--ps", table, "--keep-going",
            *(["--workers", workers] if workers else [])]
    plain, debug = _pcassoc_at_once(["-q", *link, "--out", tmp_path / "plain"],
                                    ["-q", "--debug", *link, "--out", tmp_path / "debug"],
                                    env=env)
    _assert_the_bug_stopped_the_command(plain, debug, "broken on purpose")


def _dying_downsample(*args, **kwargs):
    """Stands in for the downsampling step of a tile job: its worker process dies."""
    os._exit(3)


class KillWorkers(WorkerPlugin):
    """Makes the downsampling step of tile jobs kill the worker running it."""

    name = "kill-workers"

    def setup(self, worker):
        import pcassoc.tiling

        pcassoc.tiling.voxel_downsample = _dying_downsample


@pytest.mark.slow  # ~10 s: a cluster of its own and a worker's restart
def test_a_worker_that_dies_fails_its_tile(scene, tmp_path):
    """Dask's KilledWorker is infrastructure: the tile failed (reported; the run goes on
    with keep_going), not a bug."""
    import dask
    from distributed import Client

    paths, table = scene
    west = paths["west.laz"]
    # one death is enough for Dask to give up on the task (the default retries it on 3)
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), \
            LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                         dashboard_address=None, silence_logs=logging.CRITICAL,
                         scheduler_kwargs={"dashboard_address": ":0"}) as cluster, \
            Client(cluster) as client:
        client.register_plugin(KillWorkers())
        with pytest.raises(PcassocError) as stop:
            associate_tiles([west], table, tmp_path / "stop", POINTS_ONLY,
                            scheduler=cluster.scheduler_address)
        going = associate_tiles([west], table, tmp_path / "going", POINTS_ONLY,
                                scheduler=cluster.scheduler_address, keep_going=True)
    died = f"{west}: the worker running it died (KilledWorker: Attempted to run task "
    assert str(stop.value).startswith(died) and "\n" not in str(stop.value), stop.value
    assert f"\n  failed: {died}" in going.report, going.report
    rows = list(csv.DictReader(open(going.outputs["csv"])))
    assert len(rows) == 2 * PS_PER_TILE and all(r["reason"] == "tile_failed" for r in rows)


def test_a_lost_cluster_stops_the_run_with_one_line():
    """Dask's futures cancelled (the connection to the scheduler lost): no tile can run,
    so the run stops, keep_going or not, with one line (not as a bug)."""
    from distributed.client import FutureCancelledError

    from pcassoc.tile_errors import tile_failure
    from pcassoc.tiling import TileJob

    job = TileJob(0, "tiles/a.laz", ("tiles/a.laz",), (0.0, 0.0, 1.0, 1.0), np.arange(3))
    with pytest.raises(PcassocError) as stop:
        tile_failure(job, FutureCancelledError("run_tile_job-1", "scheduler-connection-lost"))
    message = str(stop.value)
    assert message.startswith("tiles/a.laz: the Dask cluster was lost while the tile ran "
                              "(FutureCancelledError: run_tile_job-1 cancelled for reason: "
                              "scheduler-connection-lost.)") and "\n" not in message, message
