"""One discovery for studies, checks and solve targets: modules listed without being imported,
and a command line whose ``--help`` imports no numerical library."""
import subprocess
import sys

import pytest

from sensorplan.models.errors import InputError
from sensorplan.studies import registry

HEAVY = ("casadi", "numpy", "scipy", "shapely", "pandas", "dask")


def _imported_by(code: str) -> set:
    proc = subprocess.run([sys.executable, "-c", f"{code}\nimport sys; print(' '.join(sys.modules))"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return set(proc.stdout.split())


def test_entries_name_modules_by_file_and_import_none_of_them():
    modules = _imported_by("from sensorplan.studies import registry\n"
                           "assert 'ip-roadmap' in registry.entries('sensorplan.studies.catalog')\n"
                           "assert 'switched-lq' in registry.entries('sensorplan.studies.solve')\n"
                           "assert 'potential' in registry.entries('sensorplan.studies.checks')")
    assert not [m for m in modules if m.split(".")[0] in HEAVY]
    assert not [m for m in modules if m.startswith(("sensorplan.studies.catalog.", "sensorplan.studies.solve."))]


def test_help_imports_no_numerical_library():
    modules = _imported_by("from sensorplan.studies.cli import main\n"
                           "for argv in (['--help'], ['solve', '--help'], ['study', 'run', '--help']):\n"
                           "    try:\n        main(argv)\n    except SystemExit:\n        pass")
    assert not [m for m in modules if m.split(".")[0] in HEAVY]


def test_a_solve_target_is_imported_only_when_chosen():
    modules = _imported_by("from sensorplan.studies.cli import main\n"
                           "try:\n    main(['solve', 'unicycle', '--help'])\nexcept SystemExit:\n    pass")
    assert "sensorplan.studies.solve.unicycle" in modules
    assert "sensorplan.studies.solve.switched_lq" not in modules


def test_summary_is_help_or_first_docstring_line():
    solve = registry.entries("sensorplan.studies.solve")
    assert solve["unicycle"].summary.startswith("minimum-time path of the second-order unicycle")
    assert registry.entries("sensorplan.studies.catalog")["demo"].module == "sensorplan.studies.catalog.demo"


def test_a_broken_user_file_is_one_line_of_bad_input(tmp_path):
    path = tmp_path / "broken.py"
    path.write_text("raise RuntimeError('half\\nwritten')\n")
    with pytest.raises(InputError, match=r"^--plugin: .*broken.py fails to import: RuntimeError: half written$"):
        registry.load_file(path, "--plugin", prefix="test_broken")
    with pytest.raises(InputError, match="no such file"):
        registry.load_file(tmp_path / "missing.py", "study", prefix="test_missing")
