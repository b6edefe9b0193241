"""``sensorplan solve unicycle``: minimum-time start -> goal motion of the second-order unicycle.

Obstacles are polygons, given as ``--obstacle "x1,y1;x2,y2;x3,y3"`` (repeatable)
or as a JSON file ``--obstacles FILE`` holding a list of corner lists
``[[[x1, y1], [x2, y2], ...], ...]``.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from sensorplan.models import unicycle
from sensorplan.models.errors import InputError
from sensorplan.models.validation import parse_vector, positive_int
from sensorplan.ocp.unicycle import N_DEFAULT, exact_clearance, solve_min_time

HELP = "minimum-time path of the second-order unicycle (2.4) from a start to a goal pose under the bounds of 5.1"

#: Limits that keep one solve within a few GB: the NLP grows with intervals x obstacle corners.
MAX_INTERVALS = 2_000
MAX_CORNERS = 200
MAX_FILE_BYTES = 16 * 2**20

DEFAULT_START = "0,0,0"
DEFAULT_GOAL = f"10,5,{math.pi / 2:.6f}"


def add_arguments(parser) -> None:
    parser.add_argument("--start", default=DEFAULT_START, metavar="X,Y,THETA",
                        help=f"start pose in m, m, rad, at rest (default {DEFAULT_START})")
    parser.add_argument("--goal", default=DEFAULT_GOAL, metavar="X,Y,THETA",
                        help=f"goal pose in m, m, rad, at rest (default {DEFAULT_GOAL})")
    parser.add_argument("--obstacle", action="append", default=[], metavar="X1,Y1;X2,Y2;...",
                        help="polygonal obstacle by its corners (repeatable)")
    parser.add_argument("--obstacles", metavar="FILE", help="JSON file with a list of polygons (corner lists)")
    parser.add_argument("--clearance", type=float, default=0.0, help="distance to keep from obstacles along the whole path (m)")
    parser.add_argument("--intervals", default=N_DEFAULT, metavar="N", help=f"control intervals (default {N_DEFAULT})")


def _polygon(field: str, text: str) -> list:
    corners = [parse_vector(field, corner, length=2) for corner in str(text).split(";") if corner.strip()]
    if len(corners) < 3:
        raise InputError(field, f"expected at least 3 corners 'x1,y1;x2,y2;x3,y3', got {text!r}")
    _check_simple(field, corners, text)
    return corners


def _check_simple(field: str, corners, shown) -> None:
    """Reject self-intersecting or zero-area polygons (shapely validity)."""
    from shapely.geometry import Polygon
    from shapely.validation import explain_validity

    shape = Polygon(corners)
    if not shape.is_valid or shape.area <= 0.0:
        why = explain_validity(shape) if not shape.is_valid else "zero area"
        raise InputError(field, f"polygon {shown!r} is not simple ({why})")


def _obstacles(args) -> list:
    for text in args.obstacle:
        _check_corners("--obstacle", str(text).count(";") + 1)
    polygons = [_polygon("--obstacle", text) for text in args.obstacle]
    if args.obstacles:
        polygons.extend(_obstacle_file(args.obstacles))
    _check_corners("--obstacle/--obstacles", sum(len(p) for p in polygons))
    return polygons


def _check_corners(field: str, count: int) -> None:
    if count > MAX_CORNERS:
        raise InputError(field, f"{count} obstacle corners in all; at most {MAX_CORNERS} are accepted "
                                "(the NLP grows with intervals x corners: simplify the polygons)")


def _obstacle_file(path) -> list:
    try:
        size = Path(path).stat().st_size
        if size > MAX_FILE_BYTES:
            raise InputError("--obstacles", f"{path} is {size} bytes; at most {MAX_FILE_BYTES} are read")
        with open(path, encoding="utf-8") as handle:
            data = json.load(handle)
    except (OSError, ValueError, RecursionError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc).splitlines()[0][:120] \
            if str(exc) else type(exc).__name__
        raise InputError("--obstacles", f"cannot read {path!r}: {reason}") from None
    if isinstance(data, dict):
        data = data.get("obstacles")
    if not isinstance(data, list):
        raise InputError("--obstacles", "expected a JSON list of polygons")
    polygons = []
    for corners in data:
        try:
            array = np.asarray(corners, dtype=float)
        except (TypeError, ValueError, RecursionError):
            raise InputError("--obstacles", f"expected corner lists, got {str(corners)[:60]}") from None
        if array.ndim != 2 or array.shape[1] != 2 or len(array) < 3 or not np.all(np.isfinite(array)):
            raise InputError("--obstacles", f"expected at least 3 finite [x, y] corners, got {str(corners)[:60]}")
        _check_corners("--obstacles", len(array) + sum(len(p) for p in polygons))
        _check_simple("--obstacles", array, str(corners)[:60])
        polygons.append(array)
    return polygons


def _clearance(value) -> float:
    if not (math.isfinite(value) and value >= 0.0):
        raise InputError("--clearance", f"expected a non-negative distance in m, got {value}")
    return float(value)


def _check_free(field: str, pose, obstacles, clearance: float) -> None:
    """A start or goal inside an obstacle (or within the clearance of one) is bad input, not a solver failure."""
    from shapely.geometry import Point

    for k, shape in enumerate(_shapes(obstacles)):
        if shape.distance(Point(pose[0], pose[1])) <= clearance:
            raise InputError(field, f"position ({pose[0]:g}, {pose[1]:g}) lies inside obstacle {k + 1} "
                                    f"(or within the clearance {clearance:g} m of it)")


def run(args) -> dict:
    start = parse_vector("--start", args.start, length=3)
    goal = parse_vector("--goal", args.goal, length=3)
    N = positive_int("--intervals", args.intervals, minimum=2, maximum=MAX_INTERVALS)
    clearance = _clearance(args.clearance)
    obstacles = _obstacles(args)
    _check_free("--start", start, obstacles, clearance)
    _check_free("--goal", goal, obstacles, clearance)
    sol = solve_min_time(start, goal, obstacles=obstacles, N=N, clearance=clearance)
    result = sol.to_dict()
    result.update({
        "problem": "unicycle minimum time",
        "start": start, "goal": goal,
        "bounds": {"a_max": unicycle.A_MAX, "v_max": unicycle.V_MAX, "w_max": unicycle.W_MAX},
        "min_clearance_m": _path_clearance(sol, obstacles),
    })
    return result


def _path_clearance(sol, obstacles, per_interval: int = 10):
    """Smallest distance to an obstacle along the re-integrated path, ``per_interval`` samples per interval (m)."""
    if not obstacles:
        return None
    xs, _ = sol.sample(np.linspace(sol.t[0], sol.t[-1], per_interval * (len(sol.t) - 1) + 1))
    return float(exact_clearance(xs[:, :2], _shapes(obstacles)).min())


def _shapes(obstacles):
    from shapely.geometry import Polygon

    return [Polygon(corners) for corners in obstacles]
