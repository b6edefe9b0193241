"""Multilayer perceptrons as CasADi functions of (input, weights).

The hybrid ADP networks of Section 6.2 (critic ``NN_lambda^xi``, actors
``NN_c^nu`` and ``NN_a``) are small tanh MLPs. Each is a symbolic CasADi
``Function(z, w) -> y`` so that every derivative the learning rules need
(``dc/dx``, ``dc/dw``, ``dlambda/dw``...) comes from CasADi AD. The weights are
one flat vector ``w``; :class:`MLP` knows how to slice it.

Written by hand because no maintained library builds *symbolic* CasADi MLPs
(PyTorch/JAX networks cannot be differentiated together with CasADi models).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from sensorplan.models.errors import InputError


@dataclass(frozen=True)
class MLP:
    """A fully connected network ``y = W_L tanh(... tanh(W_1 z + b_1) ...) + b_L``.

    Attributes
    ----------
    n_in, n_out : int
        Input and output sizes.
    hidden : tuple of int
        Hidden layer widths, e.g. ``(30, 30)`` for the critic of Section 6.3.
    name : str
        Name of the CasADi function.
    """

    n_in: int
    n_out: int
    hidden: tuple
    name: str = "mlp"

    def __post_init__(self):
        if any(int(h) < 1 for h in self.hidden):
            raise InputError("hidden", f"layer widths must be positive, got {self.hidden}")

    @property
    def layer_sizes(self) -> list:
        return [self.n_in, *map(int, self.hidden), self.n_out]

    @property
    def shapes(self) -> list:
        """(rows, cols) of each weight matrix; each is followed by a bias of length rows."""
        sizes = self.layer_sizes
        return [(sizes[i + 1], sizes[i]) for i in range(len(sizes) - 1)]

    @property
    def n_weights(self) -> int:
        return sum(r * c + r for r, c in self.shapes)

    def unpack(self, w):
        """Weight matrices and biases ``[(W_1, b_1), ...]`` from the flat vector ``w``."""
        layers, offset = [], 0
        for rows, cols in self.shapes:
            W = ca.reshape(w[offset:offset + rows * cols], rows, cols)
            offset += rows * cols
            layers.append((W, w[offset:offset + rows]))
            offset += rows
        return layers

    def expression(self, z, w):
        """The network output (SX/MX expression) at input ``z`` with weights ``w``."""
        layers = self.unpack(w)
        y = z
        for W, b in layers[:-1]:
            y = ca.tanh(W @ y + b)
        W, b = layers[-1]
        return W @ y + b

    def function(self) -> ca.Function:
        """``Function(name, [z (n_in,), w (n_weights,)], [y (n_out,)])``."""
        z = ca.SX.sym("z", self.n_in)
        w = ca.SX.sym("w", self.n_weights)
        return ca.Function(self.name, [z, w], [self.expression(z, w)], ["z", "w"], ["y"])

    def initial_weights(self, rng: np.random.Generator, last_layer_scale: float = 1.0) -> np.ndarray:
        """Glorot-uniform weights, zero biases; the output layer scaled by ``last_layer_scale``."""
        parts = []
        for i, (rows, cols) in enumerate(self.shapes):
            limit = np.sqrt(6.0 / (rows + cols))
            if i == len(self.shapes) - 1:
                limit *= last_layer_scale
            parts.append(rng.uniform(-limit, limit, size=rows * cols))
            parts.append(np.zeros(rows))
        return np.concatenate(parts)
