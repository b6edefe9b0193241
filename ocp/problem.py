"""Direct multiple-shooting optimal control problems, written like the maths.

The builder declares an OCP on a grid of ``N`` control intervals over
``[t0, t0 + T]`` (``T`` fixed or free), then transcribes it by direct multiple
shooting into one CasADi NLP built with :func:`casadi.nlpsol` directly: the
decision vector, its bounds and the constraint vector are plain attributes of
:meth:`OCP.transcribe` (an :class:`NLP`: ``w, lbw, ubw, g, lbg, ubg, f, p``), as
in CasADi's own ``direct_multiple_shooting.py``; :meth:`OCP.solver` returns the
``nlpsol`` Function itself.

Quick reference::

    from sensorplan.ocp import OCP, FreeTime

    ocp = OCP(N=50, T=20.0)                   # or T=FreeTime(guess=10.0, lb=0.1, ub=100.0)
    x = ocp.state("x", 4)                     # states, controls, parameters are SX symbols
    u = ocp.control("u", 2)                   # ocp.control("w", 2, discrete=True): integer (bonmin)
    x0 = ocp.parameter("x0", 4)               # value given at solve time: one build, many solves
    r = ocp.parameter("r", 2, grid="control") # one value per interval: (N, 2) at solve time
    ocp.set_ode(f(x, u), integrator="rk4", substeps=4)   # or "cvodes"; or ocp.set_discrete(x_next)
    ocp.add_stage_cost(u.T @ u)               # Lagrange term: a quadrature state integrated by the
                                              # same scheme as the states (summed if discrete)
    ocp.add_terminal_cost(x.T @ x)            # Mayer term, at t0 + T
    ocp.minimize_time()                       # adds T (needs FreeTime)
    ocp.subject_to(ocp.bounded(-1, x[0] * u[0], 1))   # path constraint at every node
    ocp.subject_to(x[1] >= -0.25)             # ==, <=, >= on SX; a side may hold parameters
    ocp.subject_to_initial(x == x0)           # boundary constraints at t0 ...
    ocp.subject_to_final(x[:2] == [10, 0])    # ... and at t0 + T
    ocp.set_bounds(u, -1, 1)                  # box bounds on the decision variables (all nodes)
    sol = ocp.solve(params={"x0": [0, 1, 0, 0], "r": r_traj}, guess={"x": ..., "u": ..., "T": 5.0},
                    solver="ipopt", options={"ipopt.tol": 1e-10})   # default "auto" (fatrop; see
                                              # choose_solver), "fatrop" (a free T by time scaling),
                                              # "sqpmethod" (qrqp), "bonmin" (discrete controls)
    sol = ocp.solve(params=..., warm=sol)     # receding horizon: shifted primal and dual start
    sol = ocp.solve(params=..., compiled=True)   # generated, compiled C code (cached on disk)
    sol.t (N+1,), sol.x (N+1, nx), sol.u (N, nu), sol.T, sol.cost, sol.status, sol.success,
    sol.iterations, sol.timings, sol.sample(t_fine), sol.value(expr)

Conventions
-----------
* Nodes ``k = 0..N`` at ``t_k = t0 + k T / N``; the control is piecewise
  constant, ``u_k`` on ``[t_k, t_{k+1})``. The decision vector is ordered
  stage-wise ``[x_0, u_0, x_1, u_1, ..., x_{N-1}, u_{N-1}, x_N, (T)]`` and the
  constraints stage-wise (the gap ``x_{k+1} - F(x_k, u_k) = 0``, then the
  initial constraints at k = 0 and the path constraints of node k), which gives
  banded KKT matrices and is the stage structure passed to fatrop.
* A path constraint that involves a control holds at nodes ``0..N-1``; one
  that involves only states, parameters, ``ocp.t`` and ``ocp.T`` holds at
  ``0..N``. ``set_bounds`` on a state applies at every node ``0..N``.
* Strict inequalities (``<``, ``>``) are treated as ``<=``, ``>=``.
* ``ocp.t`` is the time symbol (time-varying dynamics, costs, constraints),
  ``ocp.T`` the horizon (a symbol when free, a float when fixed), ``ocp.dt``
  the interval length ``T / N``.
* Everything is built in SX (expanded) unless the integrator is ``"cvodes"``,
  whose NLP is an MX graph around the CVODES integrator.
* Solver output is silenced by default (``ipopt.print_level 0``,
  ``ipopt.sb yes``, ``print_time False``; bonmin, which ignores its log
  levels, has its stdout discarded while it runs); ``verbose=True`` drops
  these defaults, ``options`` override single ones.
* Failure: :meth:`OCP.solve` raises :class:`~sensorplan.models.errors.SolverError`
  carrying the solver's status; with ``strict=False`` it returns the
  :class:`Solution` with ``success False`` instead (iterates as the solver
  left them), for callers that handle failure themselves.
* Bad declarations (wrong dimensions, ``lb > ub``, undeclared symbols, a
  terminal cost that uses a control, ...) raise
  :class:`~sensorplan.models.errors.InputError` naming the field at the call
  that declares them.
"""
from __future__ import annotations

import contextlib
import functools
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from sensorplan.models.errors import InputError, SolverError
from sensorplan.models.integrators import rk4
from sensorplan.models.stdio import native_stdout_silenced
from sensorplan.models.validation import positive_int
from sensorplan.ocp.codegen import compiled_by_default, compiled_nlpsol
from sensorplan.ocp.nlp import NLP, NODE_GROUPS
from sensorplan.ocp.interrupts import native_solve, raise_if_interrupted
from sensorplan.ocp.solution import Solution

INTEGRATORS = ("rk4", "cvodes")
_WORDS = {"state": "the states", "control": "the controls", "parameter": "the parameters",
          "t": "the time t", "T": "the horizon T"}
SOLVERS = ("ipopt", "fatrop", "sqpmethod", "bonmin")
#: Solvers that can evaluate the NLP from a compiled library (bonmin asks CasADi for derivatives of its own).
COMPILABLE = ("ipopt", "fatrop", "sqpmethod")
#: The solver ``solver="auto"`` picks for a continuous-variable multiple-shooting NLP (stage structure).
AUTO_STRUCTURED = "fatrop"
#: IPOPT options of a receding-horizon warm start (``solve(warm=...)``): start from the given duals.
WARM_OPTIONS = {"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-6,
                "ipopt.warm_start_mult_bound_push": 1e-6, "ipopt.mu_init": 1e-4}


@dataclass(frozen=True)
class FreeTime:
    """A free horizon ``T`` (minimum-time problems): initial guess and bounds in seconds."""

    guess: float
    lb: float = 0.0
    ub: float = float("inf")

    def __post_init__(self):
        for name in ("guess", "lb", "ub"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or np.isnan(value):
                raise InputError(f"T.{name}", f"expected a number, got {value!r}")
        if self.lb < 0:
            raise InputError("T.lb", f"a horizon cannot be negative, got {self.lb}")
        if self.lb > self.ub:
            raise InputError("T", f"lower bound exceeds upper bound: {self.lb} > {self.ub}")
        if not self.lb <= self.guess <= self.ub or not np.isfinite(self.guess) or self.guess <= 0:
            raise InputError("T.guess", f"expected a positive guess in [{self.lb}, {self.ub}], got {self.guess}")


@dataclass(frozen=True)
class Bounded:
    """The double-sided constraint ``lb <= expr <= ub`` (see :meth:`OCP.bounded`)."""

    lb: object
    expr: ca.SX
    ub: object


@dataclass
class _Variable:
    name: str
    symbol: ca.SX
    kind: str  # "state" | "control" | "parameter"
    discrete: bool = False
    per_interval: bool = False  # a parameter with one value per control interval


@dataclass
class _Constraints:
    """Constraint rows ``lb <= g <= ub`` collected at one place (path, initial, final)."""

    g: list = field(default_factory=list)
    lb: list = field(default_factory=list)
    ub: list = field(default_factory=list)

    def add(self, g, lb, ub):
        self.g.append(g)
        self.lb.append(lb)
        self.ub.append(ub)

    def stacked(self):
        if not self.g:
            return ca.SX(0, 1), np.zeros(0), np.zeros(0)
        return ca.vertcat(*self.g), np.array(self.lb, dtype=float), np.array(self.ub, dtype=float)


def _declaration(method):
    """A declaring method: timed into ``declare_s``; a successful call drops the cached transcriptions.

    Each declaring method validates all of its input before it changes
    anything, so a rejected call leaves the OCP as it was.
    """
    @functools.wraps(method)
    def declare(self, *args, **kwargs):
        start = time.perf_counter()
        try:
            result = method(self, *args, **kwargs)
            self._transcriptions.clear()
            self._solvers.clear()
            self._node_functions = None
            return result
        finally:
            self._declare_s += time.perf_counter() - start
    return declare


class OCP:
    """An optimal control problem transcribed by direct multiple shooting.

    Parameters
    ----------
    N : int
        Number of control intervals.
    T : float | FreeTime
        Horizon in seconds, fixed (> 0) or free.
    t0 : float
        Initial time in seconds.
    """

    def __init__(self, N: int, T, t0: float = 0.0):
        self.N = positive_int("N", N)
        if isinstance(T, FreeTime):
            self._free_time = T
            self._T_value = None
        else:
            try:
                value = float(T)
            except (TypeError, ValueError):
                raise InputError("T", f"expected a positive number or FreeTime, got {T!r}") from None
            if not np.isfinite(value) or value <= 0:
                raise InputError("T", f"expected a positive horizon, got {T!r}")
            self._free_time = None
            self._T_value = value
        try:
            self.t0 = float(t0)
        except (TypeError, ValueError):
            raise InputError("t0", f"expected a number, got {t0!r}") from None
        self._T_symbol = ca.SX.sym("T")
        self.t = ca.SX.sym("t")
        self._variables: list[_Variable] = []
        self._bounds: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._dynamics = None  # ("ode", rhs, integrator, substeps) | ("discrete", x_next)
        self._stage_cost = ca.SX(0)
        self._terminal_cost = ca.SX(0)
        self._time_weight = 0.0
        self._path = _Constraints()
        self._initial = _Constraints()
        self._final = _Constraints()
        self._solvers: dict = {}
        self._transcriptions: dict = {}
        self._node_functions = None
        self._declare_s = 0.0

    # ------------------------------------------------------------------ declarations
    @property
    def T(self):
        """The horizon: an SX symbol when free, else the float."""
        return self._T_symbol if self._free_time is not None else self._T_value

    @property
    def dt(self):
        """Length of a control interval, ``T / N`` (s)."""
        return self.T / self.N

    @property
    def free_time(self) -> bool:
        return self._free_time is not None

    def _declare(self, name: str, n: int, kind: str, discrete: bool = False, per_interval: bool = False) -> ca.SX:
        if not isinstance(name, str) or not name.isidentifier():
            raise InputError(f"{kind} name", f"expected an identifier, got {name!r}")
        if name in ("T", "t") or any(v.name == name for v in self._variables):
            raise InputError(f"{kind} {name!r}", "name already declared (or reserved: t, T)")
        n = positive_int(f"{kind} {name!r} size", n)
        symbol = ca.SX.sym(name, n)
        taken = {v.symbol[i].name() for v in self._variables for i in range(v.symbol.numel())}
        if taken & {symbol[i].name() for i in range(n)}:
            raise InputError(f"{kind} {name!r}", "its entries clash with the names of a declared symbol")
        if kind != "parameter" and self._dynamics is not None:
            raise InputError(f"{kind} {name!r}", "declare every state and control before the dynamics")
        self._variables.append(_Variable(name, symbol, kind, discrete, per_interval))
        self._bounds[name] = (np.full(n, -np.inf), np.full(n, np.inf))
        return symbol

    @_declaration
    def state(self, name: str, n: int = 1) -> ca.SX:
        """Declare a differential (or discrete-time) state of ``n`` entries; returns its SX symbol."""
        return self._declare(name, n, "state")

    @_declaration
    def control(self, name: str, n: int = 1, discrete: bool = False) -> ca.SX:
        """Declare a piecewise-constant control; ``discrete=True`` makes it integer-valued (bonmin)."""
        return self._declare(name, n, "control", bool(discrete))

    @_declaration
    def parameter(self, name: str, n: int = 1, grid: str = "global") -> ca.SX:
        """Declare a parameter whose value is given to :meth:`solve` (``params={name: value}``).

        ``grid="global"``: one value (n,) for the whole horizon. ``grid="control"``:
        one value per control interval, (N, n) at solve time (or (n,) for all
        intervals); node ``k < N`` sees row ``k``, the final node ``N`` holds
        row ``N-1`` (a reference trajectory, a mode sequence, time-varying weights).
        """
        if grid not in ("global", "control"):
            raise InputError(f"parameter {name!r} grid", f"expected 'global' or 'control', got {grid!r}")
        return self._declare(name, n, "parameter", per_interval=grid == "control")

    def _of(self, kind):
        return [v for v in self._variables if v.kind == kind]

    def _stack(self, kind) -> ca.SX:
        variables = self._of(kind)
        return ca.vertcat(*[v.symbol for v in variables]) if variables else ca.SX(0, 1)

    @property
    def x(self) -> ca.SX:
        """All states stacked in declaration order, shape (nx, 1)."""
        return self._stack("state")

    @property
    def u(self) -> ca.SX:
        """All controls stacked, shape (nu, 1)."""
        return self._stack("control")

    @property
    def p(self) -> ca.SX:
        """All parameters stacked, shape (np, 1)."""
        return self._stack("parameter")

    @property
    def nx(self) -> int:
        return sum(v.symbol.numel() for v in self._of("state"))

    @property
    def nu(self) -> int:
        return sum(v.symbol.numel() for v in self._of("control"))

    def _expression(self, fieldname: str, expr, allow=("state", "control", "parameter", "t", "T")) -> ca.SX:
        """Check that ``expr`` is an SX expression in the declared symbols of the kinds in ``allow``."""
        if isinstance(expr, ca.MX):
            raise InputError(fieldname, "expected an SX expression of the OCP's symbols, got MX")
        try:
            expr = ca.SX(expr)
        except (NotImplementedError, TypeError, RuntimeError):
            raise InputError(fieldname, f"expected a CasADi SX expression, got {type(expr).__name__}") from None
        groups = {"state": self.x, "control": self.u, "parameter": self.p, "t": self.t, "T": self._T_symbol}
        try:  # identity, not names: a foreign symbol called "x_0" is still foreign
            ca.Function("declared", list(groups.values()), [expr])
        except RuntimeError:
            declared = [s for g in groups.values() for s in ca.symvar(g)]
            foreign = [s.name() for s in ca.symvar(expr) if not any(ca.is_equal(s, d) for d in declared)]
            raise InputError(fieldname, f"uses symbol(s) not declared on this OCP: {', '.join(foreign)}") from None
        for kind, symbol in groups.items():
            if kind not in allow and symbol.numel() and ca.depends_on(expr, symbol):
                raise InputError(fieldname, f"may not depend on {_WORDS[kind]}")
        if self._free_time is None and ca.depends_on(expr, self._T_symbol):
            raise InputError(fieldname, "uses the horizon symbol of a fixed-time OCP")
        if expr.is_constant() and np.any(np.isnan(ca.evalf(expr).full())):
            raise InputError(fieldname, "contains NaN")
        return expr

    @_declaration
    def set_ode(self, rhs, integrator: str = "rk4", substeps: int = 1) -> None:
        """Continuous dynamics ``xdot = rhs(x, u, p, t)``, discretised by ``integrator`` per interval.

        Parameters
        ----------
        rhs : SX, shape (nx, 1)
            Time derivative of the stacked states.
        integrator : {"rk4", "cvodes"}
            Explicit RK4 with ``substeps`` steps per interval, or CVODES
            (variable step BDF, sensitivities by CasADi).
        substeps : int
            RK4 steps per control interval (ignored by CVODES).
        """
        if self.nx == 0:
            raise InputError("ode", "declare the states first")
        rhs = self._expression("ode", rhs, ("state", "control", "parameter", "t", "T"))
        if rhs.shape != (self.nx, 1):
            raise InputError("ode", f"expected {self.nx}x1 (one derivative per state), got {rhs.shape[0]}x{rhs.shape[1]}")
        if integrator not in INTEGRATORS:
            raise InputError("integrator", f"expected one of {', '.join(INTEGRATORS)}, got {integrator!r}")
        self._dynamics = ("ode", rhs, integrator, positive_int("substeps", substeps))

    @_declaration
    def set_discrete(self, x_next) -> None:
        """Discrete-time dynamics ``x_{k+1} = x_next(x_k, u_k, p, t_k)``; stage costs are then summed."""
        if self.nx == 0:
            raise InputError("discrete dynamics", "declare the states first")
        x_next = self._expression("discrete dynamics", x_next)
        if x_next.shape != (self.nx, 1):
            raise InputError("discrete dynamics", f"expected {self.nx}x1, got {x_next.shape[0]}x{x_next.shape[1]}")
        self._dynamics = ("discrete", x_next)

    @_declaration
    def add_stage_cost(self, expr) -> None:
        """Add a Lagrange term ``integral L(x, u, p, t) dt`` (a sum over ``k`` for discrete dynamics)."""
        expr = self._scalar("stage cost", expr)
        self._stage_cost = self._stage_cost + expr

    @_declaration
    def add_terminal_cost(self, expr) -> None:
        """Add a Mayer term ``M(x(t0 + T), p, T)``."""
        expr = self._scalar("terminal cost", expr, ("state", "parameter", "T"))
        self._terminal_cost = self._terminal_cost + expr

    @_declaration
    def minimize_time(self, weight: float = 1.0) -> None:
        """Add ``weight * T`` to the objective (minimum-time problems; needs a :class:`FreeTime` horizon)."""
        if self._free_time is None:
            raise InputError("T", "minimize_time needs a free horizon: OCP(N, T=FreeTime(...))")
        if not np.isfinite(weight) or weight <= 0:
            raise InputError("weight", f"expected a positive number, got {weight!r}")
        self._time_weight += float(weight)

    def _scalar(self, fieldname, expr, allow=("state", "control", "parameter", "t", "T")):
        expr = self._expression(fieldname, expr, allow)
        if expr.shape != (1, 1):
            raise InputError(fieldname, f"expected a scalar, got shape {expr.shape[0]}x{expr.shape[1]}")
        return expr

    @staticmethod
    def bounded(lb, expr, ub) -> Bounded:
        """The constraint ``lb <= expr <= ub`` (Python cannot chain comparisons of symbols)."""
        return Bounded(lb, expr, ub)

    @_declaration
    def subject_to(self, constraint) -> None:
        """Path constraint at every node (see the module conventions)."""
        self._add_constraint("path constraint", constraint, self._path,
                             ("state", "control", "parameter", "t", "T"))

    @_declaration
    def subject_to_initial(self, constraint) -> None:
        """Boundary constraint at ``t0`` (on ``x_0``, ``u_0``, parameters)."""
        self._add_constraint("initial constraint", constraint, self._initial,
                             ("state", "control", "parameter", "t", "T"))

    @_declaration
    def subject_to_final(self, constraint) -> None:
        """Boundary constraint at ``t0 + T`` (on ``x_N``, parameters, ``T``)."""
        self._add_constraint("final constraint", constraint, self._final, ("state", "parameter", "t", "T"))

    def _add_constraint(self, fieldname, constraint, target: _Constraints, allow):
        rows = list(self._parse_constraint(fieldname, constraint))
        for g, lb, ub in rows:
            self._expression(fieldname, g, allow)
        for g, lb, ub in rows:
            target.add(g, lb, ub)

    def _parse_constraint(self, fieldname, constraint):
        """Yield scalar rows ``(g, lb, ub)`` of a constraint expression."""
        if isinstance(constraint, Bounded):
            expr = self._expression(fieldname, constraint.expr)
            if any(expr[i].is_op(op) for i in range(expr.numel()) for op in (ca.OP_EQ, ca.OP_LE, ca.OP_LT)):
                raise InputError(fieldname, "ocp.bounded(lb, g, ub) takes an expression g, not a comparison")
            n = expr.numel()
            lb = _numeric_bound(f"{fieldname} lb", constraint.lb, n)
            ub = _numeric_bound(f"{fieldname} ub", constraint.ub, n)
            if np.any(lb > ub):
                raise InputError(fieldname, f"lower bound exceeds upper bound: {lb} > {ub}")
            for i in range(n):
                yield expr[i], lb[i], ub[i]
            return
        if isinstance(constraint, (bool, np.bool_)):
            raise InputError(fieldname, "got a Python bool: compare CasADi symbols, or use ocp.bounded(lb, g, ub)")
        expr = self._expression(fieldname, constraint)
        for i in range(expr.numel()):
            e = expr[i]
            if e.is_constant():
                raise InputError(fieldname, "the constraint contains no decision variable")
            if e.op() == ca.OP_EQ:
                left, right, kind = e.dep(0), e.dep(1), "=="
            elif e.op() in (ca.OP_LE, ca.OP_LT):
                left, right, kind = e.dep(0), e.dep(1), "<="
            else:
                raise InputError(fieldname, f"expected a comparison (==, <=, >=) or ocp.bounded(...), got {e}")
            if right.is_constant() and not left.is_constant():
                value = float(ca.evalf(right))
                yield (left, value, value) if kind == "==" else (left, -np.inf, value)
            elif left.is_constant() and not right.is_constant():
                value = float(ca.evalf(left))
                yield (right, value, value) if kind == "==" else (right, value, np.inf)
            else:
                yield (left - right, 0.0, 0.0) if kind == "==" else (left - right, -np.inf, 0.0)

    @_declaration
    def set_bounds(self, var, lb, ub) -> None:
        """Box bounds ``lb <= var <= ub`` on a declared state or control (or entries of one), at every node.

        ``lb``/``ub`` are scalars or arrays of the size of ``var``; use
        ``-inf``/``inf`` for a one-sided bound.
        """
        if not isinstance(var, ca.SX) or not all(var[i].is_symbolic() for i in range(var.numel())):
            raise InputError("bounds", "expected a declared state or control (or entries of one)")
        n = var.numel()
        lb = _numeric_bound("bounds lb", lb, n)
        ub = _numeric_bound("bounds ub", ub, n)
        if np.any(lb > ub):
            raise InputError("bounds", f"lower bound exceeds upper bound: {lb} > {ub}")
        entries = [self._locate(var[i]) for i in range(n)]
        for owner, _ in entries:
            if owner.kind == "parameter":
                raise InputError("bounds", f"{owner.name!r} is a parameter; bound states and controls")
        for (owner, index), lo, hi in zip(entries, lb, ub):
            self._bounds[owner.name][0][index] = lo
            self._bounds[owner.name][1][index] = hi

    def _locate(self, element: ca.SX):
        for v in self._variables:
            for i in range(v.symbol.numel()):
                if ca.is_equal(v.symbol[i], element):
                    return v, i
        raise InputError("bounds", f"{element.name()!r} is not a declared state or control of this OCP")

    def _stacked_bounds(self, kind):
        variables = self._of(kind)
        if not variables:
            return np.zeros(0), np.zeros(0)
        lb = np.concatenate([self._bounds[v.name][0] for v in variables])
        ub = np.concatenate([self._bounds[v.name][1] for v in variables])
        return lb, ub

    # ------------------------------------------------------------------ node functions
    def _functions(self) -> dict:
        """Node functions of ``(x, u, p, t, T)``, built once per declaration."""
        if self._dynamics is None:
            raise InputError("dynamics", "call set_ode(...) or set_discrete(...) before solving")
        if self._node_functions is None:
            self._node_functions = self._build_functions()
        return self._node_functions

    def _build_functions(self) -> dict:
        x, u, p, t, T = self.x, self.u, self.p, self.t, self._T_symbol
        args, names = [x, u, p, t, T], ["x", "u", "p", "t", "T"]
        functions = {}
        if self._dynamics[0] == "ode":
            _, rhs, integrator, substeps = self._dynamics
            ode = ca.Function("ode", args, [rhs, self._stage_cost], names, ["xdot", "L"])
            functions["step"] = _step_function(ode, self.nx, self.nu, self.p.numel(), integrator, substeps)
        else:
            discrete = ca.Function("discrete", args, [self._dynamics[1], self._stage_cost], names,
                                   ["x_next", "L"])
            x0, h = ca.SX.sym("x0", self.nx), ca.SX.sym("h")
            x_next, cost = discrete(x0, u, p, t, T)
            functions["step"] = ca.Function("step", [x0, u, p, t, h, T], [x_next, cost],
                                            ["x0", "u", "p", "t0", "h", "T"], ["xf", "qf"])
        g, lbg, ubg = self._path.stacked()
        uses_u = [bool(ca.depends_on(g[i], u)) if u.numel() else False for i in range(g.numel())]
        uses_u = np.array(uses_u, dtype=bool)
        g_u = ca.vertcat(*[g[i] for i in np.flatnonzero(uses_u)]) if uses_u.any() else ca.SX(0, 1)
        g_x = ca.vertcat(*[g[i] for i in np.flatnonzero(~uses_u)]) if (~uses_u).any() else ca.SX(0, 1)
        functions["path_u"] = (ca.Function("path_u", args, [g_u], names, ["g"]), lbg[uses_u], ubg[uses_u])
        functions["path_x"] = (ca.Function("path_x", args, [g_x], names, ["g"]), lbg[~uses_u], ubg[~uses_u])
        for key, group in (("initial", self._initial), ("final", self._final)):
            gb, lb, ub = group.stacked()
            functions[key] = (ca.Function(key, args, [gb], names, ["g"]), lb, ub)
        functions["terminal"] = ca.Function("terminal", args, [self._terminal_cost], names, ["M"])
        return functions

    @property
    def continuous(self) -> bool:
        """True for an ODE (``set_ode``), False for discrete-time dynamics (``set_discrete``)."""
        self._functions()
        return self._dynamics[0] == "ode"

    def integrate(self, x, u, p, t: float, h: float, T: float) -> np.ndarray:
        """The state ``h`` seconds after ``x`` at time ``t`` under the constant control ``u``.

        Uses the transcription's own integrator (one interval's RK4 substeps or
        CVODES, stretched to ``h``); for discrete dynamics one step. ``p`` holds
        the parameters seen at the node (:meth:`node_parameters`), ``T`` the horizon (s).
        Returns shape (nx,).
        """
        return np.asarray(self._functions()["step"](x, u, p, t, h, T)[0]).ravel()

    def node_function(self, fieldname: str, expr) -> tuple[ca.Function, bool]:
        """``(f(x, u, p, t, T), uses_control)`` of an expression of the OCP's symbols, checked as ``fieldname``."""
        expr = self._expression(fieldname, expr)
        f = ca.Function("value", [self.x, self.u, self.p, self.t, self._T_symbol], [ca.vec(expr)])
        return f, bool(self.nu and ca.depends_on(expr, self.u))

    # ------------------------------------------------------------------ transcription
    def transcribe(self, time_state: bool = False, mapped: bool = False) -> NLP:
        """The multiple-shooting NLP (built once per form and cached until a declaration changes).

        Parameters
        ----------
        time_state : bool
            Carry a free horizon as a constant state ``T_k`` (``T_{k+1} = T_k``),
            the fixed-horizon stage form that fatrop accepts: time is scaled to
            ``tau = (t - t0) / T`` in [0, 1], so ``dx/dtau = T f``. Ignored for a fixed horizon.
        mapped : bool
            Build an MX graph in which every node function is mapped over the
            horizon (one stage function and its derivatives: compact generated code).
        """
        time_state = bool(time_state) and self.free_time
        key = (time_state, bool(mapped))
        if key not in self._transcriptions:
            start = time.perf_counter()
            nlp = self._transcribe(time_state, bool(mapped))
            self._transcriptions[key] = (nlp, time.perf_counter() - start)
        return self._transcriptions[key][0]

    def _transcribe(self, time_state: bool, mapped: bool) -> NLP:
        layout = self._layout(time_state)
        w, P, f, g = (self._mapped_graph if mapped else self._node_graph)(time_state)
        return NLP(w=w, p=P, f=f, g=g, **layout, nx=self.nx, nu=self.nu, N=self.N, free_time=self.free_time,
                   time_state=time_state)

    def _layout(self, time_state: bool) -> dict:
        """Bounds, integrality and the stage-wise row groups of the NLP (see :mod:`sensorplan.ocp.nlp`)."""
        functions = self._functions()
        N, ns = self.N, self.nx + int(time_state)
        x_lb, x_ub = self._stacked_bounds("state")
        u_lb, u_ub = self._stacked_bounds("control")
        if time_state:
            x_lb, x_ub = np.append(x_lb, self._free_time.lb), np.append(x_ub, self._free_time.ub)
        lbw, ubw = [x_lb, u_lb] * N + [x_lb], [x_ub, u_ub] * N + [x_ub]
        u_discrete = [d for v in self._of("control") for d in [v.discrete] * v.symbol.numel()]
        discrete = ([False] * ns + u_discrete) * N + [False] * ns
        if self.free_time and not time_state:
            lbw.append([self._free_time.lb])
            ubw.append([self._free_time.ub])
            discrete.append(False)
        gap = (np.zeros(ns), np.zeros(ns))
        lbg, ubg, rows, start = [], [], [], 0
        for k in range(N + 1):
            node = {}
            for group, nodes in NODE_GROUPS:
                if k in nodes(N):
                    lb, ub = gap if group == "gap" else functions[group][1:]
                    if len(lb):
                        node[group] = (start, start + len(lb))
                        start += len(lb)
                        lbg.append(lb)
                        ubg.append(ub)
            rows.append(node)
        lbg = np.concatenate(lbg) if lbg else np.zeros(0)
        ubg = np.concatenate(ubg) if ubg else np.zeros(0)
        return {"lbw": np.concatenate([np.asarray(b, dtype=float) for b in lbw]),
                "ubw": np.concatenate([np.asarray(b, dtype=float) for b in ubw]),
                "lbg": lbg, "ubg": ubg, "discrete": discrete, "equality": [bool(e) for e in lbg == ubg],
                "rows": rows,
                "stage_ng": [sum(b - a for group, (a, b) in node.items() if group != "gap") for node in rows]}

    def _node_graph(self, time_state: bool):
        """``(w, P, f, g)`` with every node function called once per node (SX; MX around CVODES)."""
        functions = self._functions()
        cvodes = self._dynamics[0] == "ode" and self._dynamics[2] == "cvodes"
        symbolic = ca.MX if cvodes else ca.SX
        N, nx, nu = self.N, self.nx, self.nu
        ns = nx + int(time_state)
        S = [symbolic.sym(f"X_{k}", ns) for k in range(N + 1)]
        U = [symbolic.sym(f"U_{k}", nu) for k in range(N)]
        P = symbolic.sym("P", self._n_parameters())
        P_node = [self.node_parameters(P, k) for k in range(N + 1)]
        X = [s[:nx] for s in S] if time_state else S
        if time_state:
            T_node = [s[nx] for s in S]
        else:
            T_node = [symbolic.sym("T") if self.free_time else self._T_value] * (N + 1)
        t_node = [self.t0 + k * T_node[k] / N for k in range(N + 1)]
        u_none = symbolic(nu, 1)
        U_node = U + [u_none]
        g = []
        cost = functions["terminal"](X[N], u_none, P_node[N], t_node[N], T_node[N])
        for k in range(N + 1):
            args = (X[k], U_node[k], P_node[k], t_node[k], T_node[k])
            for group, nodes in NODE_GROUPS:
                if k not in nodes(N):
                    continue
                if group == "gap":  # fatrop wants the gap as s_{k+1} - F(s_k, u_k)
                    x_end, q = functions["step"](X[k], U[k], P_node[k], t_node[k], T_node[k] / N, T_node[k])
                    cost = cost + q
                    g.append(S[k + 1] - (ca.vertcat(x_end, T_node[k]) if time_state else x_end))
                else:
                    g.append(functions[group][0](*args))
        w = [e for k in range(N) for e in (S[k], U[k])] + [S[N]]
        if self.free_time:
            cost = cost + self._time_weight * T_node[0]
            if not time_state:
                w.append(T_node[0])
        return ca.vertcat(*w), P, cost, ca.vertcat(*g)

    def _mapped_graph(self, time_state: bool):
        """``(w, P, f, g)`` as an MX graph of a constant number of nodes: each node function mapped over the
        horizon on matrices of the nodes' values (compact generated code)."""
        functions = self._functions()
        N, nx, nu = self.N, self.nx, self.nu
        ns = nx + int(time_state)
        w = ca.MX.sym("w", N * (ns + nu) + ns + int(self.free_time and not time_state))
        stages = ca.reshape(w[:N * (ns + nu)], ns + nu, N)
        S = ca.horzcat(stages[:ns, :], w[N * (ns + nu):N * (ns + nu) + ns])  # (ns, N+1)
        U, X = stages[ns:, :], S[:nx, :]
        P = ca.MX.sym("P", self._n_parameters())
        P_nodes = self._parameter_matrix(P)  # (np, N+1)
        if time_state:
            T_nodes = S[nx, :]
        else:
            T_nodes = ca.repmat(w[-1] if self.free_time else ca.MX(self._T_value), 1, N + 1)
        t_nodes = self.t0 + ca.DM(np.arange(N + 1)).T * T_nodes / N
        U_nodes = ca.horzcat(U, ca.MX(nu, 1))
        first = slice(0, N)
        x_end, q = functions["step"].map(N)(X[:, first], U, P_nodes[:, first], t_nodes[:, first],
                                            T_nodes[:, first] / N, T_nodes[:, first])
        gaps = S[:, 1:] - (ca.vertcat(x_end, T_nodes[:, first]) if time_state else x_end)
        path_x = functions["path_x"][0].map(N + 1)(X, U_nodes, P_nodes, t_nodes, T_nodes)
        path_u = functions["path_u"][0].map(N)(X[:, first], U, P_nodes[:, first], t_nodes[:, first],
                                               T_nodes[:, first])
        node = {k: (X[:, k], U_nodes[:, k], P_nodes[:, k], t_nodes[:, k], T_nodes[:, k]) for k in (0, N)}
        initial = functions["initial"][0](*node[0])
        final = functions["final"][0](*node[N])
        middle = ca.vec(ca.vertcat(gaps[:, 1:N], path_x[:, 1:N], path_u[:, 1:N]))
        g = ca.vertcat(gaps[:, 0], initial, path_x[:, 0], path_u[:, 0], middle, path_x[:, N], final)
        cost = ca.sum2(q) + functions["terminal"](*node[N])
        if self.free_time:
            cost = cost + self._time_weight * T_nodes[0, 0]
        return w, P, cost, g

    def _parameter_matrix(self, P) -> ca.MX:
        """The parameters seen at every node as columns (np, N+1) of the NLP vector ``P`` (see :meth:`node_parameters`)."""
        variables = self._of("parameter")
        n_global = sum(v.symbol.numel() for v in variables if not v.per_interval)
        n_stage = sum(v.symbol.numel() for v in variables if v.per_interval)
        if not variables:
            return ca.MX(0, self.N + 1)
        stage = ca.reshape(P[n_global:], n_stage, self.N)
        nodes = ca.vertcat(ca.repmat(P[:n_global], 1, self.N + 1), ca.horzcat(stage, stage[:, -1]))
        order, g, st = [], 0, n_global
        for v in variables:
            n = v.symbol.numel()
            if v.per_interval:
                order += range(st, st + n)
                st += n
            else:
                order += range(g, g + n)
                g += n
        return nodes[order, :]

    # ------------------------------------------------------------------ solving
    def choose_solver(self, solver: str = "auto", options: dict | None = None) -> str:
        """The nlpsol plugin for ``solver``.

        ``"auto"``: the plugin that ``options`` address (``"ipopt.tol"`` ->
        IPOPT), else bonmin for discrete controls, IPOPT for CVODES dynamics,
        and fatrop otherwise (the multiple-shooting NLP has its stage structure).
        """
        if solver not in SOLVERS + ("auto",):
            raise InputError("solver", f"expected 'auto' or one of {', '.join(SOLVERS)}, got {solver!r}")
        if solver != "auto":
            return solver
        self._functions()
        addressed = {key.split(".", 1)[0] for key in (options or {}) if isinstance(key, str) and "." in key}
        if len(addressed & set(SOLVERS)) == 1:
            return (addressed & set(SOLVERS)).pop()
        if any(v.discrete for v in self._of("control")):
            return "bonmin"
        if self._dynamics[0] == "ode" and self._dynamics[2] == "cvodes":
            return "ipopt"
        return AUTO_STRUCTURED

    def solver(self, solver: str = "auto", options: dict | None = None, compiled: bool | None = None) -> ca.Function:
        """The :func:`casadi.nlpsol` of the transcription (built once per solver, options and ``compiled``)."""
        return self._solver(solver, options, compiled, verbose=False)[0]

    def _solver(self, solver, options, compiled, verbose):
        """``(nlpsol, nlp, setup timings, compiled)``, cached per solver, options, compiled and verbose."""
        if options is not None and not isinstance(options, dict):
            raise InputError("options", f"expected a dict of nlpsol options, got {type(options).__name__}")
        solver = self.choose_solver(solver, options)
        compiled = compiled_by_default() if compiled is None else bool(compiled)
        key = (solver, repr(sorted((options or {}).items())), compiled, bool(verbose))
        if key in self._solvers:
            return self._solvers[key]
        self._functions()  # the dynamics must be declared
        cvodes = self._dynamics[0] == "ode" and self._dynamics[2] == "cvodes"
        mapped = compiled and not cvodes and solver in COMPILABLE
        nlp = self.transcribe(time_state=solver == "fatrop", mapped=mapped)
        if any(nlp.discrete) and solver != "bonmin":
            raise InputError("solver", f"discrete controls need a mixed-integer solver (bonmin), got {solver!r}")
        opts = {} if verbose else _silent_options(solver)
        opts.update(_structure_options(solver, nlp))
        opts.update(options or {})
        start = time.perf_counter()
        try:
            built = compiled_nlpsol(f"ocp_{solver}", solver, _problem(nlp), opts) if mapped else None
            if built is None:
                if mapped:  # no compiler: the SX form is the faster one in the virtual machine
                    mapped = False
                    nlp = self.transcribe(time_state=solver == "fatrop")
                    start = time.perf_counter()
                function, compile_s = ca.nlpsol(f"ocp_{solver}", solver, _problem(nlp), opts), 0.0
            else:
                function, compile_s = built
        except RuntimeError as exc:  # CasADi/plugin rejects an option: bad input, not a solver failure
            reason = str(exc).strip().splitlines()[-1].split(": ", 1)[-1]
            raise InputError("options", f"{solver} rejects the options: {reason}") from None
        transcribe_s = self._transcriptions[(nlp.time_state, mapped)][1]
        nlpsol_s = time.perf_counter() - start - compile_s
        setup = {"transcribe_s": transcribe_s, "compile_s": compile_s, "nlpsol_s": nlpsol_s,
                 "build_s": transcribe_s + compile_s + nlpsol_s}
        self._solvers[key] = (function, nlp, setup, mapped)
        return self._solvers[key]

    def solve(self, params: dict | None = None, guess=None, solver: str = "auto", options: dict | None = None,
              strict: bool = True, verbose: bool = False, warm: Solution | None = None,
              compiled: bool | None = None) -> Solution:
        """Solve the OCP.

        Parameters
        ----------
        params : dict
            ``{parameter name: value}`` for every declared parameter.
        guess : dict | Solution | None
            Initial guess: ``{name: value}`` with, per state, a constant (n,)
            or a trajectory (N+1, n); per control a constant (n,) or (N, n);
            ``"T"`` for a free horizon. A :class:`Solution` starts from its
            iterate and multipliers. Unset entries start at 0 (or at the bound
            nearest 0), ``T`` at ``FreeTime.guess``.
        solver : {"auto", "ipopt", "fatrop", "sqpmethod", "bonmin"}
            ``"auto"``: see :meth:`choose_solver`. fatrop with a free horizon
            solves the time-scaled form (``transcribe(time_state=True)``).
        options : dict
            CasADi ``nlpsol`` options, merged over the silent defaults.
        strict : bool
            Raise :class:`SolverError` on failure (default) or return the
            solution with ``success False``.
        verbose : bool
            Drop the silent defaults: the solver prints its log (bonmin's
            stdout is otherwise discarded, as it ignores its log levels).
        warm : Solution | None
            Receding-horizon warm start from the solution of the previous
            horizon: primal values and multipliers shifted one interval
            (node ``k`` starts at the previous node ``k + 1``, the last one
            repeated), with IPOPT's warm-start options (:data:`WARM_OPTIONS`,
            overridable through ``options``). Excludes ``guess``.
        compiled : bool | None
            Evaluate the NLP's functions from generated, compiled C code (cached
            on disk, see :mod:`sensorplan.ocp.codegen`); None: :func:`~sensorplan.ocp.codegen.compiled_by_default`
            (yes, unless ``SENSORPLAN_COMPILE=0``; never for CVODES dynamics or bonmin).
        """
        if warm is not None:
            if guess is not None:
                raise InputError("warm", "give either guess= or warm=, not both")
            if not isinstance(warm, Solution) or warm.x.shape != (self.N + 1, self.nx):
                raise InputError("warm", "expected a Solution of this OCP (same N and states)")
            if self.choose_solver(solver, options) == "ipopt":
                options = {**WARM_OPTIONS, **(options or {})}
        function, nlp, setup, compiled = self._solver(solver, options, compiled, verbose)
        solver = self.choose_solver(solver, options)
        p = self._parameter_vector(params or {})
        if warm is not None:
            w0, multipliers = self._shifted(warm, nlp)
        else:
            w0, multipliers = self._initial_guess(guess, nlp), _multipliers(guess, nlp)
        silence = native_stdout_silenced() if solver == "bonmin" and not verbose else contextlib.nullcontext()
        start = time.perf_counter()
        with silence, native_solve(solver):
            result = function(x0=w0, p=p, lbx=nlp.lbw, ubx=nlp.ubw, lbg=nlp.lbg, ubg=nlp.ubg, **multipliers)
        solve_s = time.perf_counter() - start
        stats = function.stats()
        status = stats.get("return_status")
        if not isinstance(status, str):  # fatrop, bonmin report numbers: use CasADi's unified status
            status = str(stats.get("unified_return_status", status))
        raise_if_interrupted(solver, status)
        success = bool(stats.get("success", False))
        timings = {"declare_s": self._declare_s, **setup, "solve_s": solve_s,
                   "solver_wall_s": float(stats.get("t_wall_total", np.nan)),
                   "function_s": sum(v for k, v in stats.items() if k.startswith("t_wall_nlp_"))}
        x, u, T = nlp.unpack(result["x"])
        sol = Solution(t=self.t0 + (self.T if T is None else T) * np.arange(self.N + 1) / self.N, x=x, u=u,
                       T=float(self.T if T is None else T), cost=float(result["f"]), status=status,
                       success=success, iterations=int(stats.get("iter_count", -1)), timings=timings,
                       solver=solver, w=np.asarray(result["x"]).ravel(), p=p,
                       lam_x=np.asarray(result["lam_x"]).ravel(), lam_g=np.asarray(result["lam_g"]).ravel(),
                       problem=self, time_state=nlp.time_state, compiled=compiled)
        if strict and not success:
            raise SolverError(solver, status, f"OCP with N={self.N} did not converge")
        return sol

    def _shifted(self, warm: Solution, nlp: NLP) -> tuple[np.ndarray, dict]:
        """Primal start and multipliers of ``warm`` shifted one interval (multipliers when the layout matches)."""
        w0 = nlp.shift_primal(nlp.pack(warm.x, warm.u, warm.T if self.free_time else None))
        same_layout = warm.time_state == nlp.time_state and warm.lam_g is not None \
            and warm.lam_g.shape == nlp.lbg.shape and warm.lam_x.shape == nlp.lbw.shape
        if not same_layout:
            return w0, {}
        return w0, {"lam_x0": nlp.shift_bound_multipliers(warm.lam_x),
                    "lam_g0": nlp.shift_constraint_multipliers(warm.lam_g)}

    def _n_parameters(self) -> int:
        """Length of the NLP parameter vector: global values, then N rows of per-interval values."""
        sizes = [(v.symbol.numel(), v.per_interval) for v in self._of("parameter")]
        return sum(n * (self.N if per_interval else 1) for n, per_interval in sizes)

    def node_parameters(self, P, k: int):
        """The parameters seen at node ``k`` (in the order of :attr:`p`), sliced from the NLP vector ``P``
        (global values, then one row of per-interval values per interval; node ``N`` sees row ``N-1``)."""
        variables = self._of("parameter")
        n_global = sum(v.symbol.numel() for v in variables if not v.per_interval)
        n_stage = sum(v.symbol.numel() for v in variables if v.per_interval)
        row = n_global + min(k, self.N - 1) * n_stage
        pieces, g, st = [], 0, 0
        for v in variables:
            n = v.symbol.numel()
            if v.per_interval:
                pieces.append(P[row + st:row + st + n])
                st += n
            else:
                pieces.append(P[g:g + n])
                g += n
        if not pieces:
            return P[0:0]
        return ca.vertcat(*pieces) if not isinstance(P, np.ndarray) else np.concatenate(pieces)

    def _parameter_vector(self, params: dict) -> np.ndarray:
        if not isinstance(params, dict):
            raise InputError("params", f"expected a dict {{name: value}}, got {type(params).__name__}")
        declared = {v.name: v for v in self._of("parameter")}
        unknown = set(params) - set(declared)
        if unknown:
            raise InputError("params", f"unknown parameter(s) {sorted(unknown)}; declared: {sorted(declared)}")
        global_values, stage_values = [], []
        for name, v in declared.items():
            if name not in params:
                raise InputError(f"params[{name!r}]", "no value given")
            n = v.symbol.numel()
            if v.per_interval:
                stage_values.append(_trajectory(f"params[{name!r}]", params[name], self.N, n))
            else:
                global_values.append(_numeric_vector(f"params[{name!r}]", params[name], n))
        parts = global_values + ([np.hstack(stage_values).ravel()] if stage_values else [])
        return np.concatenate(parts) if parts else np.zeros(0)

    def _initial_guess(self, guess, nlp: NLP) -> np.ndarray:
        if isinstance(guess, Solution):
            if guess.x.shape != (self.N + 1, self.nx) or guess.u.shape != (self.N, self.nu):
                raise InputError("guess", "the solution comes from a different OCP")
            return nlp.pack(guess.x, guess.u, guess.T if self.free_time else None)
        guess = dict(guess or {})
        N, nx, nu = self.N, self.nx, self.nu
        X = np.zeros((N + 1, nx))
        U = np.zeros((N, nu))
        for kind, grid in (("state", X), ("control", U)):
            offset = 0
            for v in self._of(kind):
                n = v.symbol.numel()
                lb, ub = self._bounds[v.name]
                grid[:, offset:offset + n] = np.clip(0.0, lb, ub)
                if v.name in guess:
                    grid[:, offset:offset + n] = _trajectory(f"guess[{v.name!r}]", guess.pop(v.name), grid.shape[0], n)
                offset += n
        T = None
        if self.free_time:
            T = _numeric_vector("guess['T']", guess.pop("T", self._free_time.guess), 1)[0]
        if guess:
            raise InputError("guess", f"unknown name(s) {sorted(guess)}")
        return nlp.pack(X, U, T)


def _multipliers(guess, nlp: NLP) -> dict:
    """``lam_x0, lam_g0`` from a previous solution of the same transcription (used by solvers that
    warm-start duals, e.g. IPOPT with ``ipopt.warm_start_init_point yes``)."""
    if isinstance(guess, Solution) and guess.lam_g is not None and guess.lam_g.shape == nlp.lbg.shape \
            and guess.time_state == nlp.time_state:
        return {"lam_x0": guess.lam_x, "lam_g0": guess.lam_g}
    return {}


def _problem(nlp: NLP) -> dict:
    return {"x": nlp.w, "p": nlp.p, "f": nlp.f, "g": nlp.g}


def _step_function(ode: ca.Function, nx: int, nu: int, npar: int, integrator: str, substeps: int) -> ca.Function:
    """``step(x0, u, p, t0, h, T) -> (xf, qf)``: one control interval of length ``h``."""
    if integrator == "rk4":
        x0, u, p = ca.SX.sym("x0", nx), ca.SX.sym("u", nu), ca.SX.sym("p", npar)
        t0, h, T = ca.SX.sym("t0"), ca.SX.sym("h"), ca.SX.sym("T")
        xf, qf = rk4(lambda x, t: ode(x, u, p, t, T), x0, h, substeps, t0)
        return ca.Function("step", [x0, u, p, t0, h, T], [xf, qf], ["x0", "u", "p", "t0", "h", "T"], ["xf", "qf"])
    # CVODES on the normalised time tau in [0, 1]: dx/dtau = h f(x, u, p, t0 + h tau).
    x, tau = ca.SX.sym("x", nx), ca.SX.sym("tau")
    u, p = ca.SX.sym("u", nu), ca.SX.sym("p", npar)
    t0, h, T = ca.SX.sym("t0"), ca.SX.sym("h"), ca.SX.sym("T")
    xdot, L = ode(x, u, p, t0 + h * tau, T)
    theta = ca.vertcat(u, p, t0, h, T)
    dae = {"t": tau, "x": x, "p": theta, "ode": h * xdot, "quad": h * L}
    F = ca.integrator("cvodes_step", "cvodes", dae, 0.0, 1.0, {"abstol": 1e-10, "reltol": 1e-10})
    x0m, um, pm = ca.MX.sym("x0", nx), ca.MX.sym("u", nu), ca.MX.sym("p", npar)
    t0m, hm, Tm = ca.MX.sym("t0"), ca.MX.sym("h"), ca.MX.sym("T")
    res = F(x0=x0m, p=ca.vertcat(um, pm, t0m, hm, Tm))
    return ca.Function("step", [x0m, um, pm, t0m, hm, Tm], [res["xf"], res["qf"]],
                       ["x0", "u", "p", "t0", "h", "T"], ["xf", "qf"])


def _silent_options(solver: str) -> dict:
    """The options that keep ``solver`` quiet (and record its timing breakdown)."""
    if solver == "ipopt":
        return {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, "record_time": True}
    if solver == "fatrop":
        return {"print_time": False, "fatrop.print_level": 0, "record_time": True}
    if solver == "sqpmethod":
        return {"print_time": False, "print_header": False, "print_iteration": False, "print_status": False,
                "qpsol_options": {"print_iter": False, "print_header": False, "error_on_fail": False}}
    return {"print_time": False, "bonmin.print_level": 0, "bonmin.bb_log_level": 0,
            "bonmin.nlp_log_level": 0, "bonmin.sb": "yes"}


def _structure_options(solver: str, nlp: NLP) -> dict:
    """What ``solver`` needs to know of the NLP: fatrop's stage structure, bonmin's integer variables."""
    if solver == "fatrop":
        return {"structure_detection": "manual", "N": nlp.N, "nx": [nlp.ns] * (nlp.N + 1),
                "nu": [nlp.nu] * nlp.N + [0], "ng": nlp.stage_ng, "equality": nlp.equality}
    if solver == "sqpmethod":
        return {"qpsol": "qrqp"}
    if solver == "bonmin":
        return {"discrete": nlp.discrete}
    return {}


def _numeric_bound(fieldname, value, n) -> np.ndarray:
    if isinstance(value, (ca.SX, ca.MX)):
        raise InputError(fieldname, "bounds must be numbers; move a symbolic bound into the expression")
    try:
        arr = np.asarray(value, dtype=float).ravel() if not np.isscalar(value) else np.full(n, float(value))
    except (TypeError, ValueError):
        raise InputError(fieldname, f"expected numbers, got {value!r}") from None
    if arr.size == 1:
        arr = np.full(n, arr[0])
    if arr.size != n:
        raise InputError(fieldname, f"expected {n} values, got {arr.size}")
    if np.any(np.isnan(arr)):
        raise InputError(fieldname, "contains NaN")
    return arr


def _numeric_vector(fieldname, value, n) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError(fieldname, f"expected numbers, got {value!r}") from None
    if arr.size != n:
        raise InputError(fieldname, f"expected {n} values, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise InputError(fieldname, "contains NaN or infinite values")
    return arr


def _trajectory(fieldname, value, rows, n) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(fieldname, f"expected numbers, got {value!r}") from None
    if arr.ndim <= 1 and arr.size in (1, n):
        arr = np.broadcast_to(arr.ravel(), (rows, n))
    elif arr.ndim == 1 and arr.size == rows and n == 1:
        arr = arr.reshape(rows, 1)
    if arr.shape != (rows, n):
        raise InputError(fieldname, f"expected shape ({n},) or ({rows}, {n}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(fieldname, "contains NaN or infinite values")
    return arr
