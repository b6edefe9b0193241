"""Hybrid approximate dynamic programming (6.3)-(6.14), Appendix B: networks,
the per-mode functions the learner evaluates, the DHP cycle and the descent cycle.
"""
from .descent import (
    fit_jacobian_function, levenberg_marquardt, control_gradient_function,
    trajectory_terms_function, DescentCycle, DescentFunctions)
from .functions import (
    mapped, Scales, scale_symbols, NetworkFunctions, network_functions, origin_is_equilibrium,
    terminal_gradient, dhp_terms_function, critic_target_function, critic_gradient_function,
    actor_gradient_function, hamiltonian_function, policy_step_function,
    regression_function, classifier_function)
from .hybrid import (
    ADPOptions, preset, Weights, Rollout, CycleRecord, ADPResult, HybridADP,
    GradientDescent, Adam, make_optimiser, initial_policy, initialise, hybrid_adp,
    solve_switched_lq_adp)
from .networks import MLP
from .problem import ModeFunctions, mode_functions

__all__ = [
    'fit_jacobian_function', 'levenberg_marquardt', 'control_gradient_function',
    'trajectory_terms_function', 'DescentCycle', 'DescentFunctions', 'mapped', 'Scales',
    'scale_symbols', 'NetworkFunctions',
    'network_functions', 'origin_is_equilibrium', 'terminal_gradient', 'dhp_terms_function',
    'critic_target_function', 'critic_gradient_function', 'actor_gradient_function',
    'hamiltonian_function', 'policy_step_function', 'regression_function',
    'classifier_function', 'ADPOptions', 'preset', 'Weights', 'Rollout', 'CycleRecord',
    'ADPResult', 'HybridADP', 'GradientDescent', 'Adam', 'make_optimiser', 'initial_policy',
    'initialise', 'hybrid_adp', 'solve_switched_lq_adp', 'MLP',
    'ModeFunctions', 'mode_functions'
]
