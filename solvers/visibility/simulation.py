"""Closed-loop simulation of problem 3 (5.3): target, robot, sensors, EKF, controller.

Randomness: the target's process noise comes from its own stream (seeded by
``seed``), and step ``k``'s sensor noise from ``default_rng([seed, 1, k])``, so
different controllers run on the *same* target trajectory with the same noise
draws (common random numbers; the comparison in the studies is paired).

Our choices where 5.3 is silent (docs/deviations.md): the target starts at
rest at the origin (as printed) and is reflected at the walls of
``W = [-50, 50]^2``; the robot starts at ``(-gamma/2, 0)`` heading at the
target, the EKF's prior ``N(truth + e, P0)``, ``e ~ N(0, P0)``,
``P0 = 1e-4 I`` (1 cm, 0.01 rad, 1 cm/s); landmarks on a grid (``landmark_spacing``); ``steps`` = 300
(60 s).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from sensorplan.models.angles import wrap_angle
from sensorplan.models.tracking import (
    TrackingParameters, in_fov, landmark_grid, sample_odometry, sample_range_bearing, target_noise,
    target_transition)
from sensorplan.solvers.visibility.ekf import Belief, nees, predict, update
from sensorplan.solvers.visibility.controllers import Situation, situation_from_belief

# controller(situation, previous control, params) -> control (2,)
Controller = Callable[[Situation, np.ndarray, TrackingParameters], np.ndarray]


@dataclass(frozen=True)
class Run:
    """Trajectories of one closed-loop run (T steps).

    ``truth`` (T+1, 7), ``estimate`` (T+1, 7), ``std`` (T+1, 7) EKF standard
    deviations, ``controls`` (T, 2), ``detected`` (T,) bool (target measured at
    step k+1), ``nees`` (T,) posterior NEES.
    """

    truth: np.ndarray
    estimate: np.ndarray
    std: np.ndarray
    controls: np.ndarray
    detected: np.ndarray
    nees: np.ndarray

    @property
    def beta(self) -> float:
        """Detection percentage beta (5.3): detections / steps, in %."""
        return 100.0 * float(np.mean(self.detected))


def target_trajectory(steps: int, params: TrackingParameters, rng: np.random.Generator) -> np.ndarray:
    """Constant-velocity target (2.10), (5.8)-(5.9), from rest at 0, reflected at the walls; (T+1, 4)."""
    phi = target_transition(params.dt)
    noise = rng.multivariate_normal(np.zeros(4), target_noise(params.dt, params.sigma), size=steps)
    q = np.zeros((steps + 1, 4))
    for k in range(steps):
        nxt = phi @ q[k] + noise[k]
        for axis in (0, 1):
            if abs(nxt[axis]) > params.workspace:
                nxt[axis] = np.sign(nxt[axis]) * 2 * params.workspace - nxt[axis]
                nxt[axis + 2] = -nxt[axis + 2]
        q[k + 1] = nxt
    return q


def unicycle_step(q: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """The true robot's (2.11)-(2.12) step in numpy (the simulator's truth; the EKF uses the CasADi model)."""
    return np.array([q[0] + math.cos(q[2]) * dt * u[0], q[1] + math.sin(q[2]) * dt * u[0], q[2] + dt * u[1]])


def initial_belief(params: TrackingParameters, rng: np.random.Generator):
    """True initial joint state and the EKF's prior, whose mean is drawn from ``N(truth, P0)``."""
    robot = np.array([-0.5 * params.gamma, 0.0, 0.0])
    truth = np.concatenate([robot, np.zeros(4)])
    std = np.full(7, 1e-2)
    return truth, Belief(truth + std * rng.standard_normal(7), np.diag(std**2))


def simulate(controller: Controller, params: TrackingParameters = TrackingParameters(), steps: int = 300,
             seed: int = 0, landmark_spacing: float = 5.0) -> Run:
    """Run the closed loop for ``steps`` steps of ``params.dt``."""
    landmarks = landmark_grid(landmark_spacing, params.workspace) if landmark_spacing else np.zeros((0, 2))
    target = target_trajectory(steps, params, np.random.default_rng([seed, 0]))
    truth0, belief = initial_belief(params, np.random.default_rng([seed, 2]))
    robot = truth0[0:3].copy()
    truth = [truth0]
    estimates, stds = [belief.mean], [np.sqrt(np.diag(belief.cov))]
    controls, detected, nees_values = [], [], []
    u = np.zeros(2)
    for k in range(steps):
        rng = np.random.default_rng([seed, 1, k])
        u = np.asarray(controller(situation_from_belief(belief.mean, belief.cov, params), u, params), float)
        robot = unicycle_step(robot, u, params.dt)
        belief = predict(belief, sample_odometry(u, params.Q_r, rng), params)
        seen = bool(in_fov(robot, target[k + 1, 0:2], params.alpha, params.gamma)[0])
        z_target = sample_range_bearing(robot, target[k + 1, 0:2], params.R_t, rng)[0] if seen else None
        visible = landmarks[in_fov(robot, landmarks, params.alpha, params.gamma)] if len(landmarks) else landmarks
        z_landmarks = sample_range_bearing(robot, visible, params.R_t, rng) if len(visible) else np.zeros((0, 2))
        belief = update(belief, z_target, z_landmarks, visible, params)
        q_true = np.concatenate([robot, target[k + 1]])
        truth.append(q_true)
        estimates.append(belief.mean)
        stds.append(np.sqrt(np.diag(belief.cov)))
        controls.append(u)
        detected.append(seen)
        nees_values.append(nees(q_true, belief))
    truth = np.array(truth)
    truth[:, 2] = wrap_angle(truth[:, 2])
    return Run(truth, np.array(estimates), np.array(stds), np.array(controls), np.array(detected),
               np.array(nees_values))
