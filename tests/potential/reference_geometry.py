"""Slow references of the treasure hunt's geometry kernels, as they were before the fast
versions: the FOV placed by shapely's affinity transforms, one intersects per candidate
target, and each C-obstacle buffered where it is needed. The tests compare the fast kernels
with these bit for bit."""
import numpy as np
from shapely import Polygon, affinity

from sensorplan.models.geometry import c_obstacle


def fov_polygon(robot, q):
    turned = affinity.rotate(Polygon(robot.fov), q[2], origin=(0.0, 0.0), use_radians=True)
    return affinity.translate(turned, q[0], q[1])


def seen_among(finder, q, active, near):
    if not near.any():
        return []
    cand = np.flatnonzero(near & (np.asarray(active) > 0.5))
    return [int(i) for i in cand if fov_polygon(finder.robot, q).intersects(finder.targets[i])]


def c_obstacles(workspace, robot):
    return [c_obstacle(o, robot) for o in workspace.obstacles]
