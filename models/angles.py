"""Angles: the one angle wrap of the toolkit.

Heading errors of the controllers (4.22), (4.27), bearing innovations of the EKF
(4.100)-(4.104) and the goal headings of the OCP guesses are all wrapped here.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

_SYMBOLIC = (ca.SX, ca.MX)


def wrap_angle(angle):
    """``atan2(sin(angle), cos(angle))``: the angle wrapped to (-pi, pi] (rad).

    At the cut the sign follows the rounding of ``sin``: the float nearest ``-pi`` maps
    to ``-pi``, so the numeric range is ``[-pi, pi]``; angles near 0 are returned exactly.

    Parameters
    ----------
    angle : float | array_like | casadi.SX | casadi.MX
        Angle(s) in radians, any shape.

    Returns
    -------
    float | ndarray | casadi.SX | casadi.MX
        The same type and shape; symbolic input gives a smooth expression (its AD
        derivative is 1 away from the cut at pi), numeric input a numpy value
        (equal, bit for bit, to ``numpy.angle(numpy.exp(1j * angle))``).
    """
    if isinstance(angle, _SYMBOLIC):
        return ca.atan2(ca.sin(angle), ca.cos(angle))
    angle = np.asarray(angle, dtype=float)
    return np.arctan2(np.sin(angle), np.cos(angle))
