"""The treasure hunt of 5.1 (Tables 5.1-5.2, Fig. 5.4): three sensors classify targets.

Per run: a random workspace of the given densities, true target classes, an IR pass that
gives every target a prior ``p(theta)``, the information values ``V_i`` (4.8, nats) and one
GPR measurement level per target (drawn once, shared by all methods: common random numbers).
Each method drives three robots from the same random starts for ``horizon`` s; a target
whose C-target a robot enters (Def. 1) is measured and classified by Bayes' rule (2.3).
Metrics (5.1)-(5.3): ``N_c = N_GPR - N_IR``, ``D`` (total distance of the three robots, m)
and ``eta = 100 N_c / D``.

Sensor model. All of it is :mod:`sensorplan.models.sensors`: the discrete GPR model
(:func:`~sensorplan.models.sensors.gpr_sensor_model`; ``theta`` in {target, clutter}, soil
condition ``e`` in {dry, moist, wet} drawn from ``p(e)`` and known, 4 return levels), the
IR priors (:func:`~sensorplan.models.sensors.simulate_ir_priors`, classes drawn with base
rate 0.5), the posterior (2.3), ``V_i`` (4.8) and the metrics ``N_c``, ``D``, ``eta``.

Team and targets. Targets are assigned to the robot whose start is nearest (the text
mentions "assigned targets"): a robot is attracted only by its own unclassified targets,
but any robot whose FOV meets an unclassified target measures it (switched off for all).
IP and PF simulate the three robots together, each seeing the others as moving obstacles
(4.15) (:func:`~sensorplan.solvers.potential.controller.simulate_team`), in chunks of ``chunk`` s.
After a chunk an IP robot that is trapped (less than ``trap_tolerance`` m of progress in
4 s, far mode) escapes with the information roadmap, at most ``max_escapes`` times; during an
escape the other robots wait in place and repel the escaping robot's local planner and
sampling density through (4.15) (each robot keeps its own clock of ``horizon`` s). RRT, IRD and CD plan each robot
alone. The IP potential uses ``sigma = 60`` (:data:`IP_PARAMETERS`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sensorplan.models import geometry as geo
from sensorplan.models import sensors
from sensorplan.models.errors import InputError
from sensorplan.models.potential import PotentialParameters
from sensorplan.solvers.potential.controller import closed_loop_for, goals_from, simulate_team
from sensorplan.solvers.potential.roadmap import build_roadmap, is_trapped, sampling_grid
from sensorplan.solvers.potential.baselines.cell_decomposition import run_cell_decomposition
from sensorplan.solvers.potential.baselines.ird import run_ird
from sensorplan.solvers.potential.baselines.rrit import run_rrit

METHODS = ("IP", "RRT", "PF", "IRD", "CD")
N_ROBOTS = 3
GPR = sensors.gpr_sensor_model()
#: the potential (4.10) needs ``V_i > 0``; a target the IR pass made (nearly) certain keeps this much
V_FLOOR = 1e-3


@dataclass
class Classification:
    """Ground truth and beliefs of the ``M`` targets of one scenario.

    ``truth`` (M,) class indices (0 target, 1 clutter); ``prior`` (M, 2) IR beliefs;
    ``condition`` (M,) soil condition indices; ``z`` (M,) the GPR level each target returns
    when measured; ``values`` (M,) ``V_i`` (4.8) in nats (floored at :data:`V_FLOOR`).
    """

    truth: np.ndarray
    prior: np.ndarray
    condition: np.ndarray
    z: np.ndarray
    values: np.ndarray

    def beliefs(self, measured) -> np.ndarray:
        """Beliefs (M, 2) after measuring the targets in ``measured``: posterior (2.3) or IR prior."""
        out = self.prior.copy()
        idx = np.array(sorted(measured), dtype=int)
        if idx.size:
            out[idx] = sensors.posterior(self.prior[idx], self.z[idx], self.condition[idx], GPR)
        return out

    def performance(self, measured) -> int:
        """``N_c`` (5.1) after measuring the targets in ``measured``."""
        return sensors.classification_performance(self.truth, self.prior, self.beliefs(measured))


def draw_classification(rng: np.random.Generator, n_targets: int) -> Classification:
    """Classes (base rate 0.5), IR priors, conditions, GPR levels and ``V_i`` of ``n_targets`` targets."""
    truth = rng.integers(0, 2, n_targets)
    prior = sensors.simulate_ir_priors(truth, rng)
    condition = sensors.random_conditions(n_targets, GPR, rng)
    z = np.atleast_1d(sensors.sample_measurement(truth, condition, GPR, rng))
    values = np.atleast_1d(sensors.expected_information_value(prior, condition, GPR))
    return Classification(truth, prior, condition, z, np.maximum(values, V_FLOOR))


@dataclass
class Scenario:
    workspace: geo.Workspace
    classification: Classification
    starts: np.ndarray  # (3, 4)
    assigned: list


def draw_scenario(rng: np.random.Generator, n_targets: int, n_obstacles: int) -> Scenario:
    ws = geo.random_workspace(rng, n_targets, n_obstacles)
    cls = draw_classification(rng, n_targets)
    ws = geo.Workspace(ws.width, ws.height, ws.targets, ws.obstacles, cls.values)
    robot = geo.Robot()
    starts = np.array([np.r_[geo.free_configuration(rng, ws, robot), 0.0] for _ in range(N_ROBOTS)])
    centres = np.array([t.centroid.coords[0] for t in ws.targets])
    owner = np.argmin(np.linalg.norm(centres[:, None, :] - starts[None, :, :2], axis=2), axis=1)
    assigned = [np.flatnonzero(owner == r).tolist() for r in range(N_ROBOTS)]
    return Scenario(ws, cls, starts, assigned)


#: basin width sqrt(sigma V): with sigma = 300 (the single-target default) the basins of 15-40
#: targets with V up to 0.53 nats overlap so much that the product (4.10) flattens U everywhere
IP_PARAMETERS = PotentialParameters(sigma=60.0)


def run_potential_team(scenario: Scenario, horizon: float, kind: str, rng: np.random.Generator,
                       max_escapes: int = 3, chunk: float = 5.0, params: PotentialParameters = IP_PARAMETERS,
                       trap_tolerance: float = 1.0) -> tuple[dict, list, int]:
    """The team under the IP (``kind="information"``, with roadmap escapes) or PF controller.

    Returns ``(measured {target: time}, states [(n_r, 4)] per robot, escapes)``.
    """
    ws = scenario.workspace
    loop = closed_loop_for(ws, n_robots=N_ROBOTS, kind=kind, params=params)
    unclassified = np.ones(len(ws.targets))
    chis = [s.copy() for s in scenario.starts]
    clock = np.zeros(N_ROBOTS)
    states = [[c[None, :]] for c in chis]
    measured, escapes = {}, 0

    def pending(r):
        return clock[r] < horizon - 1e-9 and bool(np.any(unclassified[scenario.assigned[r]] > 0.5))

    while running := [r for r in range(N_ROBOTS) if pending(r)]:
        span = min(chunk, min(horizon - clock[r] for r in running))
        assigned = [scenario.assigned[r] if r in running else [] for r in range(N_ROBOTS)]
        trajectories = simulate_team(loop, ws, chis, t_final=span, active=unclassified, assigned=assigned)
        for r, tr in enumerate(trajectories):
            for i, ti in tr.measured.items():
                measured.setdefault(i, clock[r] + ti)
                unclassified[i] = 0.0
        for r in running:
            tr = trajectories[r]
            states[r].append(tr.chi[1:])
            chis[r] = tr.chi[-1].copy()
            clock[r] += span
            if (kind == "information" and escapes < max_escapes and pending(r)
                    and is_trapped(tr, tolerance=trap_tolerance)):
                escapes += 1
                mask = np.zeros(len(ws.targets))
                mask[scenario.assigned[r]] = unclassified[scenario.assigned[r]]
                xi, _ = goals_from(ws, loop.robot, chis[r][:2])
                others = np.array([chis[j][:2] for j in range(N_ROBOTS) if j != r])
                grid = sampling_grid(ws, chis[r], 12.0, xi, active=mask, params=loop.params, resolution=0.5,
                                        others=others)
                roadmap = build_roadmap(ws, chis[r], grid, rng, n_milestones=12, others=others)
                path = roadmap.escape_path()
                for a, b in zip(path[:-1], path[1:]):
                    leg = roadmap.edges.get((a, b)) or roadmap.edges[(b, a)]
                    clock[r] += leg.t[-1]
                    chis[r] = leg.chi[-1].copy()
                    states[r].append(leg.chi[1:])
    return measured, [np.vstack(s) for s in states], escapes


def run_method(scenario: Scenario, method: str, horizon: float, rng: np.random.Generator,
               paths: list | None = None) -> dict:
    """Metrics (5.1)-(5.3) of one method on one scenario (robot paths appended to ``paths``)."""
    escapes = 0
    if method in ("IP", "PF"):
        kind = "information" if method == "IP" else "classical"
        measured, states, escapes = run_potential_team(scenario, horizon, kind, rng)
    elif method in ("RRT", "IRD", "CD"):
        planner = {"RRT": run_rrit, "IRD": run_ird, "CD": run_cell_decomposition}[method]
        measured, states = {}, []
        for r in range(N_ROBOTS):
            m, s = planner(scenario.workspace, scenario.starts[r], scenario.assigned[r], horizon, rng)
            measured.update(m)
            states.append(s)
    else:
        raise InputError("method", f"unknown method {method!r}; use one of {METHODS}")
    if paths is not None:
        paths.extend(states)
    distance = sum(sensors.distance_travelled(s) for s in states if len(s) > 1)
    n_c = scenario.classification.performance(set(measured))
    # a team that never moved measured nothing, so N_c = 0 and eta's limit is 0
    eta = sensors.sensor_efficiency(n_c, distance) if distance > 0 else 0.0
    return {"N_c": n_c, "D": distance, "eta": eta, "measured": len(measured), "escapes": escapes}
