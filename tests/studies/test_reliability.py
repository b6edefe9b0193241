"""Faults a user meets: Ctrl-C (inside a native solve, between rows, at start-up), a full disk,
two sweeps on one folder, a scheduler that never answers or has no worker, a stale lock.

Each test checks the exit code, that stderr is one line saying what happened and
what is kept, that the store is intact, and that a rerun resumes to the table of
an uninterrupted run.
"""
import json
import os
import resource
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import threading
import time

import pandas as pd
import pytest

from sensorplan.models.errors import INTERRUPT_STATUSES, InputError
from sensorplan.studies import engine
from sensorplan.studies import cluster
from sensorplan.studies.store import export

SLOW_ROWS = ["omega=1,2,3,5", "damping=0.1,0.5", "delay_s=0.3"]  # 8 points x 2 replicates, ~0.3 s a row
BETWEEN_ROWS = ["omega=1,2,3,5", "damping=0.1,0.5", "delay_s=0.15"]  # the same rows at half the time a row


def _command(cli_exe, study, folder, items=(), *extra):
    command = [cli_exe, "study", "run", str(study), "--out", str(folder), "--quiet", *extra]
    for item in items:
        command += ["--set", item]
    return command


def _wait_for_rows(stored_rows, folder, count, process, limit_s=120):
    deadline = time.time() + limit_s
    while stored_rows(folder) < count and process.poll() is None and time.time() < deadline:
        time.sleep(0.01)


def _interrupt(process, limit_s=10):
    """SIGINT, then the seconds until the process exits."""
    start = time.time()
    process.send_signal(signal.SIGINT)
    process.wait(timeout=limit_s)
    return time.time() - start


def _one_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    return lines[0]


def _integrity(folder):
    with sqlite3.connect(folder / "results.sqlite") as conn:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        return conn.execute("SELECT status, metrics FROM rows").fetchall()


# ---------------------------------------------------------------- Ctrl-C


def test_sigint_during_bonmin_and_ipopt_solves_stops_and_resumes(tmp_path, cli_exe, stored_rows, same_table):
    """bonmin swallows Ctrl-C and answers USER_INTERRUPT (IPOPT: User_Requested_Stop): the sweep stops
    (exit 130), no row with an interrupt status is stored, and the rerun gives the uninterrupted table."""
    study = engine.load_study("switched-lq")
    items = ["horizon=5", "replicates=4"]
    plan = engine.make_plan(study, quick=True, set_items=items)
    folder = tmp_path / "interrupted"
    command = _command(cli_exe, "switched-lq", folder, items, "--quick")
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_rows(stored_rows, folder, 1, process)
    time.sleep(0.3)  # most of a row's time is bonmin's branch and bound
    assert process.poll() is None, "the sweep ended before it was interrupted"
    elapsed = _interrupt(process)
    line = _one_line(process.stderr.read())
    assert process.returncode == 130 and elapsed < 5, (process.returncode, elapsed, line)
    assert line.startswith("sensorplan: interrupted") and "rows stored" in line and "resume" in line
    rows = _integrity(folder)
    assert 1 <= len(rows) < len(plan.tasks)
    assert all(status == "ok" and json.loads(m)["minlp_status"] not in INTERRUPT_STATUSES for status, m in rows)

    resumed = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    reference = engine.run_plan(plan, tmp_path / "reference", quiet=True)
    assert same_table(reference.frame.drop(columns=_times(reference.frame)),
                      pd.read_parquet(folder / "results.parquet").drop(columns=_times(reference.frame)))


def _times(frame):
    return [c for c in frame.columns if c.endswith("_time_s")]


def test_sigint_between_rows_stops_within_seconds_and_resumes(toy, toy_path, tmp_path, cli_exe, stored_rows,
                                                              same_table):
    folder = tmp_path / "between"
    command = _command(cli_exe, toy_path, folder, BETWEEN_ROWS)
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_rows(stored_rows, folder, 3, process)
    assert process.poll() is None, "the sweep ended before it was interrupted"
    elapsed = _interrupt(process)
    line = _one_line(process.stderr.read())
    kept = stored_rows(folder)
    assert process.returncode == 130 and elapsed < 2.5, (process.returncode, elapsed, line)
    assert f"interrupted: {kept} rows stored in {folder}" in line
    assert not (folder / "results.sqlite.lock").exists()
    resumed = subprocess.run(command, capture_output=True, text=True, timeout=240)
    assert resumed.returncode == 0, resumed.stderr
    reference = engine.run_plan(engine.make_plan(toy, set_items=BETWEEN_ROWS), tmp_path / "reference", quiet=True)
    assert same_table(reference.frame, pd.read_parquet(folder / "results.parquet"))


def _wait_for(condition, process, timeout=60.0):
    """Poll ``condition`` until it holds (the interpreter's own start-up is not the CLI's to handle)."""
    deadline = time.monotonic() + timeout
    while not condition() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)


def test_sigint_at_start_up_is_one_line(toy_path, tmp_path, cli_exe):
    process = subprocess.Popen(_command(cli_exe, toy_path, tmp_path / "start", SLOW_ROWS),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(lambda: (tmp_path / "start").exists(), process)  # the CLI runs: planning, opening the store
    elapsed = _interrupt(process)
    line = _one_line(process.stderr.read())
    assert process.returncode == 130 and elapsed < 2.5, (process.returncode, elapsed, line)
    assert line.startswith("sensorplan: interrupted") and "rows stored" in line


# ---------------------------------------------------------------- full disk


def _file_size_limit(limit_bytes):
    def apply():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))
    return apply


def _small_tmpfs(path, size="64k"):
    """Mount a small tmpfs at ``path`` (root only); False when mounting is not permitted."""
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    path.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                          capture_output=True)
    return done.returncode == 0


@pytest.mark.parametrize("disk", ["ulimit-f", "tmpfs"])
def test_full_disk_keeps_the_committed_rows_and_resumes(disk, toy, toy_path, tmp_path, cli_exe, stored_rows,
                                                         same_table):
    items = ["omega=1,2,3,5,8", "damping=0.1,0.3,0.5,0.7"]  # 20 points x 2 replicates
    limit = None
    folder = tmp_path / "disk" / "out"
    if disk == "tmpfs":
        if not _small_tmpfs(tmp_path / "disk", "256k"):
            pytest.skip("mounting a tmpfs is not permitted here")
    else:
        folder.mkdir(parents=True)
        limit = _file_size_limit(120_000)
    try:
        command = _command(cli_exe, toy_path, folder, items)
        full = subprocess.run(command, capture_output=True, text=True, timeout=240, preexec_fn=limit)
        line = _one_line(full.stderr)
        assert full.returncode == 2, line
        kept = stored_rows(folder)
        assert "--out" in line and "intact" in line and "rerun" in line, line
        assert 0 < kept < 40 or "tables" in line, (kept, line)
        _integrity(folder)
        copy = tmp_path / "copy"
        shutil.copytree(folder, copy)  # "space is back": the same store on a roomy disk
    finally:
        if disk == "tmpfs":
            subprocess.run(["umount", "-l", str(tmp_path / "disk")], capture_output=True)
    resumed = subprocess.run(_command(cli_exe, toy_path, copy, items), capture_output=True, text=True,
                             timeout=240)
    assert resumed.returncode == 0, resumed.stderr
    reference = engine.run_plan(engine.make_plan(toy, set_items=items), tmp_path / "reference", quiet=True)
    assert same_table(reference.frame, pd.read_parquet(copy / "results.parquet"))


def _read_only_folder(path):
    """Make ``path`` read-only: a read-only tmpfs remount as root (permissions do not bind root), else chmod."""
    if os.geteuid() != 0:
        path.chmod(0o555)
        return True
    done = subprocess.run(["mount", "-o", "remount,ro", str(path)], capture_output=True)
    return done.returncode == 0


def test_read_only_out_is_one_line_for_run_and_report(toy_path, tmp_path, cli_exe):
    folder = tmp_path / "ro"
    mounted = os.geteuid() == 0
    if mounted and not _small_tmpfs(folder, "4m"):
        pytest.skip("mounting a tmpfs is not permitted here")
    try:
        first = subprocess.run(_command(cli_exe, toy_path, folder, (), "--quick"), capture_output=True, text=True,
                               timeout=240)
        assert first.returncode == 0, first.stderr
        if not _read_only_folder(folder):
            pytest.skip("cannot make the folder read-only")
        before = sorted(os.listdir(folder))
        for command in (_command(cli_exe, toy_path, folder, (), "--quick"),
                        [cli_exe, "study", "report", str(toy_path), "--out", str(folder)]):
            done = subprocess.run(command, capture_output=True, text=True, timeout=240)
            line = _one_line(done.stderr)
            assert done.returncode == 2 and "--out" in line, line
        assert sorted(os.listdir(folder)) == before
    finally:
        if mounted:
            subprocess.run(["umount", "-l", str(folder)], capture_output=True)
        elif folder.exists():
            folder.chmod(0o755)


# ---------------------------------------------------------------- concurrency


def test_two_sweeps_on_one_folder(toy, toy_path, tmp_path, cli_exe, same_table):
    """Either refused clearly by the writer lock, or both finish: never a crash or a torn table."""
    folder = tmp_path / "shared"
    items = ["omega=1,2,3", "damping=0.1,0.5", "delay_s=0.05"]
    command = _command(cli_exe, toy_path, folder, items)
    runs = [subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for _ in range(2)]
    results = [(p.wait(timeout=240), p.stderr.read()) for p in runs]
    codes = sorted(code for code, _ in results)
    assert codes in ([0, 0], [0, 2]), results
    for code, err in results:
        if code == 2:
            assert "another sweep" in _one_line(err) and "--out" in err
    reference = engine.run_plan(engine.make_plan(toy, set_items=items), tmp_path / "reference", quiet=True)
    assert same_table(reference.frame, pd.read_parquet(folder / "results.parquet"))
    assert same_table(reference.frame, pd.read_csv(folder / "results.csv")[reference.frame.columns]
                      .astype(reference.frame.dtypes.to_dict()))


def test_concurrent_exports_never_collide(toy, tmp_path):
    outcome = engine.run_plan(engine.make_plan(toy, quick=True), tmp_path, quiet=True)
    errors = []

    def export_repeatedly():
        try:
            for _ in range(25):
                export(outcome.frame, tmp_path)
        except Exception as exc:  # noqa: BLE001 - collected for the assertion
            errors.append(exc)

    threads = [threading.Thread(target=export_repeatedly) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    assert not list(tmp_path.glob(".results*"))  # no temporary file left
    assert len(pd.read_parquet(tmp_path / "results.parquet")) == len(outcome.frame)


def test_stale_lock_of_a_dead_process_is_taken_over(toy, tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    tmp_path.joinpath("results.sqlite.lock").write_text(f"{dead} {socket.gethostname()} 0\n")
    outcome = engine.run_plan(engine.make_plan(toy, quick=True), tmp_path, quiet=True)
    assert outcome.computed == len(outcome.plan.tasks)
    assert not tmp_path.joinpath("results.sqlite.lock").exists()


def test_a_foreign_sqlite_file_is_refused_untouched(toy, tmp_path):
    path = tmp_path / "results.sqlite"
    with sqlite3.connect(path) as conn:
        conn.execute("CREATE TABLE notes (text TEXT)")
    conn.close()
    before = path.read_bytes(), sorted(os.listdir(tmp_path))
    with pytest.raises(InputError, match="another program"):
        engine.run_plan(engine.make_plan(toy, quick=True), tmp_path, quiet=True)
    assert (path.read_bytes(), sorted(os.listdir(tmp_path))) == before


# ---------------------------------------------------------------- schedulers


def test_a_silent_listener_fails_within_30_s(toy_path, tmp_path, cli_exe):
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(4)
    port = listener.getsockname()[1]
    try:
        start = time.time()
        done = subprocess.run(_command(cli_exe, toy_path, tmp_path / "out", (), "--scheduler",
                                       f"tcp://127.0.0.1:{port}"), capture_output=True, text=True, timeout=60)
        elapsed = time.time() - start
    finally:
        listener.close()
    line = _one_line(done.stderr)
    assert done.returncode == 2 and elapsed < 30, (elapsed, line)
    assert "--scheduler" in line and "sent nothing" in line
    assert not (tmp_path / "out").exists()


def test_a_scheduler_without_workers_is_named_after_the_stated_wait(monkeypatch, capsys):
    from dask.distributed import LocalCluster

    monkeypatch.setattr(cluster, "WORKER_WAIT_S", 1.0)
    with LocalCluster(n_workers=0, processes=True, dashboard_address=None) as empty:
        with pytest.raises(InputError, match="has no worker after 1 s") as info:
            cluster.connect(empty.scheduler_address)
    assert info.value.field == "--scheduler"
    assert "waiting up to 1 s" in capsys.readouterr().err


@pytest.mark.slow
def test_a_killed_scheduler_ends_the_sweep_in_one_line(toy_path, tmp_path, cli_exe, stored_rows):
    """SIGKILL the scheduler mid-sweep: one line naming --scheduler and the stored rows, exit 2."""
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    scheduler = subprocess.Popen([*dask, "--port", str(port), "--no-dashboard"], stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL)
    worker = None
    try:
        time.sleep(5)
        worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                                   "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        folder = tmp_path / "out"
        run = subprocess.Popen(_command(cli_exe, toy_path, folder, SLOW_ROWS, "--scheduler", address),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _wait_for_rows(stored_rows, folder, 2, run)
        scheduler.kill()
        run.wait(timeout=60)
        line = _one_line(run.stderr.read())
        assert run.returncode == 2 and "--scheduler" in line and "rows stored" in line, line
    finally:
        for process in (worker, scheduler):
            if process is not None and process.poll() is None:
                process.kill()
