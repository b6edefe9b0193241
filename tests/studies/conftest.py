"""Shared helpers of the study-engine tests."""
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest
from pandas import testing as pd_testing

from sensorplan.studies import engine

HERE = Path(__file__).parent
TOY = HERE / "toy_study.py"


def cli_path() -> str:
    """The installed ``sensorplan`` console script of this interpreter."""
    beside = Path(sys.executable).with_name("sensorplan")
    return str(beside) if beside.exists() else shutil.which("sensorplan")


def run_cli(*args, cwd, timeout=240, env=None):
    return subprocess.run([cli_path(), *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          timeout=timeout, env=env)


def metrics_table(frame):
    """The stored table without the wall-clock column (every stored metric and key)."""
    return frame.drop(columns=["elapsed_s"]).reset_index(drop=True)


@pytest.fixture(scope="session")
def toy():
    return engine.load_study_file(TOY)


@pytest.fixture(scope="session")
def same_table():
    """``same_table(a, b)``: every stored key and metric equal (wall-clock column aside)."""
    def check(a, b):
        left, right = metrics_table(a), metrics_table(b)
        pd_testing.assert_frame_equal(left, right, check_exact=True)
        return True
    return check


@pytest.fixture(scope="session")
def cli():
    return run_cli


@pytest.fixture(scope="session")
def toy_path():
    return TOY


@pytest.fixture(scope="session")
def cli_exe():
    return cli_path()


def count_stored_rows(folder) -> int:
    """Rows in ``folder/results.sqlite`` (0 while the store does not exist yet or is locked)."""
    try:
        with sqlite3.connect(Path(folder) / "results.sqlite", timeout=5) as conn:
            return conn.execute("SELECT COUNT(*) FROM rows").fetchone()[0]
    except sqlite3.OperationalError:
        return 0


@pytest.fixture(scope="session")
def stored_rows():
    return count_stored_rows
