"""How the command line finds what it offers: one module per study, check file and solve target.

The studies are the modules of :mod:`sensorplan.studies.catalog`, the checks those
of :mod:`sensorplan.studies.checks`, the ``sensorplan solve`` targets those of
:mod:`sensorplan.studies.solve`; a user adds one more by path (``sensorplan study
run my_study.py``, ``sensorplan verify --plugin my_checks.py``). A module is
named on the command line by its file name with ``-`` for ``_``
(``catalog/ip_roadmap.py`` is the study ``ip-roadmap``) and declares what it
provides in module-level names, read only once it is loaded:

- a study module: ``STUDY = Study(...)``;
- a check module: functions decorated with ``@register_check(name)``;
- a solve target: ``HELP``, ``add_arguments(parser)`` and ``run(args)``.

:func:`entries` lists a package's modules without importing them (it parses
their source for the one-line summary), so ``sensorplan --help`` imports no
numerical library; :meth:`Entry.load` imports one module when its command runs.
"""
from __future__ import annotations

import ast
import hashlib
import importlib
import importlib.util
import pkgutil
import sys
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

from sensorplan.models.errors import InputError


@dataclass(frozen=True)
class Entry:
    """One module of a package, known by name before it is imported."""

    name: str  # the command-line name: the file name with "-" for "_"
    summary: str  # the module's HELP string, else the first line of its docstring
    module: str  # the dotted module path

    @property
    def file_stem(self) -> str:
        return self.module.rpartition(".")[2]

    def load(self) -> ModuleType:
        """Import the module (and whatever it imports)."""
        return importlib.import_module(self.module)


def command_name(file_stem: str) -> str:
    """The command-line name of a module file: ``ip_roadmap`` -> ``ip-roadmap``."""
    return file_stem.replace("_", "-")


def entries(package: str) -> dict[str, Entry]:
    """The public modules of ``package`` by command-line name, sorted, none of them imported."""
    folder = importlib.import_module(package)
    found = {}
    for info in sorted(pkgutil.iter_modules(folder.__path__), key=lambda i: i.name):
        if info.name.startswith("_") or info.ispkg:
            continue
        source = Path(info.module_finder.path, f"{info.name}.py")
        found[command_name(info.name)] = Entry(command_name(info.name), _summary(source),
                                               f"{package}.{info.name}")
    return found


def _summary(source: Path) -> str:
    """A module's ``HELP = "..."``, else the first line of its docstring (parsed, not imported)."""
    try:
        tree = ast.parse(source.read_text(encoding="utf-8"))
    except (OSError, SyntaxError, ValueError):
        return ""
    for node in tree.body:
        if (isinstance(node, ast.Assign) and [getattr(t, "id", None) for t in node.targets] == ["HELP"]
                and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str)):
            return node.value.value
    doc = (ast.get_docstring(tree) or "").strip()
    return doc.splitlines()[0] if doc else ""


def load_file(path, field: str, prefix: str) -> ModuleType:
    """Import a user's Python file by path, afresh on every call.

    The module is named ``prefix`` plus a digest of the resolved path (the same
    file always gets the same name) and kept in :data:`sys.modules`, so
    functions defined in it pickle by reference and Dask workers find them.

    Raises
    ------
    InputError
        For ``field`` when the file is missing, is not ``.py`` or fails to import.
    """
    file = Path(path)
    if not file.is_file():
        raise InputError(field, f"no such file: {path}")
    if file.suffix != ".py":
        raise InputError(field, f"{path} is not a Python file (.py)")
    digest = hashlib.sha256(str(file.resolve()).encode()).hexdigest()[:12]
    name = f"{prefix}_{file.stem.replace('-', '_')}_{digest}"
    spec = importlib.util.spec_from_file_location(name, file)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - a broken user file is bad input
        del sys.modules[name]
        raise InputError(field, f"{path} fails to import: {import_failure(exc)}") from None
    return module


def import_failure(exc: BaseException) -> str:
    """One line for a user's file that raised, or called ``sys.exit()``, at import."""
    if isinstance(exc, SystemExit):
        return f"it calls sys.exit({exc.code!r}) at import"
    reason = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {reason}" if reason else type(exc).__name__
