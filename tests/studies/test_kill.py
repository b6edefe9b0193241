"""SIGKILL a sweep at random moments, resume it: the table is that of an uninterrupted run."""
import random
import signal
import sqlite3
import subprocess
import time

import pandas as pd
import pytest

from sensorplan.studies import engine

AXES = ["omega=1,2,3,5,8", "damping=0.1,0.3,0.5,0.7", "delay_s=0.04"]


# one kill in the default run; three kills in a row (resuming a store that was itself resumed) in the slow set
@pytest.mark.parametrize("kills", [1, pytest.param(3, marks=pytest.mark.slow)])
def test_sigkill_at_random_moments_then_resume(kills, toy, toy_path, tmp_path, cli_exe, same_table, stored_rows):
    plan = engine.make_plan(toy, set_items=AXES)
    total = len(plan.tasks)  # 20 points x 2 replicates
    folder = tmp_path / "killed"
    command = [cli_exe, "study", "run", str(toy_path), "--out", str(folder), "--quiet"]
    for item in AXES:
        command += ["--set", item]
    rng = random.Random(20261212)
    counts = []
    for _ in range(kills):
        start = stored_rows(folder)
        process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        target = start + rng.randint(1, 6)  # kill after a random number of new rows...
        deadline = time.time() + 60
        while stored_rows(folder) < target and process.poll() is None and time.time() < deadline:
            time.sleep(0.005)
        time.sleep(rng.uniform(0.0, 0.05))  # ...and a random fraction of a row later
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=30)
        assert process.returncode == -signal.SIGKILL, "the sweep ended before it was killed"
        counts.append(stored_rows(folder))
    assert counts == sorted(counts) and counts[-1] < total, counts  # progress kept, sweep unfinished
    resumed = subprocess.run(command, capture_output=True, text=True, timeout=240)
    assert resumed.returncode == 0, resumed.stderr

    with sqlite3.connect(folder / "results.sqlite") as conn:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        keys = conn.execute("SELECT study, point_key, replicate FROM rows").fetchall()
    assert len(keys) == len(set(keys)) == total  # no duplicate keys, no missing rows
    uninterrupted = engine.run_plan(plan, tmp_path / "reference", quiet=True)
    assert same_table(uninterrupted.frame, pd.read_parquet(folder / "results.parquet"))
