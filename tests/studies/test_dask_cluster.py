"""A real cluster: a `dask scheduler` and two `dask worker` processes on 127.0.0.1, a study run
through `sensorplan study run --scheduler`, one worker killed mid-run: the serial table."""
import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sensorplan.studies import engine

DASK = Path(sys.executable).with_name("dask")


def _start(args, log):
    return subprocess.Popen([str(DASK), *args], stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def _stop(process):
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=30)


@contextlib.contextmanager
def dask_cluster(folder):
    """``(address, [worker processes])`` of a `dask scheduler` and two `dask worker` processes on 127.0.0.1."""
    info = Path(folder) / "scheduler.json"
    log = open(Path(folder) / "cluster.log", "w")
    scheduler = _start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                        "--scheduler-file", str(info)], log)
    workers = []
    try:
        deadline = time.time() + 60
        while not info.exists() and time.time() < deadline:
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        workers = [_start(["worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                           "--name", f"w{i}"], log) for i in range(2)]
        from dask.distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=120)
        yield address, workers
    finally:
        for process in [*workers, scheduler]:
            _stop(process)
        log.close()


@pytest.fixture
def cluster(tmp_path):
    if not DASK.exists():
        pytest.skip("the dask command line is not installed")
    with dask_cluster(tmp_path) as running:
        yield running


def test_scheduler_and_two_workers_one_killed_give_the_serial_table(cluster, cli_exe, toy, toy_path, tmp_path,
                                                                     same_table, stored_rows):
    address, workers = cluster
    sets = ["--set", "omega=1,2,3,5,8", "--set", "delay_s=0.2"]
    folder = tmp_path / "cluster"
    run = subprocess.Popen([cli_exe, "study", "run", str(toy_path), "--out", str(folder),
                            "--scheduler", address, "--quiet", *sets],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 180
    while stored_rows(folder) < 3 and time.time() < deadline and run.poll() is None:
        time.sleep(0.05)
    rows_before = stored_rows(folder)
    _stop(workers[0])  # the worker and its nanny: its tasks are rescheduled on the other worker
    out, err = run.communicate(timeout=300)
    assert run.returncode == 0, err
    plan = engine.make_plan(toy, set_items=["omega=1,2,3,5,8", "delay_s=0.2"])
    assert rows_before < len(plan.tasks) == 20, "the worker died after the sweep ended"
    clustered = engine.run_plan(plan, folder, quiet=True)  # resumes: nothing left to compute
    assert clustered.computed == 0 and clustered.failed == 0
    serial = engine.run_plan(plan, tmp_path / "serial", quiet=True)
    assert same_table(serial.frame, clustered.frame)


@pytest.fixture(scope="module")
def shared_cluster(tmp_path_factory):
    if not DASK.exists():
        pytest.skip("the dask command line is not installed")
    with dask_cluster(tmp_path_factory.mktemp("cluster")) as running:
        yield running[0]


@pytest.fixture(scope="module")
def local_client():
    client = engine.connect(workers=2)
    client.wait_for_workers(2, timeout=120)
    yield client
    engine.close(client)


@pytest.mark.slow
@pytest.mark.parametrize("name", engine.study_names())
def test_every_quick_study_gives_one_table_serial_local_and_cluster(name, shared_cluster, local_client, tmp_path,
                                                                     same_table):
    """Serial, `--workers 2` (LocalCluster) and `--scheduler` (scheduler + 2 workers): the same table."""
    plan = engine.make_plan(engine.load_study(name), quick=True)
    serial = engine.run_plan(plan, tmp_path / "serial", quiet=True)
    local = engine.run_plan(plan, tmp_path / "local", client=local_client, quiet=True)
    remote = engine.connect(scheduler=shared_cluster)
    try:
        clustered = engine.run_plan(plan, tmp_path / "cluster", client=remote, quiet=True)
    finally:
        engine.close(remote)
    def computed(frame):  # measured solver wall times (switched-lq's *_time_s) differ between any two runs
        return frame.drop(columns=[c for c in frame.columns if c.endswith("_time_s")])

    assert same_table(computed(serial.frame), computed(local.frame))
    assert same_table(computed(serial.frame), computed(clustered.frame))
