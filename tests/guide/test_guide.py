"""The user guide's code runs unchanged, in order, in an empty folder, and the
generated references (docs/cli.md, docs/models.md) are up to date."""
from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parents[2] / "docs"
BLOCK = re.compile(r"^```(python|console)\n(.*?)^```", re.MULTILINE | re.DOTALL)


def _environment() -> dict:
    env = dict(os.environ, MPLBACKEND="Agg", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    return env


def _run(command, cwd, shell=False):
    proc = subprocess.run(command, cwd=cwd, shell=shell, env=_environment(), capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, f"{command} exited {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return proc


def test_guide_code_blocks_run_unchanged(tmp_path):
    blocks = BLOCK.findall((DOCS / "guide.md").read_text())
    assert sum(kind == "python" for kind, _ in blocks) >= 4
    for k, (kind, code) in enumerate(blocks):
        if kind == "console":
            for line in code.splitlines():
                if line.startswith("$ "):
                    _run(line[2:], tmp_path, shell=True)
            continue
        first = code.splitlines()[0]
        name = first[len("# file: "):].strip() if first.startswith("# file: ") else f"guide_block_{k}.py"
        (tmp_path / name).write_text(code)
        _run([sys.executable, name], tmp_path)
    assert (tmp_path / "results" / "cluster" / "summary.json").is_file()


def _generator(name: str):
    spec = importlib.util.spec_from_file_location(f"sensorplan_docs_{name}", DOCS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_cli_reference_is_up_to_date(monkeypatch):
    monkeypatch.setenv("COLUMNS", "100")
    module = _generator("make_cli_reference")
    assert (DOCS / "cli.md").read_text() == module.render(), "run: python docs/make_cli_reference.py"
    assert "## `sensorplan verify`" in module.render() and "--plugin FILE" in module.render()


def test_model_catalogue_lists_every_module():
    # coverage, not byte equality: a docstring edit elsewhere must not break this test
    module = _generator("make_model_catalogue")
    assert "`sensorplan.models.detection`" in module.render() and "(4.90)" in module.render()
    listed = (DOCS / "models.md").read_text()
    root = DOCS.parent
    every = [name for folder, package in module.FOLDERS.items() for _, name in module.modules(root / folder, package)]
    assert "sensorplan.solvers.switched.adp.hybrid" in every and "sensorplan.solvers.camera.dpgp" in every
    missing = [name for name in every if f"`{name}`" not in listed]
    assert not missing, f"run: python docs/make_model_catalogue.py (missing {missing})"


def test_architecture_tree_is_up_to_date():
    module = _generator("make_architecture_tree")
    tree = module.render_tree()
    assert "  switched/" in tree and "    adp/" in tree and "tests/" in tree
    document = (DOCS / "architecture.md").read_text()
    assert module.render(document) == document, "run: python docs/make_architecture_tree.py"
