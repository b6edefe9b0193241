"""Workspaces of the IP experiments of 5.1 (Figs 5.1-5.3) and seeded random starts.

The print gives no coordinates; the layouts below reproduce the described situations:
a single target (Fig. 5.2), a narrow passage between two obstacles with two robots and
two targets on opposite sides (Fig. 5.1), and one concave (U-shaped) obstacle with two
equal targets above and below it (Fig. 5.3).
"""
from __future__ import annotations

import numpy as np
import shapely
from shapely import Polygon

from sensorplan.models.geometry import Workspace, random_convex_polygon


def single_target(rng: np.random.Generator, value: float = 0.2, size: float = 50.0) -> Workspace:
    """One random convex target of diameter 1.5 m at the centre, no obstacles (Fig. 5.2)."""
    target = random_convex_polygon(rng, (size / 2, size / 2), 1.5)
    return Workspace(size, size, (target,), (), np.array([value]))


def start_around(rng: np.random.Generator, centre, r_min: float = 5.0, r_max: float = 15.0) -> np.ndarray:
    """A random start state ``[x, y, theta, 0]`` at distance ``[r_min, r_max]`` from ``centre``."""
    ang = rng.uniform(-np.pi, np.pi)
    r = rng.uniform(r_min, r_max)
    return np.array([centre[0] + r * np.cos(ang), centre[1] + r * np.sin(ang), rng.uniform(-np.pi, np.pi), 0.0])


def narrow_passage(gap: float = 6.0) -> tuple[Workspace, np.ndarray]:
    """Two obstacles leaving a passage of width ``gap`` (m); two targets on opposite sides.

    Returns the workspace and the two start states; robot ``r`` is assigned target ``1 - r``,
    so the robots meet inside the passage (Fig. 5.1).
    """
    w, h = 40.0, 20.0
    lower = shapely.box(18.0, 0.0, 22.0, h / 2 - gap / 2)
    upper = shapely.box(18.0, h / 2 + gap / 2, 22.0, h)
    targets = (shapely.box(5.0, 9.2, 6.6, 10.8), shapely.box(33.4, 9.2, 35.0, 10.8))
    ws = Workspace(w, h, targets, (lower, upper), np.array([0.3, 0.3]))
    starts = np.array([[31.0, 11.0, np.pi, 0.0], [9.0, 9.0, 0.0, 0.0]])
    return ws, starts


def concave_obstacle(v1: float = 0.2, v2: float = 0.1) -> tuple[Workspace, np.ndarray]:
    """A U-shaped obstacle open to the left with targets T1 above (V1) and T2 below (V2).

    The robot starts inside the U, a local minimum of the potential (Fig. 5.3).
    """
    w, h = 40.0, 40.0
    u_shape = Polygon([(14, 12), (26, 12), (26, 28), (14, 28), (14, 25), (23, 25), (23, 15), (14, 15)])
    t1 = shapely.box(19.2, 33.2, 20.8, 34.8)
    t2 = shapely.box(19.2, 5.2, 20.8, 6.8)
    ws = Workspace(w, h, (t1, t2), (u_shape,), np.array([v1, v2]))
    start = np.array([19.0, 20.0, 0.0, 0.0])
    return ws, start


def two_traps(value: float = 0.5) -> tuple[Workspace, np.ndarray]:
    """Two local minima of unequal depth in front of one target (second scene of ``ip-roadmap``).

    A 3 m plate 4 m before the target makes a shallow trap A (the robot starts just before
    it); a deep U-shaped obstacle open to the left, 6 m further from the target, makes trap B.
    From A most milestones of (4.29) lead to the target, from B a larger share leads back to a
    trap: the rows of ``B`` (4.40) have unequal sums and the bound (4.41) is strict. ``value``
    0.5 keeps ``U`` from flattening over the 24 m sampling region.
    """
    u_shape = Polygon([(20, 11), (34, 11), (34, 29), (20, 29), (20, 27), (32, 27), (32, 13), (20, 13)])
    plate = shapely.box(38.5, 18.5, 39.5, 21.5)
    target = shapely.box(43.2, 19.2, 44.8, 20.8)
    ws = Workspace(50.0, 40.0, (target,), (u_shape, plate), np.array([value]))
    return ws, np.array([36.0, 20.5, 0.0, 0.0])
