"""The package installs as four layers of subpackages, declares what it imports, and the CLI answers."""
import ast
import json
import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path


def _run(*args, cwd="/tmp"):
    return subprocess.run([sys.executable, "-m", "sensorplan.studies.cli", *args],
                          capture_output=True, text=True, cwd=cwd)


def test_subpackages_import_from_another_directory(tmp_path):
    code = "import sensorplan.models, sensorplan.ocp, sensorplan.solvers, sensorplan.studies"
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_help_and_version(tmp_path):
    assert _run("--help", cwd=tmp_path).returncode == 0
    version = _run("--version", cwd=tmp_path)
    assert version.returncode == 0 and version.stdout.startswith("sensorplan ")


def test_usage_error_is_one_line_exit_2(tmp_path):
    result = _run("solve", "no-such-problem", cwd=tmp_path)
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1


def test_verify_prints_one_json_object(tmp_path):
    # every built-in check is run (and must pass) by tests/studies/test_verify.py
    names = ["information.entropy_gradient", "unicycle.ode_jacobians"]
    result = _run("verify", *names, "--json", cwd=tmp_path)
    report = json.loads(result.stdout)
    assert set(report) == {"checks", "passed"} and result.returncode == 0 and report["passed"]
    assert [c["name"] for c in report["checks"]] == names
    assert set(report["checks"][0]) == {"name", "max_abs_err", "max_rel_err", "tolerance", "passed", "n_points"}
    listing = json.loads(_run("verify", "--list", "--json", cwd=tmp_path).stdout)
    assert len(listing["checks"]) >= 20 and set(names) <= set(listing["checks"])


ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("models", "ocp", "solvers", "studies")
FAMILIES = ("switched", "potential", "camera", "visibility")


def _pyproject() -> dict:
    try:
        import tomllib
    except ModuleNotFoundError:  # pragma: no cover - Python 3.10
        import tomli as tomllib
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def _requirement_name(requirement: str) -> str:
    return re.split(r"[\[<>=!~; ]", requirement, maxsplit=1)[0].lower().replace("_", "-")


def _third_party_imports(folders) -> dict:
    """Top-level names imported (anywhere in a file, also inside functions) -> first file importing it."""
    found = {}
    for folder in folders:
        for path in sorted((ROOT / folder).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Import):
                    names = [alias.name for alias in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    top = name.split(".")[0]
                    if top not in sys.stdlib_module_names and top != "sensorplan":
                        found.setdefault(top, str(path.relative_to(ROOT)))
    return found


def _declared(requirements) -> set:
    return {_requirement_name(r) for r in requirements}


# import name -> distribution of optional packages that may be absent here (so metadata cannot map them)
NOT_INSTALLED = {"rockit": "rockit-meco"}


def test_every_imported_package_is_declared():
    project = _pyproject()["project"]
    runtime = _declared(project["dependencies"])
    extras = project["optional-dependencies"]
    test = runtime | _declared(extras["test"])
    distributions = metadata.packages_distributions()

    def undeclared(imports, declared):
        return {name: where for name, where in imports.items()
                if not {d.lower().replace("_", "-") for d in distributions.get(name, [NOT_INSTALLED.get(name, name)])}
                & declared}

    assert not undeclared(_third_party_imports(LAYERS), runtime)
    assert not undeclared(_third_party_imports(("tests", "examples", "docs")), test)
    assert not undeclared(_third_party_imports(("benchmarks",)), test | _declared(extras["bench"]))


def test_every_subpackage_is_installed_and_licensed():
    config = _pyproject()
    listed = set(config["tool"]["setuptools"]["packages"])
    on_disk = {".".join(["sensorplan", *init.parent.relative_to(ROOT).parts])
               for layer in LAYERS for init in (ROOT / layer).rglob("__init__.py")}
    assert on_disk == listed
    assert config["project"]["license"] == "MIT"
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")


def _sensorplan_imports(path: Path) -> set:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names |= {node.module, *(f"{node.module}.{a.name}" for a in node.names)}
        elif isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
    return {n for n in names if n.startswith("sensorplan.")}


def test_imports_point_one_way_and_families_stay_apart():
    wrong = []
    for rank, layer in enumerate(LAYERS):
        for path in sorted((ROOT / layer).rglob("*.py")):
            parts = path.relative_to(ROOT).parts
            family = parts[1] if layer == "solvers" and len(parts) > 2 else None
            for name in _sensorplan_imports(path):
                target = name.split(".")
                if LAYERS.index(target[1]) > rank:
                    wrong.append(f"{path.relative_to(ROOT)} imports {name}")
                elif (family and target[1] == "solvers" and len(target) > 2
                      and target[2] in FAMILIES and target[2] != family):
                    wrong.append(f"{path.relative_to(ROOT)} imports {name}")
    assert not wrong
