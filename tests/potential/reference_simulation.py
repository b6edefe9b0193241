"""Slow reference of the closed-loop simulation: ``simulate_team``'s time loop as it was before
the preallocated loop (records stacked per step, every output copied, obstacle slots rewritten
every step). The tests and ``benchmarks/bench_kernels.py`` compare the two bit for bit."""
import numpy as np

from sensorplan.models.errors import InputError
from sensorplan.solvers.potential.controller import (
    ObstacleSlots, TargetFinder, TeamStepper, _centres_headings, _trajectory, pack_dilated, pack_points,
    yield_clearances)
from sensorplan.models.geometry import target_goal


def simulate_team(loop, workspace, chi0s, t_final=20.0, dt=0.05, xi=None, beta=None, active=None, measure=True,
                  stop_when_measured=False, assigned=None, yield_clearance=0.0, standing=None):
    robot = loop.robot
    if dt <= 0 or t_final <= 0:
        raise InputError("dt", "time step and horizon must be positive")
    R = len(chi0s)
    standing = np.zeros((0, 2)) if standing is None else np.asarray(standing, float).reshape(-1, 2)
    chis = [np.asarray(c, float).copy() for c in chi0s]
    M = loop.n_targets
    nd = loop.n_dilated

    def plan(c):
        found = [target_goal(t, robot, c[:2], workspace) for t in workspace.targets]
        return (*_centres_headings(found), pack_dilated(found, loop.gains, nd))

    if xi is None:
        goals = [plan(c) for c in chis]
    else:
        goals = [(np.asarray(x, float), np.asarray(b, float), pack_points(x, nd)) for x, b in zip(xi, beta)]
    moving, R = R, R + len(standing)
    chis = np.array(chis + [np.r_[x, 0.0, 0.0] for x in standing])
    goals += [goals[0]] * len(standing)
    unclassified = np.ones(M) if active is None else np.asarray(active, float).copy()
    mask = np.array([np.ones(M) if assigned is None else np.isin(np.arange(M), assigned[r]).astype(float)
                     for r in range(moving)] + [np.zeros(M)] * len(standing))
    slots = [ObstacleSlots(workspace, loop) for _ in range(R)]
    finder = TargetFinder(workspace, robot)
    team = TeamStepper(loop)
    team.dt[:] = dt
    team.V[:] = workspace.values
    team.size[:] = (workspace.width, workspace.height)
    for r in range(R):
        team.xi[r], team.beta[r], team.dilated[r] = goals[r]
        team.clearance[r] = yield_clearances(r, R, yield_clearance)
    n = int(round(t_final / dt))
    records, alive = [], []
    measured = [{} for _ in range(R)]
    done = np.arange(R) >= moving
    t = 0.0
    for k in range(n + 1):
        team.chi[:] = chis
        team.active[:] = unclassified * mask
        for r in range(R):
            team.slots[r] = slots[r].near(chis[r])
        chi_next, u, mode, lyap, lyap_dot, rho = team()
        records.append(np.hstack([np.full((R, 1), t), chis, u, mode, lyap, lyap_dot, rho]))
        alive.append(~done)
        team.was_near[:] = np.where(done[:, None], team.was_near, mode)
        replan = False
        if measure:
            for r in np.flatnonzero(~done):
                for i in finder.seen(chis[r][:3], unclassified):
                    measured[r][i] = t
                    unclassified[i] = 0.0
                    replan = True
                    if stop_when_measured:
                        done[r] = True
                if not np.any(unclassified * mask[r] > 0.5):
                    done[r] = True
        if k == n or done.all():
            break
        if replan:
            for r in np.flatnonzero(~done):
                goals[r] = plan(chis[r])
                team.xi[r], team.beta[r], team.dilated[r] = goals[r]
                team.was_near[r] = 0.0
            team.active[:] = unclassified * mask
            chi_next = team()[0]
        chis = np.where(done[:, None], chis, chi_next)
        t += dt
    records, alive = np.array(records), np.array(alive)
    return [_trajectory(records[alive[:, r], r], measured[r]) for r in range(moving)]
