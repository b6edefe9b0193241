"""Discovery: a broken study module is reported and never hides the others."""
from sensorplan.studies import catalog, engine
from sensorplan.studies import cli


def test_a_broken_module_is_reported_and_the_rest_still_run(tmp_path, monkeypatch, capfd):
    (tmp_path / "zz_broken.py").write_text("raise RuntimeError('half-written study')\n")
    monkeypatch.setattr(catalog, "__path__", [*catalog.__path__, str(tmp_path)])
    studies, broken = engine.discover()
    assert "demo" in studies
    assert broken == {"zz_broken": "fails to import: RuntimeError: half-written study"}
    assert cli.main(["study", "list"]) == 0
    assert "BROKEN module zz_broken" in capfd.readouterr().out
