"""The registry behind ``sensorplan verify``.

A *check* compares a closed form of the dissertation against CasADi AD and
against central finite differences at many random points. A check is a
module-level function ``check(rng) -> CheckResult`` declared with
:func:`register_check`; the built-in ones live in the modules of
:mod:`sensorplan.studies.checks` (found by :mod:`sensorplan.studies.registry`),
a user's own in a file loaded by ``sensorplan verify --plugin FILE``
(:func:`load_plugin`).
"""
from __future__ import annotations

import zlib
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from sensorplan.models.errors import InputError
from sensorplan.studies import registry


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
CHECKS = "sensorplan.studies.checks"


def register_check(name: str, func: CheckFunction | None = None):
    """Declare ``func(rng) -> CheckResult`` as the check ``name`` of its module (usable as a decorator).

    ``sensorplan verify`` runs the decorated functions found among the names of
    every module of :mod:`sensorplan.studies.checks` and of each ``--plugin FILE``
    (so the function must be bound to a module-level name, as a decorated ``def`` is).
    """

    def declare(f: CheckFunction) -> CheckFunction:
        f.sensorplan_check_name = name
        return f

    return declare(func) if func is not None else declare


def checks_of(module) -> dict[str, CheckFunction]:
    """The functions decorated with :func:`register_check` among a loaded module's names, by check name."""
    return {f.sensorplan_check_name: f for f in vars(module).values()
            if callable(f) and isinstance(getattr(f, "sensorplan_check_name", None), str)}


def builtin_checks() -> dict[str, CheckFunction]:
    """The checks of every module of :mod:`sensorplan.studies.checks`, by name."""
    found = {}
    for entry in registry.entries(CHECKS).values():
        _merge(found, checks_of(entry.load()), entry.module, "check")
    return found


def load_plugin(path) -> dict[str, CheckFunction]:
    """The checks of a user's file, loaded by path (``sensorplan verify --plugin FILE``)."""
    declared = checks_of(registry.load_file(path, "--plugin", prefix="sensorplan_user_checks"))
    if not declared:
        raise InputError("--plugin", f"{path} declares no check (decorate a function with @register_check)")
    return declared


def add_plugins(checks: dict[str, CheckFunction], paths) -> list[str]:
    """Add the checks of the ``paths`` files (each loaded once) to ``checks``; return their names."""
    added, loaded = [], set()
    for path in paths:
        if Path(path).resolve() in loaded:
            continue
        loaded.add(Path(path).resolve())
        declared = load_plugin(path)
        _merge(checks, declared, path, "--plugin")
        added.extend(sorted(declared))
    return added


def _merge(checks: dict, declared: dict, where, field: str) -> None:
    """Add ``declared`` to ``checks``; one name for two different functions is an error."""
    twice = sorted(name for name in set(checks) & set(declared) if checks[name] is not declared[name])
    if twice:
        raise InputError(field, f"check {twice[0]!r} of {where} is already defined")
    checks.update(declared)


def run_checks(names=None, seed: int = 0, checks: dict[str, CheckFunction] | None = None) -> list[CheckResult]:
    """Run the named ``checks`` (all when ``names`` is empty; default the built-in ones), each with its
    own seeded RNG."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**63:
        raise InputError("seed", f"must be an integer from 0 to 2**63-1, got {seed!r}")
    checks = builtin_checks() if checks is None else checks
    names = list(names) if names else sorted(checks)
    for name in names:
        if name not in checks:
            raise InputError("NAME", f"unknown check {name!r}; available: {', '.join(sorted(checks))}")
    return [_run_one(name, checks[name], seed) for name in names]


def _run_one(name: str, check: CheckFunction, seed: int) -> CheckResult:
    """One check; a check that raises or returns something else than a CheckResult is broken input."""
    try:
        result = check(check_rng(name, seed))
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
