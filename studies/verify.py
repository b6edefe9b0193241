"""The registry behind ``sensorplan verify``.

A *check* compares a closed form of the dissertation against CasADi AD and
against central finite differences at many random points. Checks live in the
modules of :mod:`sensorplan.studies.checks` (imported by
:func:`load_builtin_checks`); users register their own with
:func:`register_check`, in a file loaded by ``sensorplan verify --plugin FILE``
(:func:`load_plugin`).
"""
from __future__ import annotations

import importlib
import pkgutil
import zlib
from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np

from sensorplan.models.errors import InputError


@dataclass(frozen=True)
class CheckResult:
    """Outcome of one check, as printed by ``sensorplan verify --json``."""

    name: str
    max_abs_err: float
    max_rel_err: float
    tolerance: float
    passed: bool
    n_points: int

    def to_dict(self) -> dict:
        return asdict(self)


CheckFunction = Callable[[np.random.Generator], CheckResult]
_REGISTRY: dict[str, CheckFunction] = {}


def register_check(name: str, func: CheckFunction | None = None, *, replace: bool = False):
    """Register ``func(rng) -> CheckResult`` under ``name`` (usable as a decorator)."""

    def decorate(f: CheckFunction) -> CheckFunction:
        if name in _REGISTRY and not replace:
            raise ValueError(f"check {name!r} is already registered")
        _REGISTRY[name] = f
        return f

    return decorate(func) if func is not None else decorate


def unregister_check(name: str) -> None:
    """Remove a check (used by tests that register deliberately wrong ones)."""
    _REGISTRY.pop(name, None)


def load_builtin_checks() -> None:
    """Import every module of :mod:`sensorplan.studies.checks`."""
    from sensorplan.studies import checks

    for info in pkgutil.iter_modules(checks.__path__):
        importlib.import_module(f"{checks.__name__}.{info.name}")


def load_plugin(path) -> list[str]:
    """Import a user's check file by path; return the names of the checks it registered.

    The file calls :func:`register_check` at import, exactly like the modules of
    :mod:`sensorplan.studies.checks`. Loading the same file twice is a no-op.
    A plugin is Python code: loading it runs it with the user's own rights.
    """
    import importlib.util
    import sys
    from pathlib import Path

    file = Path(path)
    if not file.is_file():
        raise InputError("--plugin", f"no such file: {path}")
    if file.suffix != ".py":
        raise InputError("--plugin", f"{path} is not a Python file (.py)")
    module_name = f"sensorplan_user_checks_{zlib.crc32(str(file.resolve()).encode()):08x}"
    if module_name in sys.modules:
        return sys.modules[module_name].__sensorplan_checks__
    load_builtin_checks()
    before = set(_REGISTRY)
    spec = importlib.util.spec_from_file_location(module_name, file)
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - a broken user file is bad input
        for name in set(_REGISTRY) - before:
            unregister_check(name)
        if isinstance(exc, SystemExit):
            raise InputError("--plugin", f"{path} calls sys.exit({exc.code!r}) at import") from None
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise InputError("--plugin", f"{path} fails to import: {type(exc).__name__}: {reason}") from None
    added = sorted(set(_REGISTRY) - before)
    if not added:
        raise InputError("--plugin", f"{path} registers no check (call register_check at import)")
    module.__sensorplan_checks__ = added
    sys.modules[module_name] = module
    return added


def registered_checks() -> list[str]:
    load_builtin_checks()
    return sorted(_REGISTRY)


def run_checks(names=None, seed: int = 0) -> list[CheckResult]:
    """Run the named checks (all when ``names`` is empty), each with its own seeded RNG."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**63:
        raise InputError("seed", f"must be an integer from 0 to 2**63-1, got {seed!r}")
    available = registered_checks()
    names = list(names) if names else available
    for name in names:
        if name not in _REGISTRY:
            raise InputError("NAME", f"unknown check {name!r}; available: {', '.join(available)}")
    return [_run_one(name, seed) for name in names]


def _run_one(name: str, seed: int) -> CheckResult:
    """One check; a check that raises or returns something else than a CheckResult is broken input."""
    try:
        result = _REGISTRY[name](check_rng(name, seed))
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - a user's check is user input
        reason = " ".join(str(exc).split())[:200]
        raise InputError(f"check {name!r}", f"raised {type(exc).__name__}: {reason}") from None
    if not isinstance(result, CheckResult):
        raise InputError(f"check {name!r}", f"returned {type(result).__name__}, expected a CheckResult "
                                            "(use sensorplan.studies.verify.compare)")
    return result


def check_rng(name: str, seed: int = 0) -> np.random.Generator:
    """The random generator of check ``name``: a function of its name and ``seed`` only,
    so registering more checks never moves another check's test points."""
    return np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(name.encode())]))


def central_difference(f: Callable[[np.ndarray], np.ndarray], x: np.ndarray,
                       step: float = 1e-6) -> np.ndarray:
    """Jacobian of ``f`` at ``x`` by central differences, shape (len(f(x)), len(x)).

    The step is scaled by ``max(1, |x_j|)`` for each coordinate.
    """
    x = np.asarray(x, dtype=float)
    columns = []
    for j in range(x.size):
        h = step * max(1.0, abs(x[j]))
        e = np.zeros_like(x)
        e[j] = h
        columns.append((np.atleast_1d(f(x + e)) - np.atleast_1d(f(x - e))) / (2.0 * h))
    return np.stack(columns, axis=-1)


def compare(name: str, pairs, tolerance: float, floor: float = 1e-12) -> CheckResult:
    """Summarise ``pairs`` of (candidate, reference) arrays into a :class:`CheckResult`.

    The relative error of an entry is ``|a - b| / max(|b|, floor)``; the check
    passes when the maximum relative error is at most ``tolerance``.
    """
    max_abs = 0.0
    max_rel = 0.0
    n_points = 0
    for candidate, reference in pairs:
        a = np.asarray(candidate, dtype=float)
        b = np.asarray(reference, dtype=float)
        if a.shape != b.shape or not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            return CheckResult(name, float("inf"), float("inf"), tolerance, False, n_points + 1)
        err = np.abs(a - b)
        max_abs = max(max_abs, float(np.max(err, initial=0.0)))
        max_rel = max(max_rel, float(np.max(err / np.maximum(np.abs(b), floor), initial=0.0)))
        n_points += 1
    return CheckResult(name, max_abs, max_rel, tolerance, bool(max_rel <= tolerance), n_points)
