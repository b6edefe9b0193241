"""Many descent steps of the hybrid ADP learner in one CasADi call.

The critic phase of a cycle (B.1) is a loop of ``T`` iterations
``w <- w - rate * direction(gradient(w, data))`` with no decision between them. Evaluated from Python,
each iteration costs a function call and a few numpy operations on top of the gradient; here the
loop is one ``Function.mapaccum`` over an iteration built of the same elementwise operations
in the same order as :class:`~sensorplan.solvers.switched.adp.hybrid.Adam` and
:class:`~sensorplan.solvers.switched.adp.hybrid.GradientDescent` (so the same bits).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from sensorplan.ocp.codegen import NumpyFunction

BETA1, BETA2 = 0.9, 0.999  # Adam's defaults (Kingma and Ba 2015), those of hybrid.Adam


class Descent:
    """``Descent(gradient, steps, optimiser, rate, output)(w0, *data) -> [w, outputs of the last gradient call]``.

    ``gradient(w, *data)`` is a CasADi function whose output ``output`` is the gradient (shape of ``w``);
    ``optimiser`` is ``"adam"`` (fresh moments, as a new ``hybrid.Adam``) or ``"gd"``.
    """

    def __init__(self, gradient: ca.Function, steps: int, optimiser: str, rate: float, output: int = 0):
        self.steps, self.optimiser = int(steps), optimiser
        w = ca.MX.sym("w", gradient.sparsity_in(0))
        m, v, c = ca.MX.sym("m", w.sparsity()), ca.MX.sym("v", w.sparsity()), ca.MX.sym("c", 2)
        data = [ca.MX.sym(f"data{i}", gradient.sparsity_in(i)) for i in range(1, gradient.n_in())]
        outputs = gradient.call([w, *data])
        g = ca.reshape(outputs[output], w.shape)
        if optimiser == "adam":  # hybrid.Adam.step, operation by operation
            m1 = BETA1 * m + (1 - BETA1) * g
            v1 = BETA2 * v + (1 - BETA2) * g * g
            w1 = w - rate * (m1 / c[0]) / (ca.sqrt(v1 / c[1]) + 1e-8)
        else:
            m1, v1, w1 = m, v, w - rate * g
        step = ca.Function("descent_step", [w, m, v, c, *data], [w1, m1, v1, *outputs])
        loop = step.mapaccum("descent", self.steps, 3)
        w0, C = ca.MX.sym("w0", w.sparsity()), ca.MX.sym("C", 2, self.steps)
        zeros = ca.MX.zeros(w.sparsity())
        results = loop(w0, zeros, zeros, C, *[ca.repmat(d, 1, self.steps) for d in data])
        last = [r[:, -r.size2() // self.steps:] for r in results]
        self.function = NumpyFunction(ca.Function("descent", [w0, C, *data], [last[0], *last[3:]]))
        t = np.arange(1, self.steps + 1)
        self.corrections = np.vstack([1 - BETA1 ** t.astype(object), 1 - BETA2 ** t.astype(object)]).astype(float)

    def __call__(self, w0, *data):
        return self.function(w0, self.corrections, *data)
