"""The ``sensorplan`` command line (reference: docs/cli.md).

Exit codes (:data:`EXIT_STATUS`): 0 success; 1 a check failed; 2 bad input or
usage (one line on stderr naming the bad field); 3 a solver failed (its status
in the message or JSON); 4 a sweep finished with failed rows (named on
stderr). ``--json`` prints exactly one JSON object on stdout: anything a native
solver prints is sent to stderr while the command runs.
"""
from __future__ import annotations

import argparse
import functools
import json
import os
import sys

from sensorplan.models.errors import CheckFailed, RowsFailed, SolverError
from sensorplan.models.stdio import native_stdout_redirected
from sensorplan.studies import boundary, commands, registry

EXIT_STATUS = (
    "exit status: 0 success; 1 a check failed (or, with --strict, a claim not reproduced); 2 bad input or usage "
    "(one line on stderr naming the bad field); 3 a solver failed (its status in the message); 4 a sweep "
    "(study run, reproduce) finished but some rows failed: each is named on stderr (study, grid point, "
    "replicate, error) and in summary.json; `study run NAME --retry-failed` recomputes them; 130 interrupted "
    "(Ctrl-C): the rows stored so far are kept and a rerun resumes")


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line and exit 2."""

    def error(self, message):  # noqa: D102 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


class _LazyCommands(argparse._SubParsersAction):
    """Sub-commands whose arguments are added when one is chosen, so that a command's
    module, and what it imports, loads only when that command runs (or shows its help).

    argparse has no public hook for this; the sub-parsers action is subclassed, as
    ``docs/make_cli_reference.py`` already reads it.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._completions = {}

    def add_lazy_parser(self, name: str, complete, **kwargs) -> argparse.ArgumentParser:
        """A sub-parser whose arguments ``complete(parser)`` adds once ``name`` is chosen."""
        parser = self.add_parser(name, **kwargs)
        self._completions[name] = lambda: complete(parser)
        return parser

    def complete_all(self) -> None:
        for name in list(self._completions):
            self._completions.pop(name)()

    def __call__(self, parser, namespace, values, option_string=None):
        if values and values[0] in self._completions:
            self._completions.pop(values[0])()
        super().__call__(parser, namespace, values, option_string)


SOLVE_TARGETS = "sensorplan.studies.solve"


def _add_solve_target(parser, entry) -> None:
    module = entry.load()
    module.add_arguments(parser)
    _add_json(parser)
    parser.set_defaults(handler=module.run)


def _add_json(parser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def build_parser(lazy: bool = True) -> argparse.ArgumentParser:
    """The ``sensorplan`` parser; with ``lazy``, a solve target's module is imported only when it is chosen."""
    parser = _Parser(prog="sensorplan", description="Information-driven sensor path planning and control: "
                     "reference OCPs, gradient verification and parameter-sweep studies (Lu, Duke 2014).",
                     epilog=EXIT_STATUS)
    parser.add_argument("--version", action=_Version, nargs=0, help="show the version and exit")
    parser.add_argument("--debug", action="store_true",
                        help="print the full traceback of a failure (accepted anywhere on the line)")
    subcommands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    solve = subcommands.add_parser("solve", help="solve a reference problem")
    targets = solve.add_subparsers(dest="target", metavar="PROBLEM", required=True, action=_LazyCommands)
    for name, entry in registry.entries(SOLVE_TARGETS).items():
        targets.add_lazy_parser(name, functools.partial(_add_solve_target, entry=entry),
                                help=entry.summary, description=entry.summary)
    if not lazy:
        targets.complete_all()

    verify = subcommands.add_parser("verify", help="check closed forms against CasADi AD and finite differences")
    verify.add_argument("names", nargs="*", metavar="NAME", help="checks to run (default: all)")
    verify.add_argument("--list", action="store_true", help="list the registered checks")
    verify.add_argument("--seed", type=boundary.seed, default=0, help="seed of the random test points")
    verify.add_argument("--plugin", action="append", default=[], metavar="FILE",
                        help="Python file of your own checks, functions decorated with @register_check "
                             "(repeatable); with no NAME, only the plugins' checks run")
    _add_json(verify)
    verify.set_defaults(handler=_run_verify)

    commands.add_parsers(subcommands, _add_json)
    return parser


class _Version(argparse.Action):
    """``--version``: the installed version, looked up only when asked for."""

    def __call__(self, parser, namespace, values, option_string=None):
        from importlib import metadata

        try:
            version = metadata.version("sensorplan")
        except metadata.PackageNotFoundError:  # pragma: no cover - source tree without install
            version = "unknown"
        print(f"sensorplan {version}")
        parser.exit()


def _run_verify(args) -> dict:
    from sensorplan.studies import verify

    checks = verify.builtin_checks()
    from_plugins = verify.add_plugins(checks, args.plugin)
    if args.list:
        return {"checks": sorted(checks)}
    results = verify.run_checks(args.names or from_plugins, seed=args.seed, checks=checks)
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
        except RowsFailed as exc:
            result, status = exc.result, 4
            print(f"sensorplan: {len(exc.failures)} rows failed:", file=sys.stderr)
            for line in exc.failures[:20]:
                print(f"  {line}", file=sys.stderr)
            if len(exc.failures) > 20:
                print(f"  ... and {len(exc.failures) - 20} more (summary.json lists them)", file=sys.stderr)
        if result is not None:
            out.write((json.dumps(boundary.finite_json(result), allow_nan=False)
                       if as_json else _format_text(result)) + "\n")
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
