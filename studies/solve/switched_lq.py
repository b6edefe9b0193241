"""``sensorplan solve switched-lq``: the switched LQ problem (6.15)-(6.17) by one method.

Methods (the table :data:`METHODS`; adding one is one entry):

* ``exact``    -- switched-Riccati sets with pruning (certified ``lower_bound``/``upper_bound``);
* ``sdre``     -- the dissertation's (6.19)-(6.20) by forward-backward sweeps (a heuristic);
* ``shooting`` -- multiple-shooting QP with the mode sequence fixed to the exact one;
* ``minlp``    -- free modes by bonmin on the convex disaggregated MIQP;
* ``relaxed``  -- its convex relaxation (``lower_bound``);
* ``adp``      -- hybrid ADP (:mod:`sensorplan.solvers.switched.adp.hybrid`, default options).

``cost`` is always (6.17) re-evaluated by simulating the returned controls;
methods other than ``exact`` also report ``exact_cost`` and ``relative_gap``
``(cost - exact_cost) / exact_cost`` (and ``lower_bound_gap`` for ``relaxed``).
"""
from __future__ import annotations

import json
import time
from pathlib import Path

from sensorplan.models import validation
from sensorplan.models.errors import InputError, SolverError
from sensorplan.models.switched import MAX_HORIZON, SwitchedLQ, chapter6_example
from sensorplan.studies import boundary

NAME = "switched-lq"
MAX_FILE_BYTES = 16 * 2**20
HELP = "switched LQ problem of Section 6.3 (6.15)-(6.18): exact, SDRE, multiple shooting, MINLP, relaxation"


def _exact(problem, args):
    from sensorplan.solvers.switched.exact import solve_exact

    return solve_exact(problem).to_dict()


def _with_gap(problem, result: dict) -> dict:
    from sensorplan.solvers.switched.exact import solve_exact

    exact = solve_exact(problem)
    result["exact_cost"] = float(exact.cost)
    scale = abs(exact.cost) if exact.cost else 1.0
    result["relative_gap"] = (result["cost"] - exact.cost) / scale
    if result.get("lower_bound") is not None:
        result["lower_bound_gap"] = (result["lower_bound"] - exact.cost) / scale
    return result


def _sdre(problem, args):
    from sensorplan.solvers.switched.sdre import solve_sdre

    return _with_gap(problem, solve_sdre(problem).to_dict())


def _shooting(problem, args):
    from sensorplan.solvers.switched.shooting import fixed_sequence_qp
    from sensorplan.solvers.switched.exact import solve_exact

    return _with_gap(problem, fixed_sequence_qp(problem, solve_exact(problem).modes).to_dict())


def _minlp(problem, args):
    from sensorplan.solvers.switched.shooting import solve_minlp

    return _with_gap(problem, solve_minlp(problem).to_dict())


def _relaxed(problem, args):
    from sensorplan.solvers.switched.shooting import solve_relaxed

    return _with_gap(problem, solve_relaxed(problem).to_dict())


def _adp(problem, args):
    """Hybrid ADP with the default :class:`ADPOptions`: the best policy of its cycles (modes, controls,
    states, cost (6.17)); its JSON adds ``cycles`` and ``history`` (per cycle: cost, modes, critic
    residual, discrete-actor fit accuracy). A diverged run is a SolverError with status ``diverged``."""
    from sensorplan.solvers.switched.adp.hybrid import solve_switched_lq_adp

    start = time.perf_counter()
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
    })


METHODS = {"exact": _exact, "sdre": _sdre, "shooting": _shooting, "minlp": _minlp, "relaxed": _relaxed,
           "adp": _adp}


def add_arguments(parser) -> None:
    parser.add_argument("--method", choices=sorted(METHODS), default="exact", help="solution method")
    parser.add_argument("--problem", metavar="FILE",
                        help="JSON or TOML file with keys A, B, Q, R (one matrix per mode), Pf, x0, N")
    parser.add_argument("--horizon", metavar="N", help="horizon N (default: the problem's, 100)")
    parser.add_argument("--x0", metavar="X1,X2,...", help="initial state (default [0.5596, -0.6387])")
    parser.add_argument("--seed", type=boundary.seed, default=0, help="seed (stochastic methods: adp)")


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
