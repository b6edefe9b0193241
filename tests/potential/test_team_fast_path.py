"""The batched team step (one SX function for all robots, buffer calls) reproduces the
per-robot loop it replaced: same trajectories, controls, modes and measurements."""
from functools import lru_cache

import casadi as ca
import numpy as np

from sensorplan.models import geometry as geo
from sensorplan.models import unicycle
from sensorplan.solvers.potential.controller import (
    ObstacleSlots, TargetFinder, closed_loop_for, pack_dilated, simulate, simulate_team)
from sensorplan.solvers.potential.treasure_hunt import IP_PARAMETERS, draw_scenario
@lru_cache(maxsize=8)
def _plain_step(loop):
    """``loop.step`` as it was built before the fast path: ``rhs`` and RK4 with the held
    control, without common-subexpression elimination."""
    chi, dt = ca.SX.sym("chi", 4), ca.SX.sym("dt")
    params = [ca.SX.sym(loop.rhs.name_in(i), loop.rhs.sparsity_in(i)) for i in range(1, loop.rhs.n_in())]
    outs = loop.rhs(chi, *params)
    f = lambda z: unicycle.ode_rhs(z, outs[1])
    k1 = f(chi)
    k2 = f(chi + dt / 2 * k1)
    k3 = f(chi + dt / 2 * k2)
    k4 = f(chi + dt * k3)
    nxt = chi + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    nxt[3] = ca.fmin(loop.bounds.v_max, ca.fmax(-loop.bounds.v_max, nxt[3]))
    return ca.Function("plain_step", [chi, dt, *params], [nxt, *outs[1:]])


def reference_simulate_team(loop, workspace, chi0s, t_final, dt=0.05, active=None, assigned=None):
    """The per-robot loop of ``simulate_team`` before the batched fast path (frozen copy):
    one ``loop.step`` call per robot and step, one obstacle-slot cache shared by the team;
    the near mode uses the dilated C-target (4.25) of the nearest active goal."""
    robot = loop.robot
    R = len(chi0s)
    chis = [np.asarray(c, float).copy() for c in chi0s]
    M = loop.n_targets

    def plan(c):
        found = [geo.target_goal(t, robot, c[:2], workspace) for t in workspace.targets]
        return (np.concatenate([g.xi for g in found]), np.array([g.beta for g in found]),
                pack_dilated(found, loop.gains, loop.n_dilated))

    goals = [plan(c) for c in chis]
    unclassified = np.ones(M) if active is None else np.asarray(active, float).copy()
    mask = [np.ones(M) if assigned is None else np.isin(np.arange(M), assigned[r]).astype(float)
            for r in range(R)]
    slots = ObstacleSlots(workspace, loop)
    finder = TargetFinder(workspace, robot)
    size = np.array([workspace.width, workspace.height])
    n = int(round(t_final / dt))
    rows = [[] for _ in range(R)]
    measured = [{} for _ in range(R)]
    done = [False] * R
    modes = [0.0] * R
    t = 0.0
    for k in range(n + 1):
        args = []
        for r in range(R):
            others = np.concatenate([chis[j][:2] for j in range(R) if j != r]) if R > 1 else np.zeros(0)
            act = unclassified * mask[r]
            args.append((goals[r][0], goals[r][1], workspace.values, act, others,
                         slots.near(chis[r]), size, modes[r], goals[r][2], np.zeros(R - 1)))
        outs = [None] * R
        for r in range(R):
            if done[r]:
                continue
            outs[r] = _plain_step(loop)(chis[r], dt, *args[r])
            _, u, mode, lyap, lyap_dot, rho = outs[r]
            modes[r] = float(mode)
            rows[r].append(np.r_[t, chis[r], np.asarray(u).ravel(), float(mode), float(lyap), float(lyap_dot),
                                 float(rho)])
        replan = False
        for r in range(R):
            if done[r]:
                continue
            for i in finder.seen(chis[r][:3], unclassified):
                measured[r][i] = t
                unclassified[i] = 0.0
                replan = True
            if not np.any(unclassified * mask[r] > 0.5):
                done[r] = True
        if k == n or all(done):
            break
        if replan:
            goals = [plan(c) for c in chis]
            for r in range(R):
                if not done[r]:
                    modes[r] = 0.0
                    act = unclassified * mask[r]
                    args[r] = (goals[r][0], goals[r][1], args[r][2], act, *args[r][4:7], 0.0, goals[r][2],
                               np.zeros(R - 1))
                    outs[r] = _plain_step(loop)(chis[r], dt, *args[r])
        for r in range(R):
            if not done[r]:
                chis[r] = np.asarray(outs[r][0]).ravel()
        t += dt
    return [(np.array(rows[r]), measured[r]) for r in range(R)]


def _assert_same(fast, reference):
    for tr, (rows, measured) in zip(fast, reference):
        got = np.column_stack([tr.t, tr.chi, tr.u, tr.mode, tr.lyap, tr.lyap_dot, tr.rho])
        assert got.shape == rows.shape
        np.testing.assert_allclose(got, rows, rtol=0, atol=1e-12)
        assert tr.measured == measured


def test_team_of_three_with_assignments_matches_per_robot_loop():
    """A treasure-hunt team (27 targets, 17 obstacles, repulsion (4.15), assigned targets,
    classification switching targets off and replanning the goals)."""
    scenario = draw_scenario(np.random.default_rng(3), 27, 17)
    loop = closed_loop_for(scenario.workspace, n_robots=3, params=IP_PARAMETERS)
    starts = list(scenario.starts)
    fast = simulate_team(loop, scenario.workspace, starts, 15.0, assigned=scenario.assigned)
    reference = reference_simulate_team(loop, scenario.workspace, starts, 15.0, assigned=scenario.assigned)
    assert sum(len(m) for _, m in reference) >= 2, "scenario should classify targets (replans)"
    assert any(np.any(rows[:, 7] > 0) for rows, _ in reference), "scenario should switch to (4.27)"
    _assert_same(fast, reference)


def test_single_robot_and_classical_team_match_per_robot_loop():
    rng = np.random.default_rng(5)
    ws = geo.random_workspace(rng, 15, 10)
    chi0 = np.r_[geo.free_configuration(rng, ws, geo.Robot()), 0.0]
    loop1 = closed_loop_for(ws)
    _assert_same([simulate(loop1, ws, chi0, 10.0)], reference_simulate_team(loop1, ws, [chi0], 10.0))
    starts = [np.r_[geo.free_configuration(rng, ws, geo.Robot()), 0.0] for _ in range(3)]
    loop3 = closed_loop_for(ws, n_robots=3, kind="classical")
    _assert_same(simulate_team(loop3, ws, starts, 10.0), reference_simulate_team(loop3, ws, starts, 10.0))


def _bitwise_same(fast, slow):
    assert len(fast) == len(slow)
    for a, b in zip(fast, slow):
        for name in ("t", "chi", "u", "mode", "lyap", "lyap_dot", "rho"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert a.measured == b.measured


def test_preallocated_loop_is_bitwise_the_stacking_loop(reference_simulation):
    """The time loop without per-step stacking and copies gives the same bits: a team with
    assignments and replans, a single robot stopping at its first measurement, and standing robots."""
    scenario = draw_scenario(np.random.default_rng(3), 27, 17)
    ws, starts = scenario.workspace, list(scenario.starts)
    loop3 = closed_loop_for(ws, n_robots=3, params=IP_PARAMETERS)
    _bitwise_same(simulate_team(loop3, ws, starts, 12.0, assigned=scenario.assigned),
                  reference_simulation.simulate_team(loop3, ws, starts, 12.0, assigned=scenario.assigned))
    loop1 = closed_loop_for(ws, params=IP_PARAMETERS)
    _bitwise_same([simulate(loop1, ws, starts[0], 15.0, stop_when_measured=True)],
                  reference_simulation.simulate_team(loop1, ws, [starts[0]], 15.0, stop_when_measured=True))
    standing = [starts[1][:2], starts[2][:2]]
    loop_standing = closed_loop_for(ws, n_robots=3, params=IP_PARAMETERS)
    _bitwise_same(simulate_team(loop_standing, ws, [starts[0]], 8.0, standing=standing),
                  reference_simulation.simulate_team(loop_standing, ws, [starts[0]], 8.0, standing=standing))
