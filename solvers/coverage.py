"""Stable import path of the max-weight rectangle search (4.85)-(4.86).

The public contract names ``sensorplan.solvers.coverage.max_weight_rectangle``;
the implementation lives in :mod:`sensorplan.solvers.camera.coverage`.
"""
from sensorplan.solvers.camera.coverage import best_zoom_rectangle, max_weight_rectangle

__all__ = ["max_weight_rectangle", "best_zoom_rectangle"]
