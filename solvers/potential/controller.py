"""Switched information-potential controller (4.20)-(4.27) and its closed-loop simulation.

The robot is the second-order unicycle of problem 1 (:mod:`sensorplan.models.unicycle`,
(2.4) is missing, see docs/deviations.md, (2.4)): state ``chi = [x, y, theta, v]``, control ``u = [a, w]``,
``xdot = v cos theta, ydot = v sin theta, thetadot = w, vdot = a``.

Far from every goal (``||xi_i - x|| > epsilon``) the controller is (4.22)

    a = -S(q)^T grad U - k1 v,     w = alphadot + k0 (alpha - theta),

with ``alpha = atan2(-dU/dy, -dU/dx)`` ((4.23) corrected, see docs/deviations.md, (4.23)) and ``alphadot`` (4.24).
Inside the cylinder of the nearest goal it switches to (4.27)

    a = -kp S(q)^T grad U' - k1 v,  w = k0 (beta_i - theta),

where ``U'`` is the potential with the distance to that target measured to the dilated
C-target ``CT'_i`` (4.25)-(4.26) (zero inside it) instead of to ``xi_i``.

Angle differences are wrapped to (-pi, pi] by ``atan2(sin, cos)`` (smooth away from pi).
The bounds of 5.1 (``|a| < 5``, ``|v| < 2``, ``|w| < pi/10``) saturate the controls and
the speed. The controller runs at 1/dt Hz (default 20 Hz): the control is computed at the
start of each step and held while RK4 integrates the unicycle (5.1).

The Lyapunov functions (4.30) and (4.34) and their time derivatives along the closed
loop (by AD) are outputs of the same CasADi function, so ``Vdot <= 0`` can be checked
along any simulated trajectory.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import casadi as ca
import networkx as nx
import numpy as np

import shapely
from shapely import Point

from sensorplan.models import unicycle
from sensorplan.models.angles import wrap_angle
from sensorplan.models.errors import InputError, SolverError
from sensorplan.models.geometry import Robot, TargetGoal, Workspace, dilated_c_target, target_goal
from sensorplan.models.integrators import rk4
from sensorplan.models.potential import (PotentialParameters, classical_potential, convex_polygon_distance2,
                                         pack_convex_polygon, pack_obstacles, potential_from_distances,
                                         slot_distances, target_factor)
from sensorplan.ocp.codegen import compiled


@dataclass(frozen=True)
class Gains:
    """Gains of (4.22) and (4.27) and the switching radii (m).

    The controller switches to (4.27) when ``||xi_i - x|| <= epsilon`` and back to (4.22)
    only when ``||xi_i - x|| > epsilon_exit`` (hysteresis; ``epsilon < epsilon_exit < r_i``
    keeps the robot in the C-target slice, the set ``Omega_r`` of the proof).

    ``dilation`` is ``kappa`` in ``C = max(kappa r_i, r_i - epsilon)``, the user constant
    ``C in (0, r_i)`` of (4.26): the dilated C-target ``CT'_i`` then lies within
    ``min((1 - kappa) r_i, epsilon)`` of ``xi_i``, inside the inscribed circle and the cylinder.
    """

    k0: float = 2.0
    k1: float = 1.0
    kp: float = 0.5
    epsilon: float = 0.3
    epsilon_exit: float = 0.6
    dilation: float = 0.5

    def __post_init__(self):
        for name in ("k0", "k1", "kp", "epsilon", "epsilon_exit"):
            if not getattr(self, name) > 0:
                raise InputError(name, f"must be positive, got {getattr(self, name)}")
        if self.epsilon_exit < self.epsilon:
            raise InputError("epsilon_exit", "must be >= epsilon")
        if not 0.0 < self.dilation < 1.0:
            raise InputError("dilation", f"kappa must lie in (0, 1), got {self.dilation}")

    def dilation_margin(self, radius: float) -> float:
        """``C`` of (4.26) for an inscribed circle of radius ``r_i`` (m): ``max(kappa r_i, r_i - epsilon)``."""
        return max(self.dilation * radius, radius - self.epsilon)


def alpha_of_gradient(g):
    """(4.23) corrected: ``alpha = atan2(-dU/dy, -dU/dx)``, the steepest-descent direction."""
    return ca.atan2(-g[1], -g[0])


def alpha_dot_expression(g, H, xdot, ydot):
    """(4.24): time derivative of ``alpha`` from the gradient ``g`` and Hessian ``H`` of ``U``."""
    n2 = g[0] ** 2 + g[1] ** 2
    return (g[0] * (H[0, 1] * xdot + H[1, 1] * ydot) - g[1] * (H[0, 1] * ydot + H[0, 0] * xdot)) / n2


def alpha_dot_closed_form(g, H, xdot, ydot) -> float:
    """(4.24) in numpy (the closed form checked by ``sensorplan verify alpha-dot``)."""
    g = np.asarray(g, float).ravel()
    H = np.asarray(H, float)
    n2 = g[0] ** 2 + g[1] ** 2
    return float(g[0] / n2 * (H[0, 1] * xdot + H[1, 1] * ydot) - g[1] / n2 * (H[0, 1] * ydot + H[0, 0] * xdot))


def _clip(value, bound):
    return value if not np.isfinite(bound) else ca.fmin(bound, ca.fmax(-bound, value))


@dataclass(frozen=True)
class ClosedLoop:
    """CasADi functions of the closed loop of one robot (workspace-independent).

    Common inputs ``(chi, xi, beta, V, active, others, slots, size, was_near, dilated,
    clearance)``: the state (4,), goal centres (2M,) and headings (M,), information values
    (M,), active flags (M,), positions of the other robots (2R,), the obstacles near the robot
    packed by :func:`~sensorplan.models.potential.pack_obstacles`, the workspace size (2,), the
    previous mode (1 near, 0 far; the switch has hysteresis), the dilated C-targets ``CT'_i``
    of every goal (2 n_dilated M,) packed by :func:`pack_dilated` (the distance to ``CT'_i`` of
    the nearest active goal replaces ``||xi_i - x||`` in the near mode (4.25)-(4.27); a point
    goal packs as ``xi_i``), and an extra clearance (m) from each other robot in (4.15) (R,).

    ``rhs -> (chidot, u, mode, lyap, lyap_dot, rho)``: ``mode`` is 0 far (4.22) and 1 near
    (4.27), ``lyap``/``lyap_dot`` the Lyapunov function (4.30) or (4.34) of the active mode
    and its derivative along the closed loop (AD), ``rho`` the distance to the nearest active
    goal. ``step(chi, dt, ...) -> (chi_next, u, mode, lyap, lyap_dot, rho)``: the control is
    computed at ``chi`` and held over ``dt`` while RK4 integrates the unicycle (a 1/dt Hz
    sampled-data controller); the speed bound is enforced on ``chi_next``.
    ``derivatives(chi, xi, V, active, others, slots, size) -> (U, grad (3,), hess (2, 2), alpha,
    alpha_dot, alpha_dot_ad)`` (far-mode potential, no extra clearance): ``alpha_dot`` is (4.24),
    ``alpha_dot_ad`` the AD directional derivative of (4.23) along the unicycle velocity of ``chi``.
    ``team(chi (4, R), dt, xi (2M, R), beta (M, R), V, active (M, R), slots (., R), size,
    was_near (1, R), dilated (2 n_dilated M, R), clearance (R - 1, R))`` is ``step`` for all
    ``R = n_others + 1`` robots of a team in one call (column ``r`` is robot ``r``; robot ``r``'s
    ``others`` are the positions of the other columns, in order), see :func:`team_step`.
    """

    rhs: ca.Function
    step: ca.Function
    derivatives: ca.Function
    team: ca.Function
    n_targets: int
    n_others: int
    n_slots: int
    n_vertices: int
    n_dilated: int
    robot: Robot
    params: PotentialParameters
    gains: Gains
    bounds: unicycle.Bounds

    @cached_property
    def solo(self) -> ca.Function:
        """``step`` compiled (when small enough), for one moving robot whose ``others`` stand still:
        the moving robot's column of ``team`` without the standing robots' columns, which nobody
        reads. Built on first use (a compilation)."""
        return compiled(self.step)


@lru_cache(maxsize=32)
def closed_loop(n_targets: int, robot: Robot = Robot(), params: PotentialParameters = PotentialParameters(),
                gains: Gains = Gains(), bounds: unicycle.Bounds = unicycle.Bounds(), n_others: int = 0, n_slots: int = 5,
                n_vertices: int = 6, kind: str = "information", n_dilated: int = 10) -> ClosedLoop:
    """Build (and cache) the switched closed loop (4.22)-(4.27) for ``n_targets`` targets.

    ``kind="classical"`` swaps the information potential for the classical potential field
    of the PF baseline (:func:`~sensorplan.models.potential.classical_potential`; its goals are
    points, so the near mode ignores the dilated C-target). ``n_dilated`` is the number of
    vertices of the packed ``CT'_i`` (10: exact for the slice of a target with up to 6 vertices
    and the 4-vertex FOV; a hull with more keeps a subset of its vertices, still inside it).
    """
    if kind not in ("information", "classical"):
        raise InputError("kind", f"unknown potential {kind!r}; use 'information' or 'classical'")
    M = int(n_targets)
    if M < 1:
        raise InputError("targets", "the IP controller needs at least one target")
    chi = ca.SX.sym("chi", 4)
    xi = ca.SX.sym("xi", 2 * M)
    beta = ca.SX.sym("beta", M)
    V = ca.SX.sym("V", M)
    active = ca.SX.sym("active", M)
    others = ca.SX.sym("others", 2 * n_others)
    slots = ca.SX.sym("slots", 2 * n_slots * n_vertices)
    size = ca.SX.sym("size", 2)
    dilated = ca.SX.sym("dilated", 2 * n_dilated * M)
    clearance = ca.SX.sym("clearance", n_others)
    q = chi[:3]
    theta, v = chi[2], chi[3]
    varrhos = slot_distances(q[:2], slots, n_slots, n_vertices, size, robot, params.walls)
    # nearest active goal: ||h|| of (4.20)-(4.21) measured to the goal centre xi_i
    big = 1e9
    rho_near, beta_near, i_near, V_near = big, 0, -1, 1
    ct_near = ca.SX.zeros(2 * n_dilated)  # vertices of CT' of the nearest goal
    for i in range(M):
        rho_i = ca.if_else(active[i] > 0.5, ca.norm_2(q[:2] - xi[2 * i:2 * i + 2]), big)
        closer = rho_i < rho_near
        beta_near = ca.if_else(closer, beta[i], beta_near)
        i_near = ca.if_else(closer, i, i_near)
        V_near = ca.if_else(closer, V[i], V_near)
        ct_near = ca.if_else(closer, dilated[2 * n_dilated * i:2 * n_dilated * (i + 1)], ct_near)
        rho_near = ca.if_else(closer, rho_i, rho_near)
    if kind == "information":
        factors = [target_factor(ca.sumsqr(q[:2] - xi[2 * i:2 * i + 2]), V[i], active[i], params) for i in range(M)]
        U = potential_from_distances(q, xi, V, active, others, varrhos, robot, params, clearance=clearance,
                                     factors=factors)
        # (4.25)-(4.27): in the cylinder the distance to its target is taken to CT'_i (the
        # nearest goal is active, so its factor is U_trg at dist(x, CT'_i)^2)
        f_ct = target_factor(convex_polygon_distance2(q[:2], ct_near, n_dilated), V_near, 1, params)
        U_near = potential_from_distances(q, xi, V, active, others, varrhos, robot, params, clearance=clearance,
                                          factors=[ca.if_else(i_near == i, f_ct, f) for i, f in enumerate(factors)])
    else:
        U = classical_potential(q, xi, active, others, varrhos, robot, params, clearance=clearance) \
            + 0 * ca.sum1(V) + 0 * ca.sum1(dilated)
        U_near = U
    Hx, gx = ca.hessian(U, q[:2])  # U does not depend on theta (disc robot, 4.31)
    g = ca.vertcat(gx, 0)
    g_near = ca.vertcat(ca.gradient(U_near, q[:2]), 0)
    was_near = ca.SX.sym("was_near")
    near = ca.if_else(was_near > 0.5, rho_near <= gains.epsilon_exit, rho_near <= gains.epsilon)

    S = ca.vertcat(ca.cos(theta), ca.sin(theta), 0)
    xdot, ydot = v * ca.cos(theta), v * ca.sin(theta)
    alpha = alpha_of_gradient(gx)
    alpha_dot = alpha_dot_expression(gx, Hx, xdot, ydot)
    e_far = wrap_angle(alpha - theta)
    e_near = wrap_angle(beta_near - theta)
    a = ca.if_else(near, -gains.kp * ca.dot(S, g_near), -ca.dot(S, g)) - gains.k1 * v
    w = ca.if_else(near, gains.k0 * e_near, alpha_dot + gains.k0 * e_far)
    a = _clip(a, bounds.a_max)
    w = _clip(w, bounds.w_max)
    if np.isfinite(bounds.v_max):  # speed bound: no acceleration beyond |v| = v_max
        a = ca.if_else(ca.logic_and(v >= bounds.v_max, a > 0), 0, a)
        a = ca.if_else(ca.logic_and(v <= -bounds.v_max, a < 0), 0, a)
    u = ca.vertcat(a, w)
    chidot = unicycle.ode_rhs(chi, u)

    lyap_far = U + 0.5 * v ** 2 + 0.5 * e_far ** 2  # (4.30)
    lyap_near = gains.kp * U_near + 0.5 * v ** 2 + 0.5 * e_near ** 2  # (4.34)
    lyap = ca.if_else(near, lyap_near, lyap_far)
    lyap_dot = ca.if_else(near, ca.dot(ca.gradient(lyap_near, chi), chidot),
                          ca.dot(ca.gradient(lyap_far, chi), chidot))
    params_in = [xi, beta, V, active, others, slots, size, was_near, dilated, clearance]
    names = ["xi", "beta", "V", "active", "others", "slots", "size", "was_near", "dilated", "clearance"]
    rhs = ca.Function("ip_closed_loop", [chi, *params_in],
                      [chidot, u, ca.if_else(near, 1, 0), lyap, lyap_dot, rho_near],
                      ["chi", *names], ["chidot", "u", "mode", "lyap", "lyap_dot", "rho"])
    # sampled-data closed loop: the control is computed at the start of a step and held
    # (zero-order hold) while RK4 integrates the unicycle over dt
    dt = ca.SX.sym("dt")
    u_hold = ca.SX.sym("u", 2)
    nxt, _ = rk4(lambda z, t: (unicycle.ode_rhs(z, u_hold), 0), chi, dt)
    nxt[3] = _clip(nxt[3], bounds.v_max)
    plant = ca.Function("unicycle_rk4", [chi, u_hold, dt], [nxt])
    outs = rhs(chi, *params_in)
    # cse merges repeated subexpressions (the Hessian of U reappears in lyap_dot): same
    # operations on the same operands, so the numbers are unchanged, ~25% fewer instructions
    step = ca.Function("ip_step", [chi, dt, *params_in], [plant(chi, outs[1], dt), *outs[1:]],
                       ["chi", "dt", *names], ["chi_next", "u", "mode", "lyap", "lyap_dot", "rho"], {"cse": True})
    alpha_dot_ad = ca.jtimes(alpha, chi, ca.vertcat(xdot, ydot, 0, 0))  # d alpha/dt by AD
    far_outputs = ca.substitute([U, g, Hx, alpha, alpha_dot, alpha_dot_ad], [clearance, dilated],
                                [ca.SX.zeros(n_others), ca.SX.zeros(dilated.numel())])
    derivatives = ca.Function("ip_potential", [chi, *params_in[:1], *params_in[2:7]], far_outputs,
                              ["chi", names[0], *names[2:7]],
                              ["U", "grad", "hess", "alpha", "alpha_dot", "alpha_dot_ad"])
    team = compiled(team_step(step, n_others + 1))  # evaluated every step of every simulation
    return ClosedLoop(rhs, step, derivatives, team, M, n_others, n_slots, n_vertices, n_dilated, robot, params,
                      gains, bounds)


def team_step(step: ca.Function, n_robots: int) -> ca.Function:
    """``step`` of ``n_robots`` robots as one SX function (one column per robot).

    Robot ``r`` sees the positions of the other robots (4.15), taken from the columns of
    ``chi`` in increasing order, as its ``others``. Inlining ``n_robots`` copies of ``step``
    into one SX graph gives the same operations as ``n_robots`` calls of ``step`` (the same
    numbers) without the per-call overhead of Python.
    """
    R = int(n_robots)
    per_robot = ("chi", "xi", "beta", "active", "slots", "was_near", "dilated", "clearance")
    sym = {name: ca.SX.sym(name, step.size1_in(name), R) for name in per_robot}
    dt, V, size = ca.SX.sym("dt"), ca.SX.sym("V", step.size1_in("V")), ca.SX.sym("size", 2)
    chi = sym["chi"]
    columns = []
    for r in range(R):
        others = ca.vertcat(*[chi[:2, j] for j in range(R) if j != r]) if R > 1 else ca.SX(0, 1)
        columns.append(step(chi[:, r], dt, sym["xi"][:, r], sym["beta"][:, r], V, sym["active"][:, r], others,
                            sym["slots"][:, r], size, sym["was_near"][:, r], sym["dilated"][:, r],
                            sym["clearance"][:, r]))
    outs = [ca.horzcat(*[c[k] for c in columns]) for k in range(step.n_out())]
    names = ["chi", "dt", "xi", "beta", "V", "active", "slots", "size", "was_near", "dilated", "clearance"]
    ins = [sym.get(n) for n in names]
    ins[1], ins[4], ins[7] = dt, V, size
    return ca.Function("ip_team_step", ins, outs, names, [step.name_out(k) for k in range(step.n_out())],
                       {"cse": True})


class TeamStepper:
    """Evaluates :attr:`ClosedLoop.team` through CasADi's buffer interface.

    The inputs and outputs live in preallocated numpy arrays that CasADi reads and writes
    in place, so a call costs no conversion between numpy and ``DM`` (which costs more than
    the evaluation itself for small SX functions). Attributes ``chi``, ``xi``, ``beta``,
    ``active``, ``slots``, ``was_near``, ``dilated``, ``clearance`` are (R, n) views (row ``r`` =
    robot ``r``); ``dt``,
    ``V``, ``size`` are shared; :meth:`__call__` returns the outputs as (R, n) arrays.
    """

    def __init__(self, loop: "ClosedLoop"):
        f = loop.team
        self._buffer, self._eval = f.buffer()
        self.R = loop.n_others + 1
        self._inputs = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
        self._outputs = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        for i, a in enumerate(self._inputs):
            self._buffer.set_arg(i, memoryview(a))
        for i, a in enumerate(self._outputs):
            self._buffer.set_res(i, memoryview(a))
        arrays = {f.name_in(i): a for i, a in enumerate(self._inputs)}
        # CasADi's column-major (n, R) memory is numpy's row-major (R, n): row r = robot r
        per_robot = ("chi", "xi", "beta", "active", "slots", "was_near", "dilated", "clearance")
        (self.chi, self.xi, self.beta, self.active, self.slots, self.was_near, self.dilated,
         self.clearance) = (arrays[name].reshape(self.R, -1) for name in per_robot)
        self.dt, self.V, self.size = arrays["dt"], arrays["V"], arrays["size"]

        self.out = tuple(a.reshape(self.R, -1) for a in self._outputs)  # views, overwritten by every call

    def __call__(self) -> tuple[np.ndarray, ...]:
        """``(chi_next (R, 4), u (R, 2), mode, lyap, lyap_dot, rho (R, 1))`` at the current inputs."""
        self._eval()
        return tuple(a.copy() for a in self.out)

    def evaluate(self) -> None:
        """Evaluate into :attr:`out` (no copies)."""
        self._eval()


class SoloStepper:
    """:class:`TeamStepper` for robot 0 moving among ``R - 1`` robots standing in place.

    It evaluates :attr:`ClosedLoop.solo` for robot 0 only, with the positions of rows ``1..R-1``
    of :attr:`chi` as its ``others`` (the inputs robot 0 has in ``team``, hence the same outputs);
    the standing robots' rows of :attr:`out` stay zero. Row 0 of each (R, n) input and output
    array is the function's own buffer, so only ``others`` is copied per call.
    """

    def __init__(self, loop: "ClosedLoop"):
        f = loop.solo
        self.R = loop.n_others + 1
        self._buffer, self._eval = f.buffer()
        per_robot = ("chi", "xi", "beta", "active", "slots", "was_near", "dilated", "clearance")
        for name in per_robot:
            setattr(self, name, np.zeros((self.R, f.nnz_in(f.index_in(name)))))
        self.dt, self.V, self.size, self._others = (np.zeros(f.nnz_in(f.index_in(name)))
                                                    for name in ("dt", "V", "size", "others"))
        arrays = {name: getattr(self, name)[0] for name in per_robot}
        arrays.update(dt=self.dt, V=self.V, size=self.size, others=self._others)
        for i in range(f.n_in()):
            self._buffer.set_arg(i, memoryview(arrays[f.name_in(i)]))
        self.out = tuple(np.zeros((self.R, f.nnz_out(i))) for i in range(f.n_out()))
        for i, a in enumerate(self.out):
            self._buffer.set_res(i, memoryview(a[0]))

    def evaluate(self) -> None:
        """Evaluate robot 0 into row 0 of :attr:`out` (no copies)."""
        self._others[:] = self.chi[1:, :2].ravel()
        self._eval()


def closed_loop_for(workspace: Workspace, n_robots: int = 1, **options) -> ClosedLoop:
    """:func:`closed_loop` sized for ``workspace`` (targets, obstacle vertices) and a team."""
    n_vertices = max([len(o.exterior.coords) - 1 for o in workspace.obstacles] + [3])
    options.setdefault("n_slots", min(5, len(workspace.obstacles)))
    return closed_loop(len(workspace.targets), n_others=n_robots - 1, n_vertices=n_vertices, **options)


class ObstacleSlots:
    """Selects the obstacles that can enter the barrier (4.14) near a position (exact: beyond
    ``d0`` an obstacle contributes nothing) and packs them for :class:`ClosedLoop`.

    The selection keeps every obstacle within ``d0 + r + reach`` and is reused while the
    robot stays within ``reach / 2`` of where it was made, so it stays exact.
    """

    def __init__(self, workspace: Workspace, loop: ClosedLoop, reach: float = 0.5):
        self.obstacles = workspace.obstacles
        self.loop = loop
        self.cutoff = loop.params.d0 + loop.robot.radius + reach
        self.centres, self.radii = workspace.obstacle_circles
        self.empty = pack_obstacles([], loop.n_slots, loop.n_vertices)
        self.reach = reach
        self._cache = (None, self.empty)

    def near(self, x) -> np.ndarray:
        """Packed obstacles for position ``x``; reused while the robot stays within ``reach / 2``."""
        if not self.obstacles:
            return self.empty
        where, packed = self._cache
        if where is not None and np.hypot(x[0] - where[0], x[1] - where[1]) < self.reach / 2:
            return packed
        packed = self.select(x)
        self._cache = (np.array(x[:2], float), packed)
        return packed

    def never_overflows(self) -> bool:
        """Whether no position has more than ``n_slots`` obstacles within the cutoff, so that
        :meth:`select` can never raise: no more than ``n_slots`` obstacles lie pairwise within
        twice the cutoff (a largest clique of that graph), as obstacles near one point must."""
        return _never_overflows(self.obstacles, self.cutoff, self.loop.n_slots)

    def select(self, x) -> np.ndarray:
        """Packed obstacles for position ``x``, selected afresh (no reuse)."""
        d = np.linalg.norm(self.centres - np.asarray(x)[:2], axis=1) - self.radii
        idx = np.flatnonzero(d <= self.cutoff)
        if len(idx) > self.loop.n_slots:
            p = Point(x[0], x[1])
            idx = [i for i in idx if self.obstacles[i].distance(p) <= self.cutoff]
            if len(idx) > self.loop.n_slots:
                raise SolverError("ip_controller", "too_many_obstacles",
                                  f"{len(idx)} obstacles within {self.cutoff:.1f} m; raise n_slots")
        return pack_obstacles([self.obstacles[i] for i in idx], self.loop.n_slots, self.loop.n_vertices)


_OVERFLOW_FREE: dict = {}


def _never_overflows(obstacles: tuple, cutoff: float, n_slots: int) -> bool:
    """:meth:`ObstacleSlots.never_overflows`, remembered for the last few obstacle sets (by identity)."""
    key = (id(obstacles), cutoff, n_slots)
    known = _OVERFLOW_FREE.get(key)
    if known is not None and known[0] is obstacles:
        return known[1]
    if len(obstacles) <= n_slots:
        result = True
    else:
        array = np.array(obstacles, dtype=object)
        close = shapely.distance(array[:, None], array[None, :]) <= 2 * cutoff + 1e-6  # with a rounding margin
        graph = nx.Graph()
        graph.add_nodes_from(range(len(array)))
        graph.add_edges_from(zip(*np.nonzero(np.triu(close, 1))))
        result = max(len(clique) for clique in nx.find_cliques(graph)) <= n_slots
    if len(_OVERFLOW_FREE) >= 8:
        _OVERFLOW_FREE.pop(next(iter(_OVERFLOW_FREE)))
    _OVERFLOW_FREE[key] = (obstacles, result)
    return result


class TargetFinder:
    """Which active targets the FOV ``S(q)`` intersects (Def. 1), with a distance prefilter."""

    def __init__(self, workspace: Workspace, robot: Robot):
        self.targets = workspace.targets
        self.target_array = workspace.target_array
        self.robot = robot
        self.centres, self.radii = workspace.target_circles
        self.reach = float(np.max(np.linalg.norm(np.asarray(robot.fov), axis=1)))

    def seen(self, q, active) -> list[int]:
        return self.seen_among(q, active, self.near(np.asarray(q)[None, :2])[0])

    def near(self, positions) -> np.ndarray:
        """(n, M): which targets pass the distance prefilter from each of ``positions`` (n, 2)."""
        dx = self.centres[None, :, 0] - positions[:, 0, None]
        dy = self.centres[None, :, 1] - positions[:, 1, None]
        return np.sqrt(dx * dx + dy * dy) - self.radii[None, :] <= self.reach  # the arithmetic of np.linalg.norm

    def seen_among(self, q, active, near) -> list[int]:
        """:meth:`seen` given the prefilter row ``near`` (M,) of ``q``."""
        if not near.any():
            return []
        cand = np.flatnonzero(near & (np.asarray(active) > 0.5))
        if not cand.size:
            return []
        # in_c_target of each candidate: one FOV polygon, one vectorised intersects
        return cand[shapely.intersects(self.robot.fov_polygon(q), self.target_array[cand])].tolist()


@dataclass
class Trajectory:
    """A simulated closed-loop trajectory (arrays over time steps).

    ``chi`` (N+1, 4), ``u`` (N+1, 2), ``mode``/``lyap``/``lyap_dot``/``rho`` (N+1,), ``t`` (N+1,);
    ``measured`` maps target index -> time (s) of its first measurement.
    """

    t: np.ndarray
    chi: np.ndarray
    u: np.ndarray
    mode: np.ndarray
    lyap: np.ndarray
    lyap_dot: np.ndarray
    rho: np.ndarray
    measured: dict = field(default_factory=dict)

    @property
    def distance(self) -> float:
        """``D`` (5.3): path length of ``(x, y)`` (m)."""
        return float(np.sum(np.linalg.norm(np.diff(self.chi[:, :2], axis=0), axis=1)))


def goals_from(workspace: Workspace, robot: Robot, x_from) -> tuple[np.ndarray, np.ndarray]:
    """Goal centres ``xi`` (2M,) and headings ``beta`` (M,) of every target seen from ``x_from``."""
    return _centres_headings([target_goal(t, robot, x_from, workspace) for t in workspace.targets])


def _centres_headings(goals: list[TargetGoal]) -> tuple[np.ndarray, np.ndarray]:
    return np.concatenate([g.xi for g in goals]), np.array([g.beta for g in goals])


def pack_dilated(goals: list[TargetGoal], gains: Gains, n_dilated: int) -> np.ndarray:
    """The ``dilated`` input of :class:`ClosedLoop`: packed ``CT'_i`` (4.25)-(4.26) of every goal,
    (2 n_dilated M,), with ``C`` from :meth:`Gains.dilation_margin` (a goal whose inscribed
    circle is degenerate keeps its point ``xi_i``)."""
    out = []
    for g in goals:
        shape = dilated_c_target(g, gains.dilation_margin(g.radius)) if g.radius > 1e-9 else Point(g.xi)
        out.append(pack_convex_polygon(shape, n_dilated))
    return np.concatenate(out)


def pack_points(xi, n_dilated: int) -> np.ndarray:
    """The ``dilated`` input for point goals ``xi`` (2M,): each ``xi_i`` repeated (no dilatation)."""
    return np.repeat(np.asarray(xi, float).reshape(-1, 1, 2), n_dilated, axis=1).ravel()


def yield_clearances(r: int, n_robots: int, clearance: float) -> np.ndarray:
    """Extra clearance (4.15) robot ``r`` keeps from each other robot: ``clearance`` from every
    robot of lower index (which has the right of way), 0 from the others."""
    return np.array([clearance if j < r else 0.0 for j in range(n_robots) if j != r])


def simulate(loop: ClosedLoop, workspace: Workspace, chi0, t_final: float = 20.0, dt: float = 0.05,
             xi=None, beta=None, active=None, measure: bool = True, stop_when_measured: bool = False,
             standing=None, stop_when_near: bool = False) -> Trajectory:
    """Simulate one robot under the switched controller with RK4 from ``chi0`` (5.1: ``tf = 20 s``).

    With ``measure`` a target is classified (and switched off in the potential) the first
    time the FOV intersects it (Def. 1); the goals are then recomputed from the current
    position. ``stop_when_measured`` ends the run at the first measurement. ``standing``
    (K, 2) are robots waiting in place, repelling by (4.15) (``loop`` built with
    ``n_others = K``). ``stop_when_near``: see :func:`simulate_team`.
    """
    return simulate_team(loop, workspace, [chi0], t_final, dt, xi=None if xi is None else [xi],
                         beta=None if beta is None else [beta], active=active, measure=measure,
                         stop_when_measured=stop_when_measured, standing=standing,
                         stop_when_near=stop_when_near)[0]


def simulate_team(loop: ClosedLoop, workspace: Workspace, chi0s, t_final: float = 20.0, dt: float = 0.05,
                  xi=None, beta=None, active=None, measure: bool = True, stop_when_measured: bool = False,
                  assigned=None, yield_clearance: float = 0.0, standing=None,
                  stop_when_near: bool = False) -> list[Trajectory]:
    """Simulate several robots at once; each sees the others as moving obstacles (4.15).

    ``assigned[r]`` (optional) lists the targets robot ``r`` is attracted by (5.1, Fig. 5.1);
    by default every robot is attracted by every unclassified target, and a target
    classified by one robot is switched off for all. ``yield_clearance`` (m) is a right-of-way
    rule: robot ``r`` keeps this much extra clearance from robots ``0..r-1`` in (4.15), so of
    two robots meeting head on the one of higher index gives way (0: the printed barrier).
    Goals computed here come with their dilated C-targets (4.25) for the near mode; goals
    passed as ``xi``, ``beta`` are points. ``standing`` (K, 2) are further robots that wait in
    place (e.g. while one robot escapes a local minimum): every simulated robot is repelled by
    them through (4.15); ``loop`` is then built for ``n_others = R - 1 + K``. ``stop_when_near``
    ends the run at the first step at which a moving robot is in the near mode (4.27), for callers
    that use a run only up to there: its steps are those of the full run, which could only differ
    by raising at a later step for too many obstacles near a position, so it applies only when the
    workspace rules that out (:meth:`ObstacleSlots.never_overflows`).
    """
    robot = loop.robot
    if dt <= 0 or t_final <= 0:
        raise InputError("dt", "time step and horizon must be positive")
    R = len(chi0s)
    standing = np.zeros((0, 2)) if standing is None else np.asarray(standing, float).reshape(-1, 2)
    if loop.n_others != R - 1 + len(standing):
        raise InputError("chi0s", f"closed loop built for {loop.n_others} other robots, got {R - 1} moving "
                                  f"and {len(standing)} standing")
    if len(workspace.targets) != loop.n_targets:
        raise InputError("workspace", f"closed loop built for {loop.n_targets} targets")
    chis = [np.asarray(c, float).copy() for c in chi0s]
    for c in chis:
        if c.shape != (4,):
            raise InputError("chi0", f"state must be [x, y, theta, v], got shape {c.shape}")
    if not (np.isfinite(yield_clearance) and yield_clearance >= 0):
        raise InputError("yield_clearance", f"must be finite and >= 0, got {yield_clearance}")
    M = loop.n_targets
    nd = loop.n_dilated

    unclassified = np.ones(M) if active is None else np.asarray(active, float).copy()
    mask = np.array([np.ones(M) if assigned is None else np.isin(np.arange(M), assigned[r]).astype(float)
                     for r in range(R)] + [np.zeros(M)] * len(standing))
    placeholder = _placeholder_goals(workspace, nd)

    def plan(r, c):  # goal centres, headings and packed CT'_i seen from position c
        return _active_goals(workspace, robot, c, np.flatnonzero(unclassified * mask[r] > 0.5), loop.gains, nd,
                             placeholder)

    if xi is None:
        goals = [plan(r, c) for r, c in enumerate(chis)]
    else:  # goals given as points: no dilated C-target
        goals = [(np.asarray(x, float), np.asarray(b, float), pack_points(x, nd)) for x, b in zip(xi, beta)]
    # robots standing in place are team members that never move: they repel, they are not returned
    moving, R = R, R + len(standing)
    chis = np.array(chis + [np.r_[x, 0.0, 0.0] for x in standing])
    goals += [goals[0]] * len(standing)
    slots = [ObstacleSlots(workspace, loop) for _ in range(R)]  # one selection cache per robot
    stop_when_near = stop_when_near and slots[0].never_overflows()
    finder = TargetFinder(workspace, robot)
    team = SoloStepper(loop) if moving == 1 and R > 1 else TeamStepper(loop)  # one robot among standing ones
    team.dt[:] = dt
    team.V[:] = workspace.values
    team.size[:] = (workspace.width, workspace.height)
    for r in range(R):
        team.xi[r], team.beta[r], team.dilated[r] = goals[r]
        team.clearance[r] = yield_clearances(r, R, yield_clearance)  # standing robots come last: none
    n = int(round(t_final / dt))
    records = np.zeros((n + 1, R, 11))  # per step and robot: [t, chi, u, mode, lyap, lyap_dot, rho]
    alive = np.zeros((n + 1, R), bool)  # robots stepped
    measured = [{} for _ in range(R)]
    done = np.arange(R) >= moving
    chi_next, u, mode, lyap, lyap_dot, rho = team.out
    remaining = np.sum(unclassified * mask > 0.5, axis=1)  # active targets per robot
    placed = [None] * R  # the packed obstacles last written to each robot's slots
    t = 0.0
    last = n
    for k in range(n + 1):
        team.chi[:] = chis
        np.multiply(unclassified, mask, out=team.active)
        for r in range(R):
            packed = slots[r].near(chis[r])
            if packed is not placed[r]:
                team.slots[r], placed[r] = packed, packed
        team.evaluate()
        row = records[k]
        row[:, 0] = t
        row[:, 1:5] = chis
        row[:, 5:7] = u
        row[:, 7:8], row[:, 8:9], row[:, 9:10], row[:, 10:11] = mode, lyap, lyap_dot, rho
        alive[k] = ~done
        if done.any():
            team.was_near[:] = np.where(done[:, None], team.was_near, mode)
        else:
            team.was_near[:] = mode
        replan = False
        if measure:
            near = finder.near(chis[:, :2])
            for r in np.flatnonzero(~done):
                for i in finder.seen_among(chis[r][:3], unclassified, near[r]):
                    measured[r][i] = t
                    remaining -= unclassified[i] * mask[:, i] > 0.5
                    unclassified[i] = 0.0
                    replan = True
                    if stop_when_measured:
                        done[r] = True
                if not remaining[r]:
                    done[r] = True
        if k == n or done.all() or (stop_when_near and np.any(mode[:moving] > 0)):
            last = k
            break
        if replan:  # goals and the potential change: recompute this step's controls
            for r in np.flatnonzero(~done):
                goals[r] = plan(r, chis[r])
                team.xi[r], team.beta[r], team.dilated[r] = goals[r]
                team.was_near[r] = 0.0
            np.multiply(unclassified, mask, out=team.active)
            team.evaluate()
        chis = np.where(done[:, None], chis, chi_next) if done.any() else chi_next.copy()
        t += dt
    records, alive = records[:last + 1], alive[:last + 1]
    return [_trajectory(records[alive[:, r], r], measured[r]) for r in range(moving)]


def _placeholder_goals(workspace: Workspace, n_dilated: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Goal inputs ``(xi, beta, dilated)`` for targets a robot is not attracted by: the target
    centroids as point goals. An inactive target's factor in (4.10) is its saturation (and its
    attraction in the classical field is zero) whatever its goal, so these values never reach
    an output of a robot with an active target."""
    xi = np.array([t.centroid.coords[0] for t in workspace.targets], float).ravel()
    return xi, np.zeros(len(workspace.targets)), pack_points(xi, n_dilated)


def _active_goals(workspace: Workspace, robot: Robot, x_from, wanted, gains: Gains, n_dilated: int, placeholder):
    """``(xi, beta, dilated)`` with the goals (and dilated C-targets) seen from ``x_from`` of the
    targets ``wanted`` and ``placeholder`` entries for the others (the goal of every target costs
    a shapely overlay and an inscribed circle, and only the active ones enter the controls)."""
    xi, beta, dilated = (a.copy() for a in placeholder)
    width = 2 * n_dilated
    for i in wanted:
        goal = target_goal(workspace.targets[i], robot, x_from[:2], workspace)
        xi[2 * i:2 * i + 2], beta[i] = goal.xi, goal.beta
        dilated[width * i:width * (i + 1)] = pack_dilated([goal], gains, n_dilated)
    return xi, beta, dilated


def _trajectory(rows, measured) -> Trajectory:
    """Trajectory from rows ``[t, chi (4), u (2), mode, lyap, lyap_dot, rho]``."""
    return Trajectory(rows[:, 0], rows[:, 1:5], rows[:, 5:7], rows[:, 7], rows[:, 8], rows[:, 9], rows[:, 10],
                      measured)
