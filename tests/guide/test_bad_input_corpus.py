"""The bad-input corpus: every malformed input is a typed, one-line error naming its field.

CLI cases run ``sensorplan.studies.cli.main`` in-process (a few also through
the installed ``sensorplan`` script) from an empty working folder, and assert:
exit status 2, exactly one line on stderr that names the field, nothing on
stdout, no traceback, and no file left behind (the ``--out`` folder is never
created). API cases assert an :class:`InputError` whose ``.field`` is right.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sensorplan.models.errors import InputError
from sensorplan.studies import cli

# ---------------------------------------------------------------- input files

GOOD_LQ = {"A": [[[1.0, 0.1], [0.0, 1.0]], [[0.9, 0.0], [0.1, 1.0]]],
           "B": [[[0.0], [1.0]], [[1.0], [0.0]]],
           "Q": [[[1.0, 0.0], [0.0, 1.0]], [[1.0, 0.0], [0.0, 1.0]]],
           "R": [[[1.0]], [[1.0]]], "Pf": [[1.0, 0.0], [0.0, 1.0]], "x0": [1.0, 0.0], "N": 5}


def _lq(**changes) -> str:
    data = {**GOOD_LQ, **changes}
    return json.dumps({k: v for k, v in data.items() if v is not None})


BROKEN_STUDY = "import nonexistent_module_xyz\n"
NO_STUDY = "X = 1\n"

FILES = {
    "lq_nonsquare_A.json": _lq(A=[[[1.0, 0.1, 0.0], [0.0, 1.0, 0.0]], GOOD_LQ["A"][1]]),
    "lq_bad_B.json": _lq(B=[[[0.0], [1.0]], [[1.0, 0.0, 2.0]]]),
    "lq_indefinite_Q.json": _lq(Q=[[[1.0, 0.0], [0.0, -1.0]], GOOD_LQ["Q"][1]]),
    "lq_singular_R.json": _lq(R=[[[1.0]], [[0.0]]]),
    "lq_nonsymmetric_Pf.json": _lq(Pf=[[1.0, 2.0], [0.0, 1.0]]),
    "lq_N0.json": _lq(N=0),
    "lq_N_float.json": _lq(N=2.5),
    "lq_x0_length.json": _lq(x0=[1.0, 0.0, 3.0]),
    "lq_unknown_key.json": json.dumps({**GOOD_LQ, "horizon": 3}),
    "lq_missing_key.json": _lq(Pf=None),
    "lq_nan.json": _lq(x0=[float("nan"), 0.0]).replace("NaN", "NaN"),
    "lq_list.json": "[1, 2, 3]",
    "lq_bad.json": '{"A": [[1, 2]',
    "lq_bad.toml": "A = [[1, 2]\nB = ",
    "obstacles_bad.json": "[[[0, 0], [1, 0]",
    "obstacles_short.json": "[[[0, 0], [1, 0]]]",
    "obstacles_bowtie.json": "[[[3, 3], [5, 5], [5, 3], [3, 5]]]",
    "config_bad.toml": "grid = {goal_x = [1,",
    "config_unknown.toml": "colour = 'red'\n",
    "config_axis.toml": "[grid]\nspeed = [1.0]\n",
    "config.txt": "grid = {}\n",
    "broken_study.py": BROKEN_STUDY,
    "no_study.py": NO_STUDY,
    "study.txt": "not python",
    "plugin_broken.py": "raise RuntimeError('broken plugin')\n",
    "a_file": "x",
}

# ---------------------------------------------------------------- CLI corpus

# (id, argv, field named on stderr). {d} is the working folder with FILES.
CLI_CASES = [
    # solve unicycle
    ("unicycle-start-length", "solve unicycle --start 1,2", "--start"),
    ("unicycle-start-text", "solve unicycle --start a,b,c", "--start"),
    ("unicycle-goal-nan", "solve unicycle --goal 1,2,nan", "--goal"),
    ("unicycle-goal-inf", "solve unicycle --goal inf,0,0", "--goal"),
    ("unicycle-obstacle-2-corners", "solve unicycle --obstacle 0,0;1,1", "--obstacle"),
    ("unicycle-obstacle-text", "solve unicycle --obstacle 0,0;1,x;2,2", "--obstacle"),
    ("unicycle-obstacle-self-intersecting", "solve unicycle --obstacle 3,3;5,5;5,3;3,5", "--obstacle"),
    ("unicycle-start-inside-obstacle", "solve unicycle --obstacle=-1,-1;1,-1;1,1;-1,1", "--start"),
    ("unicycle-goal-inside-obstacle", "solve unicycle --goal 5,5,0 --obstacle 4,4;6,4;6,6;4,6", "--goal"),
    ("unicycle-obstacles-missing-file", "solve unicycle --obstacles {d}/nope.json", "--obstacles"),
    ("unicycle-obstacles-bad-json", "solve unicycle --obstacles {d}/obstacles_bad.json", "--obstacles"),
    ("unicycle-obstacles-2-corners", "solve unicycle --obstacles {d}/obstacles_short.json", "--obstacles"),
    ("unicycle-obstacles-self-intersecting", "solve unicycle --obstacles {d}/obstacles_bowtie.json", "--obstacles"),
    ("unicycle-intervals-zero", "solve unicycle --intervals 0", "--intervals"),
    ("unicycle-intervals-float", "solve unicycle --intervals 2.5", "--intervals"),
    ("unicycle-clearance-negative", "solve unicycle --clearance -1", "--clearance"),
    ("unicycle-clearance-nan", "solve unicycle --clearance nan", "--clearance"),
    ("unicycle-unknown-option", "solve unicycle --speed 3", "--speed"),
    ("solve-unknown-target", "solve pendulum", "pendulum"),
    # solve switched-lq --problem files
    ("lq-nonsquare-A", "solve switched-lq --problem {d}/lq_nonsquare_A.json", "A[1]"),
    ("lq-wrong-B-shape", "solve switched-lq --problem {d}/lq_bad_B.json", "B[2]"),
    ("lq-indefinite-Q", "solve switched-lq --problem {d}/lq_indefinite_Q.json", "Q[1]"),
    ("lq-singular-R", "solve switched-lq --problem {d}/lq_singular_R.json", "R[2]"),
    ("lq-nonsymmetric-Pf", "solve switched-lq --problem {d}/lq_nonsymmetric_Pf.json", "Pf"),
    ("lq-N-zero", "solve switched-lq --problem {d}/lq_N0.json", "N"),
    ("lq-N-float", "solve switched-lq --problem {d}/lq_N_float.json", "N"),
    ("lq-x0-length", "solve switched-lq --problem {d}/lq_x0_length.json", "x0"),
    ("lq-x0-nan", "solve switched-lq --problem {d}/lq_nan.json", "x0"),
    ("lq-unknown-key", "solve switched-lq --problem {d}/lq_unknown_key.json", "horizon"),
    ("lq-missing-key", "solve switched-lq --problem {d}/lq_missing_key.json", "Pf"),
    ("lq-not-a-table", "solve switched-lq --problem {d}/lq_list.json", "--problem"),
    ("lq-missing-file", "solve switched-lq --problem {d}/nope.json", "--problem"),
    ("lq-unreadable-folder", "solve switched-lq --problem {d}", "--problem"),
    ("lq-bad-json", "solve switched-lq --problem {d}/lq_bad.json", "--problem"),
    ("lq-bad-toml", "solve switched-lq --problem {d}/lq_bad.toml", "--problem"),
    ("lq-horizon-zero", "solve switched-lq --horizon 0", "--horizon"),
    ("lq-x0-option-length", "solve switched-lq --x0 1,2,3", "--x0"),
    ("lq-x0-option-nan", "solve switched-lq --x0 nan,1", "--x0"),
    ("lq-seed-text", "solve switched-lq --seed abc", "--seed"),
    ("lq-unknown-method", "solve switched-lq --method magic", "--method"),
    # verify
    ("verify-unknown-check", "verify no_such_check", "NAME"),
    ("verify-seed-text", "verify --seed abc", "--seed"),
    ("verify-plugin-missing", "verify --plugin {d}/nope.py", "--plugin"),
    ("verify-plugin-not-python", "verify --plugin {d}/study.txt", "--plugin"),
    ("verify-plugin-raises", "verify --plugin {d}/plugin_broken.py", "--plugin"),
    # study run / report / reproduce
    ("study-unknown", "study run no_such_study --out {d}/out", "study"),
    ("study-file-missing", "study run {d}/nope.py --out {d}/out", "study"),
    ("study-file-broken", "study run {d}/broken_study.py --out {d}/out", "study"),
    ("study-file-no-STUDY", "study run {d}/no_study.py --out {d}/out", "study"),
    ("study-set-no-equals", "study run demo --quick --set goal_x --out {d}/out", "--set"),
    ("study-set-unknown-axis", "study run demo --quick --set speed=1,2 --out {d}/out", "--set"),
    ("study-set-empty-value", "study run demo --quick --set goal_x=1,,2 --out {d}/out", "--set"),
    ("study-set-not-a-number", "study run demo --quick --set goal_x=far --out {d}/out", "--set"),
    ("study-set-replicates-zero", "study run demo --quick --set replicates=0 --out {d}/out", "--set"),
    ("study-config-missing", "study run demo --config {d}/nope.toml --out {d}/out", "--config"),
    ("study-config-bad-toml", "study run demo --config {d}/config_bad.toml --out {d}/out", "--config"),
    ("study-config-unknown-key", "study run demo --config {d}/config_unknown.toml --out {d}/out", "--config"),
    ("study-config-unknown-axis", "study run demo --config {d}/config_axis.toml --out {d}/out", "--config"),
    ("study-config-format", "study run demo --config {d}/config.txt --out {d}/out", "--config"),
    ("study-workers-zero", "study run demo --quick --workers 0 --out {d}/out", "--workers"),
    ("study-workers-negative", "study run demo --quick --workers -2 --out {d}/out", "--workers"),
    ("study-workers-text", "study run demo --quick --workers many --out {d}/out", "--workers"),
    ("study-workers-and-scheduler", "study run demo --workers 1 --scheduler tcp://h:1 --out {d}/out", "--scheduler"),
    ("study-scheduler-not-address", "study run demo --quick --scheduler nowhere --out {d}/out", "--scheduler"),
    ("study-seed-negative", "study run demo --quick --seed -1 --out {d}/out", "--seed"),
    ("study-replicates-zero", "study run demo --quick --replicates 0 --out {d}/out", "replicates"),
    ("study-out-unwritable", "study run demo --quick --out /proc/sensorplan_out", "--out"),
    ("reproduce-seed-negative", "reproduce --quick --seed -1 --out {d}/out", "--seed"),
    ("study-out-is-file", "study run demo --quick --out {d}/a_file", "--out"),
    ("study-report-no-run", "study report demo --out {d}/out", "--out"),
    ("reproduce-unknown-only", "reproduce --quick --only no_such_study --out {d}/out", "--only"),
]


def _argv(template: str, folder: Path) -> list[str]:
    return [part.replace("{d}", str(folder)) for part in template.split()]


def _listing(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    for name, text in FILES.items():
        (tmp_path / name).write_text(text)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _assert_one_line_naming(field: str, code, out: str, err: str) -> None:
    lines = err.strip().splitlines()
    assert code == 2, f"exit {code}; stderr: {err}"
    assert "Traceback" not in err
    assert len(lines) == 1, f"expected one stderr line, got {len(lines)}:\n{err}"
    assert field in lines[0], f"stderr does not name {field!r}: {lines[0]}"
    assert out == ""


@pytest.mark.parametrize("argv, field", [c[1:] for c in CLI_CASES], ids=[c[0] for c in CLI_CASES])
def test_cli_rejects(argv, field, workdir, capfd):
    before = _listing(workdir)
    try:
        code = cli.main(_argv(argv, workdir))
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    out, err = capfd.readouterr()
    _assert_one_line_naming(field, code, out, err)
    assert _listing(workdir) == before, "partial output left behind"


SCRIPT_CASES = ["unicycle-obstacle-self-intersecting", "lq-indefinite-Q", "study-set-unknown-axis"]


@pytest.mark.parametrize("case", SCRIPT_CASES)
def test_installed_script_rejects(case, workdir):
    """The same through the real entry point: exit code and stderr of a fresh process."""
    _, argv, field = next(c for c in CLI_CASES if c[0] == case)
    proc = subprocess.run([sys.executable, "-m", "sensorplan.studies.cli", *_argv(argv, workdir)],
                          capture_output=True, text=True, timeout=120, cwd=workdir)
    _assert_one_line_naming(field, proc.returncode, proc.stdout, proc.stderr)
    assert not (workdir / "out").exists()


# ---------------------------------------------------------------- API corpus


def _geometry_cases():
    from shapely import Polygon, box

    from sensorplan.models import geometry as geo

    bowtie = Polygon([(3, 3), (5, 5), (5, 3), (3, 5)])
    square = box(10, 10, 12, 12)
    wall = box(8, 8, 20, 20)
    return [
        ("workspace-zero-width", lambda: geo.Workspace(0.0, 10.0), "workspace"),
        ("workspace-negative-height", lambda: geo.Workspace(10.0, -1.0), "workspace"),
        ("workspace-nan-size", lambda: geo.Workspace(math.nan, 10.0), "workspace"),
        ("workspace-self-intersecting-target", lambda: geo.Workspace(30, 30, (bowtie,)), "targets"),
        ("workspace-self-intersecting-obstacle", lambda: geo.Workspace(30, 30, (square,), (bowtie,)), "obstacles"),
        ("workspace-empty-target", lambda: geo.Workspace(30, 30, (Polygon(),)), "targets"),
        ("workspace-target-inside-obstacle", lambda: geo.Workspace(30, 30, (square,), (wall,)), "targets"),
        ("workspace-target-outside", lambda: geo.Workspace(5, 5, (square,)), "targets"),
        ("workspace-values-length", lambda: geo.Workspace(30, 30, (square,), (), [1.0, 2.0]), "values"),
        ("robot-negative-radius", lambda: geo.Robot(radius=-0.5), "radius"),
        ("robot-self-intersecting-fov", lambda: geo.Robot(fov=((0, 0), (1, 1), (1, 0), (0, 1))), "fov"),
        ("random-workspace-negative", lambda: geo.random_workspace(np.random.default_rng(0), -1, 2), "density"),
        ("random-workspace-too-small", lambda: geo.random_workspace(np.random.default_rng(0), 1, 1, 5, 5),
         "workspace"),
    ]


def _detection_cases():
    from sensorplan.models.detection import detection_probability, detection_probability_gradient

    pose, mean, cov = [0.0, 0.0, 0.0], [2.0, 0.0], np.eye(2)
    return [
        ("cov-non-symmetric", lambda: detection_probability(pose, mean, [[1.0, 0.5], [0.0, 1.0]], 1.0, 3.0), "cov"),
        ("cov-indefinite", lambda: detection_probability(pose, mean, [[1.0, 0.0], [0.0, -1.0]], 1.0, 3.0), "cov"),
        ("cov-singular", lambda: detection_probability(pose, mean, np.zeros((2, 2)), 1.0, 3.0), "cov"),
        ("cov-shape", lambda: detection_probability(pose, mean, np.eye(3), 1.0, 3.0), "cov"),
        ("cov-nan", lambda: detection_probability(pose, mean, [[math.nan, 0], [0, 1]], 1.0, 3.0), "cov"),
        ("gradient-cov-indefinite",
         lambda: detection_probability_gradient(pose, mean, [[1.0, 2.0], [2.0, 1.0]], 1.0, 3.0), "cov"),
        ("pose-length", lambda: detection_probability([0.0, 0.0], mean, cov, 1.0, 3.0), "pose"),
        ("mean-text", lambda: detection_probability(pose, ["a", "b"], cov, 1.0, 3.0), "mean"),
        ("alpha-zero", lambda: detection_probability(pose, mean, cov, 0.0, 3.0), "alpha"),
        ("alpha-too-wide", lambda: detection_probability(pose, mean, cov, 7.0, 3.0), "alpha"),
        ("gamma-negative", lambda: detection_probability(pose, mean, cov, 1.0, -3.0), "gamma"),
    ]


def _ocp():
    from sensorplan.ocp.problem import OCP

    ocp = OCP(N=4, T=1.0)
    x = ocp.state("x", 1)
    u = ocp.control("u", 1)
    ocp.set_ode(u)
    ocp.add_stage_cost(u ** 2 + x ** 2)
    ocp.subject_to_initial(x == 1.0)
    return ocp


def _ocp_cases():
    from sensorplan.ocp.problem import OCP, FreeTime
    from sensorplan.models.switched import SwitchedLQ

    return [
        ("ocp-N-zero", lambda: OCP(N=0, T=1.0), "N"),
        ("ocp-free-time-bounds", lambda: OCP(N=4, T=FreeTime(guess=1.0, lb=2.0, ub=1.0)), "T"),
        ("ocp-unknown-solver", lambda: _ocp().solve(solver="magic"), "solver"),
        ("ocp-solver-options-not-a-dict", lambda: _ocp().solve(options=[("ipopt.tol", 1e-8)]), "options"),
        ("ocp-unknown-solver-option", lambda: _ocp().solve(options={"ipopt.no_such_option": 1}), "options"),
        ("ocp-unknown-parameter", lambda: _ocp().solve(params={"p": 1.0}), "params"),
        ("switched-lq-modes-mismatch",
         lambda: SwitchedLQ.from_matrices(GOOD_LQ["A"], GOOD_LQ["B"][:1], GOOD_LQ["Q"], GOOD_LQ["R"],
                                          GOOD_LQ["Pf"], GOOD_LQ["x0"], 3), "B"),
    ]


API_CASES = _geometry_cases() + _detection_cases() + _ocp_cases()


@pytest.mark.parametrize("call, field", [c[1:] for c in API_CASES], ids=[c[0] for c in API_CASES])
def test_api_rejects(call, field):
    with pytest.raises(InputError) as info:
        call()
    assert info.value.field == field, f"field {info.value.field!r}, expected {field!r}: {info.value}"
    assert "\n" not in str(info.value)


def test_corpus_size():
    assert len(CLI_CASES) + len(API_CASES) >= 30
