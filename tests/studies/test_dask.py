"""A real dask.distributed LocalCluster of 2 worker processes gives the serial table, bit for bit."""
import os
import signal
import threading
import time

import pytest

from sensorplan.studies import engine


@pytest.fixture(scope="module")
def client():
    client = engine.connect(workers=2)  # the code path of `--workers 2`
    client.wait_for_workers(2, timeout=120)
    yield client
    engine.close(client)


def test_two_workers_give_the_serial_table(client, toy, tmp_path, same_table):
    # 48 rows (more than the engine keeps in flight), with failing points: their error text must match too
    plan = engine.make_plan(toy, set_items=["damping=0.1,0.3,0.5,0.7"])
    serial = engine.run_plan(plan, tmp_path / "serial", quiet=True)
    parallel = engine.run_plan(plan, tmp_path / "dask", client=client, quiet=True)
    assert len(serial.frame) == 48 and serial.failed == 8
    assert same_table(serial.frame, parallel.frame)
    workers = {w["id"] for w in client.scheduler_info()["workers"].values()}
    assert len(workers) == 2


def test_an_existing_scheduler_gives_the_serial_table_for_the_demo(client, tmp_path, same_table):
    plan = engine.make_plan(engine.load_study("demo"), quick=True)  # real IPOPT solves on the workers
    serial = engine.run_plan(plan, tmp_path / "serial", quiet=True)
    remote = engine.connect(scheduler=client.scheduler.address)  # the code path of `--scheduler ADDRESS`
    try:
        parallel = engine.run_plan(plan, tmp_path / "dask", client=remote, quiet=True)
    finally:
        engine.close(remote)  # closes this client only, never the cluster it joined
    assert client.scheduler_info()["workers"], "closing the remote client must not stop the cluster"
    assert serial.failed == 0 and same_table(serial.frame, parallel.frame)


def test_a_worker_killed_mid_sweep_loses_nothing(client, toy, tmp_path, same_table, stored_rows):
    plan = engine.make_plan(toy, set_items=["omega=1,2,3,5,8", "delay_s=0.15"])
    folder = tmp_path / "dask"
    killed = {}

    def kill_one_worker():
        deadline = time.time() + 120
        while stored_rows(folder) < 4 and time.time() < deadline:
            time.sleep(0.02)
        pids = client.run(os.getpid)
        address, pid = sorted(pids.items())[0]
        killed.update(pid=pid, rows_before=stored_rows(folder))
        os.kill(pid, signal.SIGKILL)

    killer = threading.Thread(target=kill_one_worker)
    killer.start()
    parallel = engine.run_plan(plan, folder, client=client, quiet=True)
    killer.join()
    assert killed["rows_before"] < len(plan.tasks), "the worker died after the sweep ended"
    assert killed["pid"] not in client.run(os.getpid).values()
    serial = engine.run_plan(plan, tmp_path / "serial", quiet=True)
    assert parallel.failed == 0 and len(parallel.frame) == len(plan.tasks) == 20
    assert same_table(serial.frame, parallel.frame)


def _run_span(folder) -> tuple[float, float]:
    """(start, end) wall-clock seconds of the last run stored in ``folder``."""
    import sqlite3

    with sqlite3.connect(folder / "results.sqlite") as conn:
        started, wall = conn.execute("SELECT started_at, wall_time_s FROM runs ORDER BY id DESC").fetchone()
    return started, started + wall


def test_a_reproduction_fills_the_workers_with_the_next_study(client, toy, tmp_path, same_table):
    """`run_plans` on a cluster starts the next study while the last rows of the one before still run,
    and every study gets the table of its own serial run, in plan order."""
    slow = engine.make_plan(toy, set_items=["omega=1,2,3,5", "damping=0.1", "delay_s=0.4"])
    fast = engine.make_plan(toy, set_items=["omega=1,2,3,5,8", "damping=0.3"])
    jobs = [(slow, tmp_path / "slow"), (fast, tmp_path / "fast")]
    outcomes = list(engine.run_plans(jobs, client=client, quiet=True))
    assert [o.plan for o in outcomes] == [slow, fast]
    for outcome, (plan, _) in zip(outcomes, jobs):
        serial = engine.run_plan(plan, tmp_path / "serial" / str(id(plan)), quiet=True)
        assert same_table(serial.frame, outcome.frame)
    assert _run_span(tmp_path / "fast")[0] < _run_span(tmp_path / "slow")[1]
