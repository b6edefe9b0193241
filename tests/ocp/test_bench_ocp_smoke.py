"""The OCP benchmark runs and its transcriptions agree (no timing is asserted)."""
import json
import os
import pathlib
import subprocess
import sys

SCRIPT = pathlib.Path(__file__).resolve().parents[2] / "benchmarks" / "bench_ocp.py"


def test_benchmark_runs_and_transcriptions_agree(tmp_path):
    # rockit is an optional extra (the bench extra): left out here; compiled artefacts go to a private cache
    result = subprocess.run([sys.executable, str(SCRIPT), "--cases", "vdp:6", "--repeats", "1", "--no-rockit",
                             "--json"], capture_output=True, text=True, timeout=300,
                            env={**os.environ, "SENSORPLAN_CACHE": str(tmp_path)})
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    (run,) = out["runs"]
    assert {r["variant"] for r in run["rows"]} == {"core", "core_c", "core_fatrop", "core_fatrop_c", "opti"}
    costs = [r["cost"] for r in run["rows"]]
    assert max(costs) - min(costs) <= 1e-7 * costs[0]
    assert len({r["iterations"] for r in run["rows"] if "fatrop" not in r["variant"]}) == 1  # the IPOPT ones
    assert "solve core/opti" in run["ratios"] or "solve core_c/opti" in run["ratios"]
    core, opti = (next(r for r in run["structure"] if r["form"] == form) for form in ("core", "opti"))
    # the same variables and Hessian for IPOPT; the core's bounds are variable bounds, Opti's constraint rows
    assert (core["n"], core["hess_nnz"], core["m_eq"]) == (opti["n"], opti["hess_nnz"], opti["m_eq"])
    assert core["m_ineq"] == 0 and opti["m_ineq"] == core["bounded"] > 0
    assert core["jac_nnz"] + core["bounded"] == opti["jac_nnz"]
