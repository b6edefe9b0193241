"""Information potential methods (4.9)-(4.43): the switched IP controller, its
minimum-time OCP reference, the information roadmap escape and its Markov-chain
bound, the workspaces of chapter 5, the treasure-hunt mission simulator, and the
reviewed baselines (:mod:`.baselines`).
"""
from . import baselines
from .controller import (
    Gains, alpha_of_gradient, alpha_dot_expression, alpha_dot_closed_form,
    ClosedLoop, closed_loop, team_step, TeamStepper, closed_loop_for, ObstacleSlots,
    TargetFinder, Trajectory, goals_from, pack_dilated, pack_points, yield_clearances,
    simulate, simulate_team)
from .escape_chain import (
    Settling, Convergence, converge, converge_all, LocalMinima, milestone_pdf, ChainEstimate,
    estimate_chain, Escape, draws_until_target)
from .reference import Comparison, compare_with_ocp
from .roadmap import (
    is_trapped, SamplingGrid, sampling_grid, Roadmap, local_planner, connect, build_roadmap,
    basin_of, absorbing_chain, EscapeResult, escape, escape_until_measured)
from .scenarios import single_target, start_around, narrow_passage, concave_obstacle, two_traps
from .treasure_hunt import (
    Classification, draw_classification, Scenario, draw_scenario, run_potential_team,
    run_method)

__all__ = [
    'baselines', 'Gains', 'alpha_of_gradient', 'alpha_dot_expression',
    'alpha_dot_closed_form', 'ClosedLoop', 'closed_loop', 'team_step', 'TeamStepper',
    'closed_loop_for', 'ObstacleSlots', 'TargetFinder', 'Trajectory', 'goals_from',
    'pack_dilated', 'pack_points', 'yield_clearances', 'simulate', 'simulate_team', 'Settling',
    'Convergence', 'converge', 'converge_all', 'LocalMinima', 'milestone_pdf', 'ChainEstimate',
    'estimate_chain', 'Escape', 'draws_until_target', 'Comparison', 'compare_with_ocp',
    'is_trapped', 'SamplingGrid', 'sampling_grid', 'Roadmap', 'local_planner', 'connect',
    'build_roadmap', 'basin_of', 'absorbing_chain', 'EscapeResult', 'escape',
    'escape_until_measured', 'single_target', 'start_around', 'narrow_passage',
    'concave_obstacle', 'two_traps', 'Classification', 'draw_classification', 'Scenario',
    'draw_scenario', 'run_potential_team', 'run_method'
]
