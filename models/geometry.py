"""Geometry of problem 1 (treasure hunt): workspace, targets, obstacles, robot, FOV.

Chapter 2 defines the C-target (Def. 1) ``CT_i = {q | S(q) ∩ T_i != ∅}`` and the
C-obstacle (Def. 2) ``CB_l = {q | A(q) ∩ B_l != ∅}`` for a robot with platform
geometry ``A`` and sensor field of view (FOV) ``S`` rigidly attached to it,
configuration ``q = [x, y, theta]`` (m, m, rad).

Fig. 2.3 (the sensor geometry of problem 1) is missing from the print, so this
module fixes it (see ``docs/deviations.md``, Chapter 2):

* the platform ``A`` is a disc of radius ``DEFAULT_ROBOT_RADIUS = 0.5`` m centred at
  ``(x, y)``;
* the FOV ``S`` is an isosceles trapezoid ahead of the robot, symmetric about the
  heading: near edge 0.5 m ahead (touching the disc) and 0.6 m wide, far edge
  2.0 m ahead and 1.6 m wide (a ground-penetrating-radar footprint).

Because ``A`` is a disc, every C-obstacle is independent of ``theta``:
``CB_l = (B_l ⊕ disc(r)) x [0, 2 pi)``, computed with a shapely buffer. A C-target
slice at fixed heading ``beta`` (``PT_i`` of Fig. 4.5) is the Minkowski sum
``T_i ⊕ (-R(beta) S)``; for convex targets and FOV it is the convex hull of the
pairwise vertex sums (exact). Its inscribed circle (centre ``xi_i``, radius
``r_i``) is the Chebyshev centre, an LP solved with :func:`scipy.optimize.linprog`.

Polygons are :class:`shapely.Polygon`; everything is in metres and radians.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import shapely
from scipy.optimize import linprog
from shapely import Point, Polygon, affinity
from shapely.ops import nearest_points
from shapely.validation import explain_validity

from sensorplan.models.errors import InputError

DEFAULT_ROBOT_RADIUS = 0.5
# FOV in the robot frame (x ahead, y left): trapezoid from 0.5 m to 2.0 m ahead.
DEFAULT_FOV = ((0.5, -0.3), (2.0, -0.8), (2.0, 0.8), (0.5, 0.3))


@dataclass(frozen=True)
class Robot:
    """A disc robot with a polygonal FOV rigidly attached ahead of it (Fig. 2.3, ours).

    Attributes
    ----------
    radius : float
        Radius of the platform disc ``A`` (m).
    fov : tuple of (float, float)
        Vertices of the convex FOV ``S`` in the robot frame (m), counter-clockwise.
    """

    radius: float = DEFAULT_ROBOT_RADIUS
    fov: tuple = DEFAULT_FOV

    def __post_init__(self):
        if not self.radius > 0:
            raise InputError("radius", f"robot radius must be positive, got {self.radius}")
        if not Polygon(self.fov).is_valid or Polygon(self.fov).area <= 0:
            raise InputError("fov", "FOV vertices must form a valid polygon")

    def platform(self, q) -> Polygon:
        """``A(q)``: the disc occupied by the platform at configuration ``q``."""
        return Point(q[0], q[1]).buffer(self.radius, quad_segs=32)

    def fov_polygon(self, q) -> Polygon:
        """``S(q)``: the FOV placed at configuration ``q = [x, y, theta]``.

        The coordinates are computed as shapely's ``affinity.rotate`` (about the origin) and
        ``affinity.translate`` compute them, the same scalar ``math`` cosine and sine and the same
        numpy operations in the same order, without the cost of two geometry round trips.
        """
        cosp, sinp = math.cos(q[2]), math.sin(q[2])
        if abs(cosp) < 2.5e-16:  # shapely's rounding of the rotation matrix
            cosp = 0.0
        if abs(sinp) < 2.5e-16:
            sinp = 0.0
        x, y = self._fov_ring.T
        # rotate: x' = a x + b y + xoff about the origin (0, 0), whose offsets are 0.0
        xr = cosp * x + -sinp * y + (0.0 - 0.0 * cosp + 0.0 * sinp)
        yr = sinp * x + cosp * y + (0.0 - 0.0 * sinp - 0.0 * cosp)
        # translate: the identity matrix and the offset q[:2]
        return shapely.polygons(np.stack([1.0 * xr + 0.0 * yr + q[0], 0.0 * xr + 1.0 * yr + q[1]]).T)

    @cached_property
    def _fov_ring(self) -> np.ndarray:
        """The closed ring of the FOV's vertices (5, 2), as ``Polygon(fov).exterior.coords``."""
        return shapely.get_coordinates(Polygon(self.fov).exterior)

    @cached_property
    def fov_array(self) -> np.ndarray:
        """The FOV's vertices (n, 2) in the robot frame (m)."""
        return np.asarray(self.fov, dtype=float)


@dataclass(frozen=True)
class Workspace:
    """A rectangular workspace ``W = [0, width] x [0, height]`` with targets and obstacles.

    Attributes
    ----------
    width, height : float
        Size of the workspace (m).
    targets : tuple of Polygon
        Convex target geometries ``T_i``.
    obstacles : tuple of Polygon
        Obstacle geometries ``B_l`` (any simple polygon).
    values : ndarray (M,)
        Information values ``V_i`` (4.8) of the targets (nats), default all 1.
    """

    width: float
    height: float
    targets: tuple = ()
    obstacles: tuple = ()
    values: np.ndarray = field(default=None)

    def __post_init__(self):
        if not (self.width > 0 and self.height > 0 and np.isfinite(self.width) and np.isfinite(self.height)):
            raise InputError("workspace", f"width and height must be positive and finite, "
                                          f"got {self.width} x {self.height}")
        values = np.ones(len(self.targets)) if self.values is None else np.asarray(self.values, float)
        if values.shape != (len(self.targets),):
            raise InputError("values", f"need one value per target ({len(self.targets)}), got {values.shape}")
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "targets", tuple(self.targets))
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        _check_shapes("targets", self.targets)
        _check_shapes("obstacles", self.obstacles)
        _check_targets_reachable(self)

    @property
    def bounds(self) -> Polygon:
        return shapely.box(0.0, 0.0, self.width, self.height)

    @cached_property
    def obstacle_array(self) -> np.ndarray:
        """The obstacles as a numpy object array (for shapely's vectorised predicates)."""
        return np.array(self.obstacles, dtype=object).reshape(-1)

    def shrunk_bounds(self, margin: float) -> Polygon:
        """``W`` shrunk by ``margin`` m (the positions a disc of radius ``margin`` can take),
        computed once per margin: a workspace is immutable."""
        cache = self._shrunk_cache
        if margin not in cache:
            cache[margin] = self.bounds.buffer(-margin)
        return cache[margin]

    @cached_property
    def _shrunk_cache(self) -> dict:
        return {}

    def c_obstacles(self, radius: float) -> np.ndarray:
        """The C-obstacles (Def. 2) of a disc of ``radius`` m (object array, one per obstacle; the
        buffers of :func:`c_obstacle`), computed once per radius: a workspace is immutable."""
        cache = self._c_obstacle_cache
        if radius not in cache:
            cache[radius] = shapely.buffer(self.obstacle_array, radius, quad_segs=32)
        return cache[radius]

    @cached_property
    def _c_obstacle_cache(self) -> dict:
        return {}

    @cached_property
    def target_array(self) -> np.ndarray:
        """The targets as a numpy object array (for shapely's vectorised predicates)."""
        return np.array(self.targets, dtype=object).reshape(-1)

    @cached_property
    def target_circles(self) -> tuple[np.ndarray, np.ndarray]:
        """Centroids (M, 2) and radii (M,) of the centroid-centred circles enclosing the targets
        (a distance prefilter: a polygon is farther than ``|x - c| - r`` from ``x``)."""
        return enclosing_circles(self.targets)

    @cached_property
    def obstacle_circles(self) -> tuple[np.ndarray, np.ndarray]:
        """The circles of :attr:`target_circles` for the obstacles."""
        return enclosing_circles(self.obstacles)


def enclosing_circles(polygons) -> tuple[np.ndarray, np.ndarray]:
    """Centroids (n, 2) and the radii (n,) of the centroid-centred circles enclosing ``polygons``."""
    centres = np.array([p.centroid.coords[0] for p in polygons]).reshape(-1, 2)
    radii = np.array([np.max(np.linalg.norm(np.asarray(p.exterior.coords) - c, axis=1))
                      for p, c in zip(polygons, centres)])
    return centres, radii


def _check_shapes(field: str, shapes) -> None:
    """Every shape is a non-empty, valid (not self-intersecting) polygon of positive area."""
    for k, shape in enumerate(shapes):
        if not isinstance(shape, shapely.Geometry) or shape.geom_type not in ("Polygon", "MultiPolygon"):
            raise InputError(field, f"{field[:-1]} {k + 1} is not a shapely Polygon: {type(shape).__name__}")
        if shape.is_empty or shape.area <= 0.0:
            raise InputError(field, f"{field[:-1]} {k + 1} is empty or has zero area")
        if not shape.is_valid:
            raise InputError(field, f"{field[:-1]} {k + 1} is not a simple polygon "
                                    f"({explain_validity(shape)})")


def _check_targets_reachable(workspace: "Workspace") -> None:
    """No target lies outside ``W`` or inside (covered by) a single obstacle."""
    if not workspace.targets:
        return
    targets = np.asarray(workspace.targets, dtype=object)
    outside = ~shapely.intersects(workspace.bounds, targets)
    if outside.any():
        k = int(np.flatnonzero(outside)[0])
        raise InputError("targets", f"target {k + 1} lies outside the {workspace.width} x {workspace.height} m "
                                    "workspace")
    if workspace.obstacles:
        obstacles = np.asarray(workspace.obstacles, dtype=object)
        covered = shapely.covers(obstacles[:, None], targets[None, :])
        if covered.any():
            l, k = (int(i[0]) for i in np.nonzero(covered))
            raise InputError("targets", f"target {k + 1} lies inside obstacle {l + 1}: it can never be sensed")


def c_obstacle(obstacle: Polygon, robot: Robot) -> Polygon:
    """The ``theta``-slice of the C-obstacle (Def. 2) of a disc robot: ``B ⊕ disc(r)``."""
    return obstacle.buffer(robot.radius, quad_segs=32)


def in_c_obstacle(q, obstacle: Polygon, robot: Robot) -> bool:
    """Def. 2 for a disc: ``A(q) ∩ B != ∅`` iff the distance from ``(x, y)`` to ``B`` is <= r."""
    return bool(obstacle.distance(Point(q[0], q[1])) <= robot.radius)


def in_c_target(q, target: Polygon, robot: Robot) -> bool:
    """Def. 1 by direct intersection: ``q`` is in ``CT_i`` iff ``S(q) ∩ T_i != ∅``."""
    return bool(robot.fov_polygon(q).intersects(target))


def c_target_slice(target: Polygon, robot: Robot, beta: float) -> Polygon:
    """``PT_i``: the slice of the C-target (Def. 1) at heading ``beta`` (Fig. 4.5).

    ``{x | S([x, beta]) ∩ T != ∅} = T ⊕ (-R(beta) S)``, the convex hull of the
    pairwise vertex differences (exact for convex ``T`` and ``S``).
    """
    c, s = np.cos(beta), np.sin(beta)
    fov = robot.fov_array @ np.array([[c, s], [-s, c]])
    tv = np.asarray(target.convex_hull.exterior.coords)[:-1]
    sums = (tv[:, None, :] - fov[None, :, :]).reshape(-1, 2)
    return shapely.MultiPoint(sums).convex_hull


def inscribed_circle(polygon: Polygon) -> tuple[np.ndarray, float]:
    """Largest circle inside a convex polygon (Chebyshev centre, an LP): ``(xi, r)``.

    Maximise ``r`` subject to ``n_k . xi + r <= c_k`` for each edge with outward unit
    normal ``n_k`` (Fig. 4.5).
    """
    hull = shapely.orient_polygons(polygon.convex_hull)
    v = np.asarray(hull.exterior.coords)
    edges = np.diff(v, axis=0)
    normals = np.column_stack([edges[:, 1], -edges[:, 0]])  # outward for CCW orientation
    length = np.linalg.norm(normals, axis=1)
    keep = length > 1e-12
    normals = normals[keep] / length[keep, None]
    offsets = np.einsum("ij,ij->i", normals, v[:-1][keep])
    res = linprog(c=[0.0, 0.0, -1.0], A_ub=np.column_stack([normals, np.ones(len(normals))]),
                  b_ub=offsets, bounds=[(None, None), (None, None), (0.0, None)], method="highs")
    if not res.success:
        raise InputError("polygon", f"no inscribed circle: {res.message}")
    return res.x[:2], float(res.x[2])


def goal_heading(x, target: Polygon) -> float:
    """``beta_i``: angle of ``h_i`` (4.20), the vector from ``x`` to the closest point of ``T_i``."""
    p = Point(x[0], x[1])
    if target.contains(p):
        c = target.centroid
        return float(np.arctan2(c.y - x[1], c.x - x[0]))
    near = nearest_points(target, p)[0]
    return float(np.arctan2(near.y - x[1], near.x - x[0]))


@dataclass(frozen=True)
class TargetGoal:
    """Goal of the switched controller for one target (Fig. 4.3, 4.5).

    ``beta`` is the goal heading, ``xi`` and ``radius`` the inscribed circle of
    the slice ``PT_i`` at ``beta``.
    """

    beta: float
    xi: np.ndarray
    radius: float
    slice: Polygon


def target_goal(target: Polygon, robot: Robot, x_from, workspace: Workspace | None = None,
                ) -> TargetGoal:
    """Goal heading and inscribed circle of ``target`` seen from position ``x_from``.

    ``beta`` is the angle of ``h_i`` (4.20) from ``x_from``; the slice ``PT_i`` is
    clipped to the free space (outside every C-obstacle, inside ``W``) when a
    workspace is given, so ``xi`` is collision-free.
    """
    beta = goal_heading(x_from, target)
    piece = c_target_slice(target, robot, beta)
    if workspace is not None:
        free = piece.intersection(workspace.shrunk_bounds(robot.radius))
        near = shapely.distance(workspace.obstacle_array, piece) <= robot.radius
        for blocked in workspace.c_obstacles(robot.radius)[near]:
            free = free.difference(blocked)
        if not free.is_empty and free.area > 1e-6:
            piece = max(getattr(free, "geoms", [free]), key=lambda g: g.area)
            # the free part may be non-convex: use the pole of inaccessibility
            circle = shapely.maximum_inscribed_circle(piece, tolerance=1e-3)
            centre = np.asarray(circle.coords[0])
            return TargetGoal(beta, centre, float(circle.length), piece)
    centre, radius = inscribed_circle(piece)
    return TargetGoal(beta, centre, radius, piece)


def dilation_scale(slice_: Polygon, xi, radius: float, margin: float) -> float:
    """Scale factor ``delta_r`` (4.26) of the geometric dilatation of a C-target slice.

    ``delta_r = (r_i - C) / max_{x in PT_i} ||x - xi_i||`` with ``C in (0, r_i)`` chosen by the
    user. The print's denominator is ``max ||h_i||``; read as the radius of ``PT_i`` about
    ``xi_i`` (``docs/deviations.md``, Chapter 4.4), it makes ``CT'_i`` lie inside the disc of
    radius ``r_i - C`` about ``xi_i``, hence inside the inscribed circle and ``PT_i``.

    Parameters
    ----------
    slice_ : Polygon
        ``PT_i``, the C-target slice at the goal heading (m).
    xi : array_like, shape (2,)
        Centre ``xi_i`` of its inscribed circle (m).
    radius : float
        Radius ``r_i`` of the inscribed circle (m).
    margin : float
        ``C`` (m), ``0 < C < r_i``.
    """
    if not 0.0 < margin < radius:
        raise InputError("margin", f"C must lie in (0, r_i) = (0, {radius:.4g}), got {margin}")
    extent = float(np.max(np.linalg.norm(shapely.get_coordinates(slice_) - np.asarray(xi, float), axis=1)))
    return (radius - margin) / extent


def dilated_c_target(goal: TargetGoal, margin: float) -> Polygon:
    """Slice of the dilated C-target ``CT'_i`` (4.25): ``{delta_r (x' - xi_i) + xi_i, x' in PT_i}``.

    The homothety of ``PT_i`` about ``xi_i`` with the ratio ``delta_r`` of (4.26) (a shrinking:
    ``delta_r < 1``), by :func:`shapely.affinity.scale`. ``theta`` is free in (4.25), so the
    set in ``q`` is this slice times ``[0, 2 pi)``. ``margin`` is ``C`` (m).
    """
    delta = dilation_scale(goal.slice, goal.xi, goal.radius, margin)
    return affinity.scale(goal.slice, delta, delta, origin=(float(goal.xi[0]), float(goal.xi[1])))


# ---------------------------------------------------------------------------
# random workspaces (5.1)
# ---------------------------------------------------------------------------

def random_convex_polygon(rng: np.random.Generator, centre, size: float, n_vertices: int = 6) -> Polygon:
    """A random convex polygon of diameter about ``size`` (m) around ``centre``."""
    angles = np.sort(rng.uniform(0.0, 2 * np.pi, n_vertices))
    radii = size / 2 * rng.uniform(0.6, 1.0, n_vertices)
    pts = np.column_stack([centre[0] + radii * np.cos(angles), centre[1] + radii * np.sin(angles)])
    return shapely.MultiPoint(pts).convex_hull


DENSITIES = {"low": {"targets": 15, "obstacles": 10},
             "medium": {"targets": 27, "obstacles": 17},
             "high": {"targets": 40, "obstacles": 24}}


def random_workspace(rng: np.random.Generator, n_targets: int, n_obstacles: int, width: float = 60.0,
                     height: float = 60.0, target_size=(1.0, 2.0), obstacle_size=(3.0, 7.0),
                     clearance: float = 1.5, value_range=(0.05, 0.5), max_tries: int = 20000) -> Workspace:
    """Random workspace with ``n_targets`` convex targets and ``n_obstacles`` convex obstacles (5.1).

    Shapes are placed by rejection so that no two overlap and every pair keeps
    ``clearance`` (m) of free space; information values are uniform on
    ``value_range``. The dissertation's densities are :data:`DENSITIES`
    (M = 15, 27, 40 targets; N = 10, 17, 24 obstacles).
    """
    n_targets = int(n_targets)
    n_obstacles = int(n_obstacles)
    if n_targets < 0 or n_obstacles < 0:
        raise InputError("density", "numbers of targets and obstacles must be >= 0")
    if max(target_size[1], obstacle_size[1]) * 2 >= min(width, height):
        raise InputError("workspace", f"{width} x {height} m is too small for the shapes")
    placed: list[Polygon] = []
    obstacles, targets = [], []
    tries = 0
    for kind, count, size in (("obstacle", n_obstacles, obstacle_size), ("target", n_targets, target_size)):
        while (len(obstacles) if kind == "obstacle" else len(targets)) < count:
            tries += 1
            if tries > max_tries:
                raise InputError("density", f"could not place {count} {kind}s in {width} x {height} m")
            d = rng.uniform(*size)
            centre = rng.uniform([d, d], [width - d, height - d])
            poly = random_convex_polygon(rng, centre, d)
            if any(poly.distance(other) < clearance for other in placed):
                continue
            placed.append(poly)
            (obstacles if kind == "obstacle" else targets).append(poly)
    values = rng.uniform(*value_range, n_targets)
    return Workspace(width, height, tuple(targets), tuple(obstacles), values)


def free_configuration(rng: np.random.Generator, workspace: Workspace, robot: Robot, margin: float = 0.3,
                       max_tries: int = 10000) -> np.ndarray:
    """A uniformly random collision-free configuration ``[x, y, theta]`` outside every C-target."""
    r = robot.radius + margin
    for _ in range(max_tries):
        q = np.array([rng.uniform(r, workspace.width - r), rng.uniform(r, workspace.height - r),
                      rng.uniform(-np.pi, np.pi)])
        p = Point(q[0], q[1])
        if all(o.distance(p) > r for o in workspace.obstacles) and \
                all(t.distance(p) > r for t in workspace.targets):
            return q
    raise InputError("workspace", "no free configuration found")
