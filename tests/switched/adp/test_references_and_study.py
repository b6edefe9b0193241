"""The nonlinear switched problem's references agree; the hybrid-adp study's run() is pure."""
import numpy as np
import pytest

from sensorplan.models.switched_nonlinear import SwitchedSensor
from sensorplan.solvers.switched.adp.problem import mode_functions
from sensorplan.solvers.switched.sensor_reference import enumerate_modes, minlp


def test_bonmin_matches_exhaustive_enumeration_on_a_short_horizon():
    model = SwitchedSensor(N=6, dt=0.5)
    exhaustive = enumerate_modes(model, max_switches=5)  # all 2^6 sequences
    assert exhaustive.n_solves == 3 * 2 ** 6
    mixed = minlp(model)
    assert mixed.cost == pytest.approx(exhaustive.cost, rel=1e-6)
    # the reported cost is the objective (6.1) of the returned modes and controls
    problem = mode_functions(model)
    assert problem.cost(exhaustive.modes, exhaustive.u) == pytest.approx(exhaustive.cost, rel=1e-8)


@pytest.mark.parametrize("variant", ["default", "dissertation"])
def test_study_run_is_pure_and_reports_gaps(variant):
    pytest.importorskip("sensorplan.solvers.switched.exact")
    from sensorplan.studies.catalog.hybrid_adp import STUDY

    point = {"horizon": 20, "variant": variant, "learning_rate": 5e-2, "critic_width": 30, "max_cycles": 2}
    a, b = STUDY.run(point, 11), STUDY.run(point, 11)
    assert a.keys() == b.keys()
    np.testing.assert_equal([a[k] for k in a], [b[k] for k in a])  # NaN == NaN here
    assert a["best_gap"] >= -1e-9  # no policy beats the exact optimum
    assert np.isfinite(a["gap_c0"]) and np.isfinite(a["gap_c2"])


def test_cli_adp_method_adds_cycles_and_history():
    import json
    import subprocess
    import sys

    pytest.importorskip("sensorplan.solvers.switched.exact")
    out = subprocess.run([sys.executable, "-m", "sensorplan.studies.cli", "solve", "switched-lq", "--method", "adp",
                          "--horizon", "8", "--seed", "1", "--json"], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["method"] == "adp" and len(result["modes"]) == 8 and len(result["x"]) == 9
    assert result["cycles"] == len(result["history"]) - 1
    assert result["history"][-1]["cost"] == pytest.approx(result["cost"], rel=1e-9)
