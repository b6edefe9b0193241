"""One robot driving legs to waypoints with the switched controller, measuring what it sees.

Shared by the baselines that plan waypoints and use the switched IP controller
(4.20)-(4.27) as their local planner: RRIT (4.5)-(4.7) and IRD (4.1)-(4.4).
"""
from __future__ import annotations

import numpy as np

from sensorplan.models.angles import wrap_angle
from sensorplan.models.geometry import Workspace
from sensorplan.solvers.potential.controller import TargetFinder, simulate
from sensorplan.solvers.potential.roadmap import local_planner


class WaypointRobot:
    """Mission state of one robot: pose, clock, visited states and measured targets.

    Parameters
    ----------
    workspace : Workspace
    chi0 : array_like, shape (4,)
        Initial state ``[x, y, theta, v]``.
    assigned : iterable of int
        Targets this robot is to measure.
    dt : float
        Control period of the switched controller, s.
    """

    def __init__(self, workspace: Workspace, chi0, assigned, dt: float = 0.05):
        self.planner = local_planner(workspace)
        self.finder = TargetFinder(workspace, self.planner.robot)
        # the controller is driven to a single goal: a one-target workspace with the same obstacles
        self._single_goal = Workspace(workspace.width, workspace.height, workspace.targets[:1],
                                      workspace.obstacles, np.array([0.3]))
        self.unclassified = np.zeros(len(workspace.targets))
        self.unclassified[list(assigned)] = 1.0
        self.chi = np.asarray(chi0, float)
        self.states = [self.chi.copy()]
        self.measured: dict = {}
        self.t = 0.0
        self.dt = dt
        self.heading_tolerance = 0.05

    def drive(self, goal_xy, heading: float, t_max: float, settle: bool = False) -> bool:
        """Drive towards ``goal_xy`` with final heading ``heading`` for at most ``t_max`` s.

        The leg ends when the controller switches to its heading mode (4.27) (the goal
        cylinder is reached) or at ``t_max``; with ``settle`` it goes on in that mode
        until the heading is within ``heading_tolerance`` rad of ``heading`` (the pose of
        the goal C-target). Targets whose C-target is entered on the way are measured
        (time stamped). Returns whether the leg ended at its goal (not at ``t_max``).
        """
        leg = simulate(self.planner, self._single_goal, self.chi, t_final=t_max, dt=self.dt,
                       xi=np.asarray(goal_xy, float), beta=np.array([heading]), measure=False,
                       stop_when_near=not settle)  # the leg ends at its first near step unless it settles
        arrived = leg.mode > 0
        if settle:
            arrived &= np.abs(wrap_angle(leg.chi[:, 2] - heading)) <= self.heading_tolerance
        end = np.flatnonzero(arrived)
        stop = int(end[0]) if end.size else len(leg.t) - 1
        near = self.finder.near(leg.chi[1:stop + 1, :2])  # the distance prefilter of every step at once
        for j in range(1, stop + 1):
            for i in self.finder.seen_among(leg.chi[j, :3], self.unclassified, near[j - 1]):
                self.measured[i] = self.t + leg.t[j]
                self.unclassified[i] = 0.0
        self.states.extend(leg.chi[1:stop + 1])
        self.t += max(leg.t[stop], self.dt)
        self.chi = leg.chi[stop].copy()
        return bool(end.size)

    def result(self) -> tuple[dict, np.ndarray]:
        """``(measured {target: time}, states (n, 4))``."""
        return self.measured, np.array(self.states)
