"""``sensorplan solve switched-lq``: the switched LQ problem (6.15)-(6.17) by one method.

Methods (the table :data:`METHODS`; adding one is one entry):

* ``exact``    -- switched-Riccati sets with pruning (certified ``lower_bound``/``upper_bound``,
  ``relative_certificate``; ``--slack``, ``--pruning``, ``--max-set-size``; docs/switched.md);
* ``sdre``     -- the dissertation's (6.19)-(6.20) by forward-backward sweeps (a heuristic);
* ``shooting`` -- multiple-shooting QP with the mode sequence fixed to the exact one;
* ``minlp``    -- free modes by bonmin on the convex disaggregated MIQP (``--warm-start``,
  ``--time-limit``; ``lower_bound`` from the convex relaxation);
* ``relaxed``  -- its convex relaxation (``lower_bound``);
* ``adp``      -- hybrid ADP (:mod:`sensorplan.solvers.switched.adp.hybrid`, default options).

``cost`` is always (6.17) re-evaluated by simulating the returned controls;
methods other than ``exact`` also report ``exact_cost`` and ``relative_gap``
``(cost - exact_cost) / exact_cost`` (and ``lower_bound_gap`` for ``relaxed``).
Solves that can take more than a few seconds report progress on stderr
(``--quiet`` silences it); stdout carries only the result.
"""
from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path

import numpy as np

from sensorplan.models import validation
from sensorplan.models.errors import InputError, SolverError
from sensorplan.models.switched import MAX_HORIZON, SwitchedLQ, chapter6_example
from sensorplan.solvers.switched.pruning import PRUNING
from sensorplan.studies import boundary

MAX_FILE_BYTES = 16 * 2**20
HELP = "switched LQ problem of Section 6.3 (6.15)-(6.18): exact, SDRE, multiple shooting, MINLP, relaxation"


class _Heartbeat:
    """A line ``label: running, t s`` on stderr every ``every_s`` seconds while a blocking solve runs."""

    def __init__(self, label: str, enabled: bool = True, every_s: float = 5.0):
        self.label, self.enabled, self.every_s = label, enabled, every_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        start = time.perf_counter()
        while not self._stop.wait(self.every_s):
            print(f"{self.label}: running, {time.perf_counter() - start:.0f} s", file=sys.stderr, flush=True)

    def __enter__(self):
        if self.enabled:
            self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        if self.enabled:
            self._thread.join()


def _solve_exact(problem, args):
    from sensorplan.solvers.switched.exact import solve_exact, stderr_progress

    return solve_exact(problem, slack=args.slack, pruning=args.pruning, max_set_size=args.max_set_size,
                       progress=None if args.json_quiet else stderr_progress())


def _exact(problem, args):
    return _solve_exact(problem, args).to_dict()


def _with_gap(problem, result: dict, args, exact=None) -> dict:
    """``result`` with the gap to the exact optimum (``exact``: that solve, when already made)."""
    exact = _solve_exact(problem, args) if exact is None else exact
    result["exact_cost"] = float(exact.cost)
    scale = abs(exact.cost) if exact.cost else 1.0
    result["relative_gap"] = (result["cost"] - exact.cost) / scale
    if result.get("lower_bound") is not None:
        result["lower_bound_gap"] = (result["lower_bound"] - exact.cost) / scale
    return result


def _sdre(problem, args):
    from sensorplan.solvers.switched.sdre import solve_sdre

    return _with_gap(problem, solve_sdre(problem).to_dict(), args)


def _shooting(problem, args):
    from sensorplan.solvers.switched.shooting import fixed_sequence_qp

    exact = _solve_exact(problem, args)
    return _with_gap(problem, fixed_sequence_qp(problem, exact.modes).to_dict(), args, exact)


def _minlp(problem, args):
    from sensorplan.solvers.switched.sdre import solve_sdre
    from sensorplan.solvers.switched.shooting import solve_minlp, solve_relaxed

    warm = {"sdre": lambda: solve_sdre(problem), "exact": lambda: _solve_exact(problem, args),
            "none": lambda: None}[args.warm_start]()
    with _Heartbeat(f"minlp (bonmin, time limit {args.time_limit:g} CPU s)", enabled=not args.json_quiet):
        result = solve_minlp(problem, time_limit_s=args.time_limit, warm_start=warm).to_dict()
    # the convex relaxation's optimum: a proven lower bound whatever bonmin's status
    result["lower_bound"] = solve_relaxed(problem, upper_bound=result["cost"]).lower_bound
    return _with_gap(problem, result, args, warm if args.warm_start == "exact" else None)


def _relaxed(problem, args):
    from sensorplan.solvers.switched.shooting import solve_relaxed

    return _with_gap(problem, solve_relaxed(problem).to_dict(), args)


def _adp(problem, args):
    """Hybrid ADP with the default :class:`ADPOptions`: the best policy of its cycles (modes, controls,
    states, cost (6.17)); its JSON adds ``cycles`` and ``history`` (per cycle: cost, modes, critic
    residual, discrete-actor fit accuracy). A diverged run is a SolverError with status ``diverged``."""
    from sensorplan.solvers.switched.adp.hybrid import solve_switched_lq_adp

    start = time.perf_counter()
    with _Heartbeat("adp", enabled=not args.json_quiet):
        result = solve_switched_lq_adp(problem, seed=args.seed)
    elapsed = time.perf_counter() - start
    if result.status == "diverged":
        raise SolverError("hybrid-adp", "diverged", f"cost {result.rollout.cost:g} after {result.cycles} cycles")
    roll = result.rollout
    return _with_gap(problem, {
        "method": "adp",
        "cost": float(problem.cost(roll.modes, roll.u)),
        "modes": [int(m) for m in roll.modes],
        "u": roll.u.tolist(),
        "x": roll.x.tolist(),
        "status": result.status,
        "solve_time_s": elapsed,
        "cycles": result.cycles,
        "history": [h.as_dict() for h in result.history],
    }, args)


METHODS = {"exact": _exact, "sdre": _sdre, "shooting": _shooting, "minlp": _minlp, "relaxed": _relaxed,
           "adp": _adp}


def add_arguments(parser) -> None:
    parser.add_argument("--method", choices=sorted(METHODS), default="exact", help="solution method")
    parser.add_argument("--problem", metavar="FILE",
                        help="JSON or TOML file with keys A, B, Q, R (one matrix per mode), Pf, x0, N")
    parser.add_argument("--horizon", metavar="N", help="horizon N (default: the problem's, 100)")
    parser.add_argument("--x0", metavar="X1,X2,...", help="initial state (default [0.5596, -0.6387])")
    parser.add_argument("--seed", type=boundary.seed, default=0, help="seed (stochastic methods: adp)")
    parser.add_argument("--slack", type=_positive(float), default=1e-10,
                        help="exact: relative pruning slack per step for n >= 3 (default 1e-10; "
                             "larger values = relaxed mode, see lower_bound)")
    parser.add_argument("--pruning", choices=PRUNING, default="exact", help="exact: pruning test")
    parser.add_argument("--max-set-size", type=_positive(int), default=None,
                        help="exact: cap on |H_k| (the step's slack grows 10x until it fits, up to 0.1)")
    parser.add_argument("--time-limit", type=_positive(float), default=120.0,
                        help="minlp: bonmin's time limit in seconds (default 120)")
    parser.add_argument("--warm-start", choices=("sdre", "exact", "none"), default="sdre",
                        help="minlp: bonmin's starting point and cutoff (default sdre)")
    parser.add_argument("--quiet", dest="json_quiet", action="store_true",
                        help="no progress lines on stderr")


def _positive(cast):
    """An argparse type: a finite number > 0 of type ``cast`` (int or float); argparse names the option."""
    def parse(text):
        try:
            value = cast(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a {cast.__name__}, got {text!r}") from None
        if not (np.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f"expected a positive {cast.__name__}, got {text!r}")
        return value
    return parse


def load_problem(path: str) -> SwitchedLQ:
    """A :class:`SwitchedLQ` from a JSON or TOML file (keys A, B, Q, R, Pf, x0, N)."""
    file = Path(path)
    try:
        size = file.stat().st_size
        if size > MAX_FILE_BYTES:
            raise InputError("--problem", f"{path} is {size} bytes; a problem file is at most {MAX_FILE_BYTES}")
        text = file.read_bytes().decode("utf-8")
    except OSError as exc:
        raise InputError("--problem", f"cannot read {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise InputError("--problem", f"{path} is not a UTF-8 text file (JSON or TOML)") from None
    try:
        if file.suffix.lower() == ".toml":
            try:
                import tomllib
            except ModuleNotFoundError:  # pragma: no cover - Python 3.10
                import tomli as tomllib
            data = tomllib.loads(text)
        else:
            data = json.loads(text)
    except (ValueError, RecursionError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if isinstance(exc, RecursionError):
            reason = "nested too deeply"
        raise InputError("--problem", f"cannot parse {path}: {reason}") from None
    if not isinstance(data, dict):
        raise InputError("--problem", "expected a table/object with keys A, B, Q, R, Pf, x0, N")
    try:
        return SwitchedLQ.from_dict(data)
    except RecursionError:
        raise InputError("--problem", f"{path}: a matrix is nested too deeply") from None


def build_problem(args) -> SwitchedLQ:
    """The problem of the command line: file or chapter-6 example, then --horizon and --x0."""
    problem = load_problem(args.problem) if args.problem else chapter6_example()
    changes = {}
    if args.horizon is not None:
        changes["N"] = validation.positive_int("--horizon", args.horizon, maximum=MAX_HORIZON)
    if args.x0 is not None:
        changes["x0"] = validation.parse_vector("--x0", args.x0, problem.n_states)
    return problem.with_(**changes) if changes else problem


def run(args) -> dict:
    problem = build_problem(args)
    return METHODS[args.method](problem, args)
