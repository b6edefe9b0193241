"""Every script of examples/ runs as ``python examples/NAME.py`` from an empty folder (a smoke suite)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parents[2] / "examples").glob("*.py"))


def test_there_is_one_example_per_tutorial_and_problem():
    names = {p.stem for p in EXAMPLES}
    assert {"tutorial_ocp", "tutorial_verify", "tutorial_dask_sweep", "treasure_hunt", "camera_intruder",
            "optimized_visibility", "switched_lq"} <= names


# docs/guide.md runs my_study.py on a LocalCluster through --scheduler in the default run
# (tests/guide/test_guide.py); the same sweep as an example script is in the slow set.
SLOW_EXAMPLES = {"tutorial_dask_sweep"}


@pytest.mark.parametrize("script", [pytest.param(p, marks=pytest.mark.slow) if p.stem in SLOW_EXAMPLES else p
                                    for p in EXAMPLES], ids=[p.stem for p in EXAMPLES])
def test_example_runs(script, tmp_path):
    proc = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True,
                          timeout=120, env=dict(os.environ, MPLBACKEND="Agg", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1"))
    assert proc.returncode == 0, f"{script.name} exited {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
