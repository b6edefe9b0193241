"""Discrete-time switched LTI dynamics and switched quadratic costs, (6.15)-(6.18).

A switched linear-quadratic (LQ) problem has modes ``i = 1..M`` (1-based, as in
the dissertation), each with its own dynamics ``x(k+1) = A_i x(k) + B_i u(k)``
(6.15) and stage cost ``x' Q_i x + u' R_i u``; the cost of a run is (6.17)

    J = x(N)' P_f x(N) + sum_{k=0}^{N-1} x(k)' Q_nu(k) x(k) + u(k)' R_nu(k) u(k).

The mode ``nu(k)`` is chosen freely at every step at no cost.

:class:`SwitchedProblem` is the general discrete-time switched optimal control
problem (6.1)-(6.2) that the switched solvers take; :class:`SwitchedLQ` and
:class:`sensorplan.models.switched_nonlinear.SwitchedSensor` are instances of it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import casadi as ca
import numpy as np
import scipy.linalg

from sensorplan.models import validation
from sensorplan.models.errors import InputError

#: Longest horizon accepted: beyond it the switched-Riccati sets and the MIQP outgrow any machine.
MAX_HORIZON = 10_000


@runtime_checkable
class SwitchedProblem(Protocol):
    """A discrete-time switched optimal control problem (6.1)-(6.2), 1-based modes.

    Per mode ``nu = 1..E``: dynamics ``x(k+1) = f_nu(x(k), u(k))`` and a Lagrangian
    ``L_nu(x, u)``; a terminal cost ``phi(x(N))``; the initial state ``x0`` (n,) and
    the horizon ``N``. ``u_max`` (m,) bounds the controls symmetrically
    (``|u_j| <= u_max_j``; None: unbounded); ``state_box`` (n,) is the typical magnitude
    of each state (None: the solver's default, e.g. ``1.2 |x0|``).

    Every method returns a new :class:`casadi.Function`: ``dynamics(mode)(x, u) -> x_next``,
    ``stage_cost(mode)(x, u) -> L``, ``terminal_cost()(x) -> phi``.
    """

    N: int
    n_modes: int
    n_states: int
    n_controls: int

    @property
    def x0(self) -> np.ndarray: ...

    @property
    def u_max(self) -> np.ndarray | None: ...

    @property
    def state_box(self) -> np.ndarray | None: ...

    def dynamics(self, mode: int) -> ca.Function: ...

    def stage_cost(self, mode: int) -> ca.Function: ...

    def terminal_cost(self) -> ca.Function: ...


@dataclass(frozen=True)
class SwitchedLQ:
    """A discrete-time switched LQ problem (6.15)-(6.17), a :class:`SwitchedProblem`.

    ``f_nu = A_nu x + B_nu u``, ``L_nu = x' Q_nu x + u' R_nu u``, ``phi = x' P_f x``; no control
    bounds (``u_max`` and ``state_box`` are None).

    Attributes
    ----------
    A, B, Q, R : tuple of ndarray
        Per-mode matrices, shapes (n, n), (n, m), (n, n) PSD and (m, m) PD.
    Pf : ndarray, shape (n, n)
        Terminal weight, symmetric PSD.
    x0 : ndarray, shape (n,)
        Initial state.
    N : int
        Horizon (number of steps).
    """

    A: tuple
    B: tuple
    Q: tuple
    R: tuple
    Pf: np.ndarray
    x0: np.ndarray
    N: int

    @classmethod
    def from_matrices(cls, A, B, Q, R, Pf, x0, N) -> "SwitchedLQ":
        """Validate and build; every error names the field (``A[2]``, ``x0``...)."""
        if not isinstance(A, (list, tuple)) or len(A) == 0:
            raise InputError("A", "expected a non-empty list with one matrix per mode")
        n_modes = len(A)
        for name, value in (("B", B), ("Q", Q), ("R", R)):
            if not isinstance(value, (list, tuple)) or len(value) != n_modes:
                raise InputError(name, f"expected a list of {n_modes} matrices (one per mode)")
        A_ = tuple(validation.square_matrix(f"A[{i + 1}]", a) for i, a in enumerate(A))
        n = A_[0].shape[0]
        for i, a in enumerate(A_):
            if a.shape != (n, n):
                raise InputError(f"A[{i + 1}]", f"expected shape {n}x{n}, got {a.shape}")
        B_ = []
        for i, b in enumerate(B):
            arr = validation.as_array(f"B[{i + 1}]", b)
            if arr.ndim == 1 and arr.shape[0] == n:
                arr = arr.reshape(n, 1)
            if arr.ndim != 2 or arr.shape[0] != n:
                raise InputError(f"B[{i + 1}]", f"expected {n} rows, got shape {arr.shape}")
            B_.append(arr)
        m = B_[0].shape[1]
        for i, b in enumerate(B_):
            if b.shape != (n, m):
                raise InputError(f"B[{i + 1}]", f"expected shape {n}x{m}, got {b.shape}")
        Q_ = tuple(validation.symmetric_psd(f"Q[{i + 1}]", q, n) for i, q in enumerate(Q))
        R_ = tuple(validation.symmetric_psd(f"R[{i + 1}]", r, m, definite=True) for i, r in enumerate(R))
        Pf_ = validation.symmetric_psd("Pf", Pf, n)
        x0_ = validation.as_array("x0", x0, shape=(n,))
        N_ = validation.positive_int("N", N, maximum=MAX_HORIZON)
        return cls(A_, tuple(B_), Q_, R_, Pf_, x0_, N_)

    @classmethod
    def from_state_space(cls, systems, Q, R, Pf, x0, N) -> "SwitchedLQ":
        """Build from discrete-time python-control ``StateSpace`` objects, one per mode."""
        for i, sys in enumerate(systems):
            if not sys.isdtime():
                raise InputError(f"systems[{i + 1}]", "expected a discrete-time StateSpace")
        return cls.from_matrices([s.A for s in systems], [s.B for s in systems], Q, R, Pf, x0, N)

    @classmethod
    def from_dict(cls, data: dict) -> "SwitchedLQ":
        """Build from a parsed ``--problem`` file (keys A, B, Q, R, Pf, x0, N)."""
        missing = [k for k in ("A", "B", "Q", "R", "Pf", "x0", "N") if k not in data]
        if missing:
            raise InputError(missing[0], "missing key in problem file")
        unknown = sorted(set(data) - {"A", "B", "Q", "R", "Pf", "x0", "N"})
        if unknown:
            raise InputError(unknown[0], "unknown key in problem file")
        return cls.from_matrices(data["A"], data["B"], data["Q"], data["R"], data["Pf"],
                                 data["x0"], data["N"])

    @property
    def n_modes(self) -> int:
        return len(self.A)

    @property
    def n_states(self) -> int:
        return self.A[0].shape[0]

    @property
    def n_controls(self) -> int:
        return self.B[0].shape[1]

    u_max = None
    state_box = None

    def _symbols(self):
        return ca.SX.sym("x", self.n_states), ca.SX.sym("u", self.n_controls)

    def dynamics(self, mode: int) -> ca.Function:
        """``f_mode(x, u) = A_mode x + B_mode u`` (6.15), 1-based mode."""
        x, u = self._symbols()
        A, B = ca.DM(self.A[mode - 1]), ca.DM(self.B[mode - 1])
        return ca.Function(f"f_{mode}", [x, u], [A @ x + B @ u], ["x", "u"], ["x_next"])

    def stage_cost(self, mode: int) -> ca.Function:
        """``L_mode(x, u) = x' Q_mode x + u' R_mode u`` (6.17), 1-based mode."""
        x, u = self._symbols()
        Q, R = ca.DM(self.Q[mode - 1]), ca.DM(self.R[mode - 1])
        return ca.Function(f"L_{mode}", [x, u], [ca.bilin(Q, x, x) + ca.bilin(R, u, u)], ["x", "u"], ["L"])

    def terminal_cost(self) -> ca.Function:
        """``phi(x) = x' P_f x`` (6.17)."""
        x, _ = self._symbols()
        return ca.Function("phi", [x], [ca.bilin(ca.DM(self.Pf), x, x)], ["x"], ["phi"])

    def with_(self, **changes) -> "SwitchedLQ":
        """A copy with some fields replaced (validated again)."""
        fields = dict(A=self.A, B=self.B, Q=self.Q, R=self.R, Pf=self.Pf, x0=self.x0, N=self.N)
        fields.update(changes)
        return SwitchedLQ.from_matrices(list(fields["A"]), list(fields["B"]), list(fields["Q"]),
                                        list(fields["R"]), fields["Pf"], fields["x0"], fields["N"])

    def simulate(self, modes, u, x0=None) -> np.ndarray:
        """States (N+1, n) from 1-based ``modes`` (N,) and controls ``u`` (N, m), (6.15)."""
        modes = np.asarray(modes, dtype=int)
        u = np.asarray(u, dtype=float).reshape(len(modes), self.n_controls)
        x = np.empty((len(modes) + 1, self.n_states))
        x[0] = self.x0 if x0 is None else x0
        for k, mode in enumerate(modes):
            x[k + 1] = self.A[mode - 1] @ x[k] + self.B[mode - 1] @ u[k]
        return x

    def cost(self, modes, u, x0=None) -> float:
        """The objective (6.17), re-evaluated by simulating ``u`` under ``modes``."""
        modes = np.asarray(modes, dtype=int)
        u = np.asarray(u, dtype=float).reshape(len(modes), self.n_controls)
        x = self.simulate(modes, u, x0)
        stage = sum(x[k] @ self.Q[i - 1] @ x[k] + u[k] @ self.R[i - 1] @ u[k]
                    for k, i in enumerate(modes))
        return float(stage + x[-1] @ self.Pf @ x[-1])

    def dynamics_function(self) -> ca.Function:
        """CasADi ``f(x, u, w) -> x_next`` with ``w`` the mode weights (M,).

        For a one-hot ``w`` this is mode ``argmax(w)``; for ``w`` in the simplex
        it is the convex combination used by relaxations.
        """
        x = ca.SX.sym("x", self.n_states)
        u = ca.SX.sym("u", self.n_controls)
        w = ca.SX.sym("w", self.n_modes)
        x_next = sum(w[i] * (ca.DM(self.A[i]) @ x + ca.DM(self.B[i]) @ u) for i in range(self.n_modes))
        return ca.Function("switched_lti", [x, u, w], [x_next], ["x", "u", "w"], ["x_next"])


def chapter6_example(N: int = 100, x0=(0.5596, -0.6387)) -> SwitchedLQ:
    """The two-mode hybrid power system of Section 6.3, (6.16)-(6.18).

    Mode 1 is gasoline-driven, mode 2 electric-driven; ``R_1 = 400``,
    ``R_2 = 50``; defaults ``N = 100`` and ``x0 = [0.5596, -0.6387]``.
    """
    A1 = [[1.0, 0.05], [-0.05, 0.95]]
    A2 = [[1.0, 0.05], [-0.05, 0.975]]
    B1 = [[0.0], [0.05]]
    B2 = [[0.0], [0.04]]
    Q1 = [[100.0, 0.0], [0.0, 200.0]]
    Q2 = [[250.0, 0.0], [0.0, 200.0]]
    Pf = [[1500.0, -1500.0], [-1500.0, 3000.0]]
    return SwitchedLQ.from_matrices([A1, A2], [B1, B2], [Q1, Q2], [[[400.0]], [[50.0]]], Pf, list(x0), N)


@dataclass(frozen=True)
class SwitchedTrajectory:
    """A solution of a switched LQ problem, as every method returns it.

    Attributes
    ----------
    method : str
        ``"exact"``, ``"sdre"``, ``"shooting"``, ``"minlp"``, ``"relaxed"``, ...
    modes : ndarray of int, shape (N,)
        Mode sequence, 1-based as in the dissertation.
    u : ndarray, shape (N, m)
        Controls.
    x : ndarray, shape (N+1, n)
        States obtained by simulating ``u`` under ``modes`` from ``x0`` (6.15).
    cost : float
        The objective (6.17), re-evaluated by simulation.
    status : str
        ``"optimal"``, ``"converged"``, ``"cycle"``, or the solver's own status.
    solve_time_s : float
        Wall-clock time of the solve.
    lower_bound, upper_bound : float or None
        Certified bounds on the optimum of (6.17), when the method gives them.
    """

    method: str
    modes: np.ndarray
    u: np.ndarray
    x: np.ndarray
    cost: float
    status: str
    solve_time_s: float
    lower_bound: float | None = None
    upper_bound: float | None = None

    def to_dict(self) -> dict:
        """The fields of ``sensorplan solve switched-lq --json`` (lists, 1-based modes)."""
        out = {"method": self.method, "cost": float(self.cost),
               "modes": [int(v) for v in self.modes], "u": np.asarray(self.u).tolist(),
               "x": np.asarray(self.x).tolist(), "status": self.status,
               "solve_time_s": float(self.solve_time_s)}
        if self.lower_bound is not None:
            out["lower_bound"] = float(self.lower_bound)
        if self.upper_bound is not None:
            out["upper_bound"] = float(self.upper_bound)
        return out


def trajectory(problem: SwitchedLQ, method: str, modes, u, status: str, solve_time_s: float,
               **bounds) -> SwitchedTrajectory:
    """Build a :class:`SwitchedTrajectory`, re-simulating ``u`` to get ``x`` and the cost (6.17)."""
    modes = np.asarray(modes, dtype=int).reshape(problem.N)
    u = np.asarray(u, dtype=float).reshape(problem.N, problem.n_controls)
    return SwitchedTrajectory(method, modes, u, problem.simulate(modes, u), problem.cost(modes, u),
                              status, float(solve_time_s), **bounds)


def random_switched_lq(seed, n_modes: int | None = None, n_states: int | None = None,
                       n_controls: int = 1, N: int = 20, dt: float = 0.1) -> SwitchedLQ:
    """A random switched LQ problem (6.15)-(6.17) for tests and studies.

    Each mode is a sampled continuous-time system like the power system of
    (6.16): ``A_i = expm(dt F_i)`` with ``F_i`` Gaussian of variance ``1/n``
    (modes may be unstable), ``B_i = dt G_i`` with ``G_i`` Gaussian (n, m), ``Q_i = G G' + 0.1 I`` with
    ``G`` Gaussian, ``R_i`` a random scalar multiple of ``I`` in [0.1, 10],
    ``P_f = H H' + 0.1 I``, and ``x0`` uniform on the unit sphere.

    Parameters
    ----------
    seed : int or numpy.random.SeedSequence or numpy.random.Generator
    n_modes : int, optional
        Number of modes; drawn from {2, 3} when omitted.
    n_states : int, optional
        State dimension; drawn from {2, 3, 4} when omitted.
    n_controls : int
        Input dimension m.
    N : int
        Horizon.
    """
    rng = np.random.default_rng(seed)
    M = int(rng.integers(2, 4)) if n_modes is None else int(n_modes)
    n = int(rng.integers(2, 5)) if n_states is None else int(n_states)
    A, B, Q, R = [], [], [], []
    for _ in range(M):
        F = rng.standard_normal((n, n)) / np.sqrt(n)
        A.append(scipy.linalg.expm(dt * F))
        B.append(dt * rng.standard_normal((n, n_controls)))
        G = rng.standard_normal((n, n))
        Q.append(G @ G.T / n + 0.1 * np.eye(n))
        R.append(10.0 ** rng.uniform(-1, 1) * np.eye(n_controls))
    H = rng.standard_normal((n, n))
    x0 = rng.standard_normal(n)
    return SwitchedLQ.from_matrices(A, B, Q, R, H @ H.T / n + 0.1 * np.eye(n), x0 / np.linalg.norm(x0), N)
