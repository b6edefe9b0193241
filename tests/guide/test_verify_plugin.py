"""``sensorplan verify --plugin FILE``: a user's own closed-form gradient checks, loaded by path."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from sensorplan.studies import cli, verify

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

WRONG = '''
import numpy as np
from sensorplan.studies.verify import central_difference, compare, register_check

@register_check("{name}")
def check(rng):
    pairs = []
    for _ in range(20):
        x = rng.uniform(-2, 2, 1)
        closed = np.array([[2.0 * np.cos(2.0 * x[0])]]) * {factor}   # d/dx sin(2x)
        pairs.append((closed, central_difference(lambda z: np.sin(2.0 * z), x)))
    return compare("{name}", pairs, tolerance=1e-6)
'''


@pytest.fixture
def plugin(tmp_path):
    def write(name: str, factor: float) -> Path:
        path = tmp_path / f"{name}.py"
        path.write_text(WRONG.format(name=name, factor=factor))
        return path

    return write


def _run(argv, capfd):
    code = cli.main(argv)
    out, err = capfd.readouterr()
    return code, out, err


def test_plugin_check_runs_alone_and_passes(plugin, capfd):
    path = plugin("user_sin_ok", 1.0)
    code, out, _ = _run(["verify", "--plugin", str(path), "--json"], capfd)
    report = json.loads(out)
    assert code == 0 and report["passed"]
    assert [c["name"] for c in report["checks"]] == ["user_sin_ok"]
    assert report["checks"][0]["n_points"] == 20 and report["checks"][0]["max_rel_err"] < 1e-6


def test_wrong_closed_form_fails_with_exit_1(plugin, capfd):
    path = plugin("user_sin_wrong", 1.01)
    code, out, _ = _run(["verify", "--plugin", str(path), "--json"], capfd)
    report = json.loads(out)
    assert code == 1 and not report["passed"]
    assert report["checks"][0]["max_rel_err"] == pytest.approx(0.01, rel=1e-3)


def test_plugin_with_named_builtin_and_list(plugin, capfd):
    path = plugin("user_sin_named", 1.0)
    code, out, _ = _run(["verify", "--plugin", str(path), "--list"], capfd)
    assert code == 0 and "user_sin_named" in out.split() and "unicycle.ode_jacobians" in out.split()
    code, out, _ = _run(["verify", "--plugin", str(path), "user_sin_named", "unicycle.ode_jacobians", "--json"],
                        capfd)
    assert code == 0 and [c["name"] for c in json.loads(out)["checks"]] == ["user_sin_named",
                                                                            "unicycle.ode_jacobians"]


def test_plugin_loaded_twice_is_not_a_duplicate(plugin, capfd):
    path = plugin("user_sin_twice", 1.0)
    assert list(verify.load_plugin(path)) == ["user_sin_twice"]
    assert list(verify.load_plugin(path)) == ["user_sin_twice"]
    code, out, _ = _run(["verify", "--plugin", str(path), "--plugin", str(path), "--json"], capfd)
    assert code == 0 and [c["name"] for c in json.loads(out)["checks"]] == ["user_sin_twice"]


def test_plugin_redefining_a_builtin_check_is_bad_input(plugin, capfd):
    path = plugin("unicycle.ode_jacobians", 1.0)
    code, out, err = _run(["verify", "--plugin", str(path)], capfd)
    assert code == 2 and out == "" and "--plugin" in err and "already defined" in err


def test_plugin_without_checks_is_bad_input(tmp_path, capfd):
    path = tmp_path / "empty_plugin.py"
    path.write_text("X = 1\n")
    code, out, err = _run(["verify", "--plugin", str(path)], capfd)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and "--plugin" in err


def test_tutorial_plugin_through_the_installed_command(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "sensorplan.studies.cli", "verify", "--plugin",
                           str(EXAMPLES / "my_checks.py"), "--json"],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (check,) = json.loads(proc.stdout)["checks"]
    assert check["name"] == "my_heading_rate_gradient" and check["passed"] and check["n_points"] == 400
