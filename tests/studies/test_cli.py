"""The study CLI: bad input is one line and exit 2 before anything is written; the commands work."""
import html
import json

import pytest

from sensorplan.studies import cli
from sensorplan.studies.format import plain

BAD_TOML = "[grid\nomega = [1]\n"


def _configs(folder):
    files = {"syntax.toml": BAD_TOML, "unknown.toml": "speed = 3\n", "type.toml": '[grid]\nomega = ["x"]\n',
             "empty.toml": "[grid]\nomega = []\n", "axis.toml": "[grid]\nwind = [1]\n",
             "reps.yaml": "replicates: -2\n", "list.yaml": "- 1\n- 2\n", "conf.ini": "[grid]\n",
             "float.json": '{"grid": {"omega": [1.5]}}'}
    for name, text in files.items():
        (folder / name).write_text(text)


BAD = {
    "unknown study": ["study", "run", "no-such-study"],
    "missing study file": ["study", "run", "missing/study.py"],
    "unknown --set key": ["--set", "wind=1"],
    "wrong --set type": ["--set", "omega=abc"],
    "float for an int axis": ["--set", "omega=1.5"],
    "empty --set value": ["--set", "omega="],
    "empty item": ["--set", "omega=1,,2"],
    "no '='": ["--set", "omega"],
    "repeated value": ["--set", "omega=1,1"],
    "key set twice": ["--set", "omega=1", "--set", "omega=2"],
    "non-finite value": ["--set", "damping=inf"],
    "zero replicates": ["--set", "replicates=0"],
    "bad --replicates": ["--replicates", "-1"],
    "non-integer --replicates": ["--replicates", "two"],
    "missing config": ["--config", "{tmp}/none.toml"],
    "config syntax": ["--config", "{tmp}/syntax.toml"],
    "config unknown key": ["--config", "{tmp}/unknown.toml"],
    "config wrong type": ["--config", "{tmp}/type.toml"],
    "config empty axis": ["--config", "{tmp}/empty.toml"],
    "config unknown axis": ["--config", "{tmp}/axis.toml"],
    "config bad replicates": ["--config", "{tmp}/reps.yaml"],
    "config not a mapping": ["--config", "{tmp}/list.yaml"],
    "config format": ["--config", "{tmp}/conf.ini"],
    "json float for int": ["--config", "{tmp}/float.json"],
    "negative seed": ["--seed", "-1"],
    "zero workers": ["--workers", "0"],
    "workers and scheduler": ["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"],
    "bad scheduler address": ["--scheduler", "nonsense"],
    "out is a file": ["--out", "{tmp}/a_file"],
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_one_line_exit_2_and_writes_nothing(case, toy_path, tmp_path, capfd, monkeypatch):
    _configs(tmp_path)
    (tmp_path / "a_file").write_text("")
    monkeypatch.chdir(tmp_path)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    args = [a.format(tmp=tmp_path) for a in BAD[case]]
    if args[0] != "study":
        args = ["study", "run", str(toy_path), "--out", str(tmp_path / "out"), *args]
    try:
        code = cli.main(args)
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    out, err = capfd.readouterr()
    assert code == 2, (case, err)
    assert out == "" and len(err.strip().splitlines()) == 1, (case, err)
    assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.rglob("*")) == before, case


def test_installed_cli_bad_input(cli, tmp_path):
    result = cli("study", "run", "demo", "--set", "q=fast", "--out", tmp_path / "out", cwd=tmp_path)
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and "q" in result.stderr
    assert not (tmp_path / "out").exists()


def test_list_run_report_and_reproduce_quick(cli, tmp_path):
    listing = json.loads(cli("study", "list", "--json", cwd=tmp_path).stdout)
    assert "demo" in [s["name"] for s in listing["studies"]]

    out = tmp_path / "demo"
    run = cli("study", "run", "demo", "--quick", "--out", out, "--json", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    assert result["rows_ok"] == result["rows_planned"] == 6
    summary = json.loads((out / "summary.json").read_text())
    for claim in summary["claims"]:
        assert {"id", "claim", "verdict", "reproduced", "statistic", "value", "ci95"} <= set(claim)
        assert claim["reproduced"] == (claim["verdict"] == "reproduced")
    assert all((out / p).stat().st_size > 1000 for p in summary["figures"]) and len(summary["figures"]) == 2
    assert (out / "results.csv").exists() and (out / "results.parquet").exists()

    report = cli("study", "report", "demo", "--out", out, cwd=tmp_path)
    assert report.returncode == 0, report.stderr
    assert "demo" in (out / "report.html").read_text()

    _check_reproduce(cli, tmp_path / "all", "--only", "demo")


@pytest.mark.slow
def test_reproduce_quick_runs_every_registered_study(cli, tmp_path):
    payload = _check_reproduce(cli, tmp_path / "all")
    assert not payload["failed_to_run"], payload["failed_to_run"]


@pytest.mark.slow
@pytest.mark.timeout(8 * 3600)
def test_reproduce_full_size_runs_every_study_and_reports_every_claim(cli, tmp_path):
    """The dissertation-size run of every study (hours on 2 cores; `pytest -m slow`)."""
    out = tmp_path / "full"
    result = cli("reproduce", "--out", out, "--workers", "2", "--json", cwd=tmp_path, timeout=8 * 3600)
    assert result.returncode == 0, result.stderr
    payload = json.loads(result.stdout)
    assert not payload["failed_to_run"] and not payload["not_implemented"]
    page = (out / "report.html").read_text()
    for study in payload["studies"]:
        assert study["claims"], study["study"]
        for claim in study["claims"]:
            assert html.escape(claim["claim"]) in page


def _check_reproduce(cli, everything, *extra):
    reproduce = cli("reproduce", "--quick", "--out", everything, "--json", *extra, cwd=everything.parent,
                    timeout=1800)
    assert reproduce.returncode == 0, reproduce.stderr
    payload = json.loads(reproduce.stdout)
    page = (everything / "report.html").read_text()
    assert "demo" in [s["study"] for s in payload["studies"]]
    for name in payload["not_implemented"]:
        assert name in page
    assert "Package versions" in page and "wall time" in page
    for study in payload["studies"]:
        for claim in study["claims"]:
            if not claim["family"]:
                assert html.escape(plain(claim["claim"])) in page
        for figure in study["figures"]:
            assert (everything / study["study"] / figure).is_file()
    # one self-contained file: figures embedded, no reST markup, no links to other files
    figures = sum(len(s["figures"]) for s in payload["studies"])
    assert page.count('src="data:image/png;base64,') == figures and 'src="' not in page.replace(
        'src="data:image/png;base64,', "")
    assert "``" not in page and ":mod:" not in page and ":func:" not in page and "e-17" not in page
    return payload


FAILING_STUDY = """
from sensorplan.studies import claims
from sensorplan.studies.study import Study


def run(point, seed):
    if point["x"] == 2:
        raise RuntimeError("the method broke at x = 2")
    return {"y": float(point["x"])}


STUDY = Study(name="breaks", description="fails at one point", grid={"x": [1, 2, 3]}, quick_grid={"x": [1, 2, 3]},
              run=run, claims=(claims.mean("y", "y is positive", "ours", id="y-positive", above=0.0, min_n=2),))
"""


def test_a_sweep_with_failed_rows_exits_4_and_names_them(tmp_path, capfd):
    study = tmp_path / "breaks.py"
    study.write_text(FAILING_STUDY)
    code = cli.main(["study", "run", str(study), "--out", str(tmp_path / "o"), "--quiet", "--json"])
    captured = capfd.readouterr()
    assert code == 4
    assert "1 rows failed" in captured.err and '{"x":2}' in captured.err and "the method broke" in captured.err
    result = json.loads(captured.out)
    assert result["rows_failed"] == 1 and result["rows_ok"] == 2
    assert "4 a sweep" in " ".join(cli.build_parser().format_help().split())


def test_strict_exits_1_when_a_claim_is_not_reproduced(toy_path, tmp_path, capfd):
    # the quick toy grid has one damping value, so "less damping keeps more energy" has no pairs
    code = cli.main(["study", "run", str(toy_path), "--quick", "--out", str(tmp_path / "o"), "--quiet",
                          "--strict", "--json"])
    result = json.loads(capfd.readouterr().out)
    assert code == 1 and not all(c["reproduced"] for c in result["claims"])
    assert (tmp_path / "o" / "summary.json").is_file()
