"""Switched linear-quadratic control (chapter 6): the exact switched-LQR reference
(value function as a pointwise minimum of quadratics), the switched-Riccati "SDRE"
(6.19)-(6.20), the shooting forms (fixed-sequence QP, relaxation, MIQP), the
nonlinear switched-sensor reference, and hybrid ADP (:mod:`.adp`).
"""
from . import adp
from .exact import (
    riccati_step, fixed_sequence_riccati, fixed_sequence_lq, single_mode_lq,
    infinite_horizon_gains, brute_force, PruneStats, prune, ExactSwitchedLQR,
    switched_riccati_sets, solve_exact, value_function)
from .sdre import solve_sdre
from .sensor_reference import ReferenceSolution, enumerate_modes, minlp
from .shooting import (
    fixed_sequence_ocp, fixed_sequence_qp, big_m_bounds, disaggregated_ocp, solve_minlp,
    solve_relaxed)

__all__ = [
    'adp', 'riccati_step', 'fixed_sequence_riccati', 'fixed_sequence_lq', 'single_mode_lq',
    'infinite_horizon_gains', 'brute_force', 'PruneStats', 'prune', 'ExactSwitchedLQR',
    'switched_riccati_sets', 'solve_exact', 'value_function', 'solve_sdre', 'ReferenceSolution',
    'enumerate_modes', 'minlp', 'fixed_sequence_ocp', 'fixed_sequence_qp', 'big_m_bounds',
    'disaggregated_ocp', 'solve_minlp', 'solve_relaxed'
]
