"""The ``sensorplan`` command line (see CONTRACT.md).

Exit codes: 0 success; 1 a check failed; 2 bad input or usage (one line on
stderr naming the bad field); 3 a solver failed (its status in the message or
JSON). ``--json`` prints exactly one JSON object on stdout: anything a native
solver prints is sent to stderr while the command runs.
"""
from __future__ import annotations

import argparse
import importlib
import json
import os
import pkgutil
import sys
from importlib import metadata

from sensorplan.models.errors import CheckFailed, SolverError
from sensorplan.models.stdio import native_stdout_redirected
from sensorplan.studies import boundary


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line and exit 2."""

    def error(self, message):  # noqa: D102 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


def _version() -> str:
    try:
        return metadata.version("sensorplan")
    except metadata.PackageNotFoundError:  # pragma: no cover - source tree without install
        return "unknown"


def solve_targets() -> dict:
    """The modules of :mod:`sensorplan.studies.solve`, keyed by their ``NAME``."""
    from sensorplan.studies import solve

    targets = {}
    for info in pkgutil.iter_modules(solve.__path__):
        module = importlib.import_module(f"{solve.__name__}.{info.name}")
        if hasattr(module, "NAME"):
            targets[module.NAME] = module
    return targets


def _add_json(parser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="sensorplan", description="Information-driven sensor path planning and control: "
                     "reference OCPs, gradient verification and parameter-sweep studies (Lu, Duke 2014).")
    parser.add_argument("--version", action="version", version=f"sensorplan {_version()}")
    parser.add_argument("--debug", action="store_true",
                        help="print the full traceback of a failure (accepted anywhere on the line)")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    solve = commands.add_parser("solve", help="solve a reference problem")
    targets = solve.add_subparsers(dest="target", metavar="PROBLEM", required=True)
    for name, module in sorted(solve_targets().items()):
        target = targets.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(target)
        _add_json(target)
        target.set_defaults(handler=module.run)

    verify = commands.add_parser("verify", help="check closed forms against CasADi AD and finite differences")
    verify.add_argument("names", nargs="*", metavar="NAME", help="checks to run (default: all)")
    verify.add_argument("--list", action="store_true", help="list the registered checks")
    verify.add_argument("--seed", type=boundary.seed, default=0, help="seed of the random test points")
    verify.add_argument("--plugin", action="append", default=[], metavar="FILE",
                        help="Python file that registers your own checks with register_check (repeatable); "
                             "with no NAME, only the plugins' checks run")
    _add_json(verify)
    verify.set_defaults(handler=_run_verify)

    from sensorplan.studies import commands as study_commands

    study_commands.add_parsers(commands, _add_json)
    return parser


def _run_verify(args) -> dict:
    from sensorplan.studies import verify

    plugin_checks = [name for path in args.plugin for name in verify.load_plugin(path)]
    if args.list:
        return {"checks": verify.registered_checks()}
    results = verify.run_checks(args.names or plugin_checks, seed=args.seed)
    report = {"checks": [r.to_dict() for r in results], "passed": all(r.passed for r in results)}
    if not report["passed"]:
        raise CheckFailed(report)
    return report


def _format_text(result: dict) -> str:
    if "checks" in result and result["checks"] and isinstance(result["checks"][0], dict):
        width = max(len("check"), *(len(c["name"]) for c in result["checks"]))
        rows = [f"{'check':{width}s} {'max_abs_err':>12s} {'max_rel_err':>12s} {'tol':>9s} {'points':>6s}  result"]
        for c in result["checks"]:
            rows.append(f"{c['name']:{width}s} {c['max_abs_err']:12.3e} {c['max_rel_err']:12.3e} "
                        f"{c['tolerance']:9.1e} {c['n_points']:6d}  {'ok' if c['passed'] else 'FAILED'}")
        rows.append("all checks passed" if result.get("passed") else "SOME CHECKS FAILED")
        return "\n".join(rows)
    if "checks" in result and all(isinstance(c, str) for c in result["checks"]):
        return "\n".join(result["checks"])
    if "text" in result:
        return str(result["text"])
    return "\n".join(f"{k}: {v}" for k, v in result.items() if not isinstance(v, (list, dict)))


def main(argv=None) -> int:
    """Run one command; every failure is one stderr line and an exit code (see :mod:`.boundary`)."""
    return boundary.guarded(_main, sys.argv[1:] if argv is None else [str(a) for a in argv])


def _main(argv, debug: bool) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    as_json = getattr(args, "json", False)
    status = 0
    with native_stdout_redirected(2) as original, os.fdopen(original, "w") as out:  # banners cannot corrupt JSON
        try:
            result = args.handler(args)
            boundary.check_solution(args, result)
        except SolverError as exc:
            boundary.report_failure(f"solver failed: {exc}", debug)
            result, status = {"status": exc.status, "solver": exc.solver, "error": str(exc)}, 3
        except CheckFailed as exc:
            result, status = exc.args[0], 1
        if result is not None:
            out.write((json.dumps(boundary.finite_json(result), default=_json_default, allow_nan=False)
                       if as_json else _format_text(result)) + "\n")
    return status


def _json_default(value):
    import numpy as np

    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
