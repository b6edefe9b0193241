"""The transcribed NLP and its stage-wise layout (packing, unpacking and shifting iterates).

Decision vector, stage-wise: ``[s_0, u_0, s_1, u_1, ..., s_{N-1}, u_{N-1}, s_N, (T)]``,
where the node state ``s_k`` is the OCP state ``x_k``, extended by the horizon
``T_k`` when the free horizon is carried as a constant state (``time_state``:
``T_{k+1} = T_k``, the form fatrop accepts); otherwise a free ``T`` is the last
entry. Constraints, stage-wise: at node ``k < N`` the gap ``s_{k+1} - F(s_k, u_k)``
(``ns`` rows), at ``k = 0`` then the initial constraints, then the path
constraints of node ``k``; at node ``N`` the path constraints on the states,
then the final constraints.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Row groups of a node in the constraint vector, in order, with the nodes ``k`` (of ``0..N``) that have them.
NODE_GROUPS = (("gap", lambda N: range(N)), ("initial", lambda N: (0,)), ("path_x", lambda N: range(N + 1)),
               ("path_u", lambda N: range(N)), ("final", lambda N: (N,)))


@dataclass(frozen=True)
class NLP:
    """The transcribed NLP, CasADi-example style: ``min f(w, p)  s.t.  lbw <= w <= ubw, lbg <= g(w, p) <= ubg``.

    ``rows[k]`` maps the row groups of node ``k`` (:data:`NODE_GROUPS`) to
    ``(start, stop)`` in ``g``; ``stage_ng[k]`` counts the rows of node ``k``
    other than its gap (fatrop's stage structure).
    """

    w: object
    p: object
    f: object
    g: object
    lbw: np.ndarray
    ubw: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    discrete: list
    equality: list
    stage_ng: list
    rows: list
    nx: int
    nu: int
    N: int
    free_time: bool = False
    time_state: bool = False

    @property
    def ns(self) -> int:
        """Entries of a node state (``nx``, plus 1 with the horizon as a state)."""
        return self.nx + int(self.time_state)

    def unpack(self, w) -> tuple[np.ndarray, np.ndarray, float | None]:
        """``(x (N+1, nx), u (N, nu), T)`` from a decision vector; ``T`` is None for a fixed horizon."""
        N, ns, nu = self.N, self.ns, self.nu
        w = np.asarray(w, dtype=float).ravel()
        stages = w[:N * (ns + nu)].reshape(N, ns + nu)
        nodes = np.vstack([stages[:, :ns], w[N * (ns + nu):N * (ns + nu) + ns]])
        T = None
        if self.time_state:
            T = float(nodes[0, self.nx])
        elif self.free_time:
            T = float(w[-1])
        return nodes[:, :self.nx].copy(), stages[:, ns:].copy(), T

    def pack(self, x, u, T=None) -> np.ndarray:
        """The decision vector of ``x (N+1, nx)``, ``u (N, nu)`` and the horizon ``T`` (when free)."""
        x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
        if self.time_state:
            x = np.column_stack([x, np.full(self.N + 1, float(T))])
        parts = [np.concatenate([x[k], u[k]]) for k in range(self.N)] + [x[self.N]]
        if self.free_time and not self.time_state:
            parts.append([float(T)])
        return np.concatenate(parts)

    def shift_primal(self, w) -> np.ndarray:
        """The decision vector one interval later: node ``k`` takes node ``k + 1``, the last is repeated."""
        x, u, T = self.unpack(w)
        return self.pack(np.vstack([x[1:], x[-1:]]), np.vstack([u[1:], u[-1:]]), T)

    def shift_bound_multipliers(self, lam_x) -> np.ndarray:
        """Multipliers of the variable bounds, shifted like :meth:`shift_primal` (the horizon's kept)."""
        N, ns, nu = self.N, self.ns, self.nu
        lam_x = np.asarray(lam_x, dtype=float).ravel()
        stages = lam_x[:N * (ns + nu)].reshape(N, ns + nu)
        last = lam_x[N * (ns + nu):N * (ns + nu) + ns]
        nodes = np.vstack([stages[:, :ns], last])
        controls = stages[:, ns:]
        nodes = np.vstack([nodes[1:], nodes[-1:]])
        controls = np.vstack([controls[1:], controls[-1:]])
        parts = [np.concatenate([nodes[k], controls[k]]) for k in range(N)] + [nodes[N]]
        return np.concatenate(parts + [lam_x[N * (ns + nu) + ns:]])

    def shift_constraint_multipliers(self, lam_g) -> np.ndarray:
        """Constraint multipliers one interval later: each row group of node ``k`` takes node ``k + 1``'s.

        The initial and final constraints keep theirs; groups that node ``k + 1``
        lacks (the gap after the last node) are repeated from node ``k``.
        """
        lam_g = np.asarray(lam_g, dtype=float).ravel()
        shifted = lam_g.copy()
        for k, rows in enumerate(self.rows):
            for group, (start, stop) in rows.items():
                if group in ("initial", "final") or k + 1 >= len(self.rows):
                    continue
                source = self.rows[k + 1].get(group)
                if source is not None and source[1] - source[0] == stop - start:
                    shifted[start:stop] = lam_g[source[0]:source[1]]
        return shifted
