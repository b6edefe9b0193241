"""Optimized visibility (4.6): the joint robot/target EKF (4.95)-(4.107),
Algorithm A.1 and the potential tracker, the information MPC, and the closed-loop
tracking simulator.
"""
from .controllers import (
    Situation, situation_from_belief, step_detection, a1_iteration, a1_block, admissible, clip_control,
    A1Result, algorithm_a1, inscribed_circle_center, potential_control, OneStepNLP,
    optimized_visibility_controller, potential_controller)
from .ekf import Belief, predict, measurement_model, update, nees
from .mpc import InformationMPC
from .simulation import Run, target_trajectory, unicycle_step, initial_belief, simulate

__all__ = [
    'Situation', 'situation_from_belief', 'step_detection', 'a1_iteration', 'a1_block', 'admissible',
    'clip_control', 'A1Result', 'algorithm_a1', 'inscribed_circle_center', 'potential_control',
    'OneStepNLP', 'optimized_visibility_controller', 'potential_controller', 'Belief',
    'predict', 'measurement_model', 'update', 'nees', 'InformationMPC', 'Run',
    'target_trajectory', 'unicycle_step', 'initial_belief', 'simulate'
]
