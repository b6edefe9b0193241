"""Camera coverage for intruder tracking (4.5): DP-GP velocity fields, the particle
filter (4.44)-(4.52), the max-weight rectangle search (4.85)-(4.86), camera
strategies and the mission simulator.
"""
from .coverage import (
    max_weight_rectangle, brute_force_rectangle, rectangle_weight, best_zoom_rectangle,
    ZoomChoice)
from .dpgp import (
    TrackData, DPGPModel, GibbsSettings, fit_dpgp, association_probabilities, prior_model)
from .mission import (
    MissionSettings, PRIORS, prior_tracks, rms_velocity_error, run_mission, INTEREST_POINTS)
from .particle_filter import (
    ParticleSet, initial_particles, predict, transition, sample_transient, update_not_seen,
    update_seen, in_rectangle, particle_information, mc_expected_kl)
from .strategies import FovChoice, plan_ekl, plan_mi, plan_heuristic, plan_random, STRATEGIES

__all__ = [
    'max_weight_rectangle', 'brute_force_rectangle', 'rectangle_weight', 'best_zoom_rectangle',
    'ZoomChoice', 'TrackData', 'DPGPModel', 'GibbsSettings', 'fit_dpgp',
    'association_probabilities', 'prior_model', 'MissionSettings', 'PRIORS', 'prior_tracks',
    'rms_velocity_error', 'run_mission', 'INTEREST_POINTS', 'ParticleSet', 'initial_particles',
    'predict', 'transition', 'sample_transient', 'update_not_seen', 'update_seen',
    'in_rectangle', 'particle_information', 'mc_expected_kl', 'FovChoice', 'plan_ekl',
    'plan_mi', 'plan_heuristic', 'plan_random', 'STRATEGIES'
]
