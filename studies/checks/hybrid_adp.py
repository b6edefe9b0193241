"""Check the hybrid ADP derivatives on the switched LQ example: closed form vs AD vs FD.

For ``L = x'Qx + u'Ru``, ``f = Ax + Bu`` and an actor ``u = c(x)`` the DHP terms of (6.7) are
``b = 2Qx + c_x' 2R c(x)`` and ``A_cl = A + B c_x`` (closed form, with ``c_x`` from central
differences of the network), compared with CasADi AD of ``L(x, c(x))`` and ``f(x, c(x))``
(:func:`sensorplan.solvers.switched.adp.functions.dhp_terms_function`) and with central differences of
the composite functions.
"""
from __future__ import annotations

import numpy as np

from sensorplan.models.switched import chapter6_example
from sensorplan.solvers.switched.adp.functions import Scales, dhp_terms_function, network_functions
from sensorplan.solvers.switched.adp.problem import mode_functions
from sensorplan.studies.verify import central_difference, compare, register_check

N_POINTS = 40
TOLERANCE = 1e-6


@register_check("hybrid-adp-dhp")
def check_dhp_terms(rng: np.random.Generator):
    lq = chapter6_example(N=20)
    problem = mode_functions(lq)
    scales = Scales(np.array([0.6, 0.7]), np.array([2000.0, 3000.0]), np.array([5.0]), 800.0)
    nets, s = network_functions(problem, (8, 8), (6, 6), (4,)), scales.vector(problem)
    terms = dhp_terms_function(problem, nets, s)
    pairs = []
    for _ in range(N_POINTS):
        W = np.column_stack([nets.actor_net.initial_weights(rng) for _ in range(problem.n_modes)])
        x, k = rng.uniform(-0.7, 0.7, 2), float(rng.integers(0, 20))
        b_ad, A_ad = (np.asarray(v) for v in terms(x, k, W))
        for nu in range(problem.n_modes):
            actor = lambda xx: np.asarray(nets.actor(xx, k, W[:, nu], s)).ravel()
            u, c_x = actor(x), central_difference(actor, x)
            Q, R, A, B = lq.Q[nu], lq.R[nu], lq.A[nu], lq.B[nu]
            b_closed = 2 * Q @ x + c_x.T @ (2 * R @ u)
            A_closed = A + B @ c_x
            L = lambda xx: np.atleast_1d(float(problem.stage[nu](xx, actor(xx))))
            f = lambda xx: np.asarray(problem.dynamics[nu](xx, actor(xx))).ravel()
            A_nu = A_ad[:, nu].reshape(2, 2, order="F")
            pairs += [(b_ad[:, nu], b_closed), (b_ad[:, nu], central_difference(L, x).ravel()),
                      (A_nu, A_closed), (A_nu, central_difference(f, x))]
    return compare("hybrid-adp-dhp", pairs, TOLERANCE, floor=1.0)
