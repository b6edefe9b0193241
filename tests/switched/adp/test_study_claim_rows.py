"""Claims of hybrid-adp are reported only for the problems a run contains (no 'evaluation failed')."""
import pandas as pd

from sensorplan.studies.catalog import hybrid_adp as study
from sensorplan.studies.report import evaluate_claims


def _sensor_rows(gaps):
    return pd.DataFrame({"problem": "sensor", "skipped": False, "variant": "default", "learning_rate": 0.05,
                         "critic_width": 30, "final_gap": gaps, "monotone": True, "optimum": 2.145682,
                         "cycles": 40, "modes": "1" * 11 + "2" * 9, "switch_error": 0})


def test_sensor_only_run_reports_only_the_nonlinear_claim():
    entries = evaluate_claims(study.STUDY, _sensor_rows([0.001, 0.03, 0.002]))
    assert len(entries) == 1
    assert "nonlinear" in entries[0]["claim"]
    assert entries[0]["value"] == 2 / 3 and entries[0]["reproduced"] is False


def test_no_claim_fails_to_evaluate_on_a_sensor_only_run():
    entries = evaluate_claims(study.STUDY, _sensor_rows([0.001] * 5))
    assert all(e["statistic"] != "evaluation failed" for e in entries)
    assert entries[0]["reproduced"] is True
