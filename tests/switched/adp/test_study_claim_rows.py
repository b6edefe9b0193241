"""hybrid-adp claims over a run that holds only nonlinear-sensor rows: the other claims are inconclusive (n = 0)."""
import pandas as pd

from sensorplan.studies.catalog import hybrid_adp
from sensorplan.studies.report import evaluate_claims


def _sensor_rows(gaps):
    return pd.DataFrame({"problem": "sensor", "skipped": False, "variant": "default", "learning_rate": 0.05,
                         "critic_width": 30, "final_gap": gaps, "monotone": True, "optimum": 2.145682,
                         "cycles": 40, "modes": "1" * 11 + "2" * 9, "switch_error": 0, "status": "ok"})


def _by_id(entries):
    return {e["id"]: e for e in entries}


def test_sensor_only_run_decides_only_the_nonlinear_claim():
    entries = _by_id(evaluate_claims(hybrid_adp.STUDY, _sensor_rows([0.001, 0.03, 0.002, 0.001, 0.001])))
    sensor = entries.pop("adp-sensor-within-2-percent")
    assert sensor["n"] == 5 and sensor["value"] == 4 / 5 and sensor["verdict"] == "inconclusive"
    assert all(e["verdict"] == "inconclusive" and e["n"] == 0 for e in entries.values())


def test_every_seed_within_two_percent_reproduces_the_nonlinear_claim():
    entries = _by_id(evaluate_claims(hybrid_adp.STUDY, _sensor_rows([0.001] * 8)))
    assert entries["adp-sensor-within-2-percent"]["verdict"] == "reproduced"
    assert all("error" not in e["details"] for e in entries.values())
