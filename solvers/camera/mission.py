"""One simulated camera-intruder mission of Sec. 5.2.

Targets (at most four at a time, fields chosen uniformly) move by (2.6); the
camera picks one FOV and zoom level per step with a strategy of
:mod:`sensorplan.solvers.camera.strategies`; each target has an SIR particle
filter (4.44)-(4.52) over the fields of the current DP-GP model plus ``GP_0``;
finished trajectories with measurements are added to the training set and the
DP-GP model is re-learned by Gibbs sampling every ``update_every`` new
trajectories, when the velocity RMS error (5.4) on held-out trajectories is
recorded.

Assumptions the dissertation leaves open (docs/deviations.md): measurements
carry the target's identity (no data association problem); a new target's
entry point is announced with a coarse position fix (std ``entry_std``), which
seeds its particles; the camera sees targets only through (2.5) in the FOV.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Sequence

import numpy as np

from sensorplan.models.errors import InputError
from sensorplan.models.expected_kl import precompute
from sensorplan.models.velocity_fields import (
    N_FIELDS,
    ZOOM_LEVELS,
    Trajectory,
    ZoomLevel,
    measure,
    simulate_trajectory,
)
from sensorplan.solvers.camera.strategies import (
    FovChoice,
    check_strategy,
    plan_ekl,
    plan_heuristic,
    plan_mi,
    plan_random,
)
from sensorplan.solvers.camera.dpgp import DPGPModel, GibbsSettings, TrackData, association_probabilities, fit_dpgp
from sensorplan.solvers.camera.particle_filter import ParticleSet, initial_particles, predict, update_not_seen, update_seen

__all__ = ["MissionSettings", "PRIORS", "prior_tracks", "rms_velocity_error", "run_mission", "INTEREST_POINTS"]

PRIORS = ("MIP", "IIP", "LIP")
# Points of interest X (known to the sensor, the same in every run): a 5 x 5 grid.
INTEREST_POINTS = np.array([[x, y] for x in (2.0, 6.0, 10.0, 14.0, 18.0) for y in (2.0, 6.0, 10.0, 14.0, 18.0)])


@dataclass(frozen=True)
class MissionSettings:
    steps: int = 120
    dt: float = 1.0
    max_targets: int = 4
    spawn_probability: float = 0.3
    particles: int = 50
    update_every: int = 5
    test_trajectories: int = 100
    entry_std: float = 1.0
    gibbs: GibbsSettings = field(default_factory=GibbsSettings)
    zooms: tuple[ZoomLevel, ...] = ZOOM_LEVELS


def _observed(traj: Trajectory, zoom: ZoomLevel, rng) -> TrackData:
    """A fully observed trajectory (training prior / held-out test set)."""
    n = traj.positions.shape[0]
    y = traj.positions + zoom.sigma_x * rng.standard_normal((n, 2))
    z = traj.velocities + zoom.sigma_v * rng.standard_normal((n, 2))
    return TrackData(y, z, np.full(n, zoom.sigma_v**2))


def prior_tracks(prior: str, rng, zoom: ZoomLevel = ZOOM_LEVELS[0], return_fields: bool = False):
    """Training trajectories of the MIP, IIP and LIP priors (Sec. 5.2).

    MIP: 15 of f1 and 3-4 of each other field; IIP: 2-4 of each field;
    LIP: none of f1 and 2-4 of each other field.  Returns the list of
    TrackData, and with ``return_fields`` also their true field indices.
    """
    if prior == "MIP":
        counts = [15] + [int(rng.integers(3, 5)) for _ in range(3)]
    elif prior == "IIP":
        counts = [int(rng.integers(2, 5)) for _ in range(4)]
    elif prior == "LIP":
        counts = [0] + [int(rng.integers(2, 5)) for _ in range(3)]
    else:
        raise InputError("prior", f"expected one of {PRIORS}, got {prior!r}")
    fields = [f for f, c in enumerate(counts) for _ in range(c)]
    tracks = [_observed(simulate_trajectory(f, rng), zoom, rng) for f in fields]
    return (tracks, fields) if return_fields else tracks


def rms_velocity_error(model: DPGPModel, tests: Sequence[tuple[Trajectory, TrackData]]) -> float:
    """Velocity RMS error (5.4) of the DP-GP model on held-out trajectories [m/s].

    ``eps = 1/N_A sum_j sum_i w_ji sqrt(mean_k ||xdot_j(k) - mu_i(x_j(k))||^2)``
    with ``w_ji`` from (3.34) given the test trajectory's measurements; the
    fields include ``GP_0`` (mean 0).
    """
    fields = model.fields_with_base()
    total = 0.0
    for traj, data in tests:
        w = association_probabilities(model, data)
        rms = [np.sqrt(np.mean(np.sum((traj.velocities - gp.predict(traj.positions)[0]) ** 2, axis=1))) for gp in fields]
        total += float(np.dot(w, rms))
    return total / len(tests)


@dataclass
class _Target:
    traj: Trajectory
    step: int  # index into traj of the current position
    particles: ParticleSet
    measurements: list = field(default_factory=list)
    association: tuple = (None, None)  # ((model version, measurements count), w_ji (3.34)) last computed

    @property
    def position(self):
        return self.traj.positions[self.step]

    def track(self) -> TrackData | None:
        if not self.measurements:
            return None
        y, z, s2 = zip(*self.measurements)
        return TrackData(np.array(y), np.array(z), np.array(s2))


def _reweighted(ps: ParticleSet, w: np.ndarray) -> ParticleSet:
    sums = ps.weights.sum(axis=1, keepdims=True)
    safe = np.where(sums > 0, sums, 1.0)
    inner = np.where(sums > 0, ps.weights / safe, 1.0 / ps.weights.shape[1])
    return ParticleSet(ps.positions, inner * w[:, None])


def _refielded(ps: ParticleSet, w: np.ndarray, rng) -> ParticleSet:
    """Move a particle cloud onto a new set of fields (after a model update)."""
    flat = ps.positions.reshape(-1, 2)
    p = ps.weights.ravel() / ps.weights.sum()
    s = ps.weights.shape[1]
    idx = rng.choice(flat.shape[0], size=(w.size, s), p=p)
    return ParticleSet(flat[idx], np.repeat(w[:, None] / s, s, axis=1))


class _Learner:
    """DP-GP model, its h_i precomputations, and the training set."""

    def __init__(self, tracks: Sequence[TrackData], settings: MissionSettings, rng, model: DPGPModel | None = None):
        self.tracks, self.settings, self.rng = list(tracks), settings, rng
        self.version = 0
        if model is None:
            self.refit()
        else:
            self.use(model)

    def refit(self) -> None:
        self.use(fit_dpgp(self.tracks, self.rng, self.settings.gibbs))

    def use(self, model: DPGPModel) -> None:
        self.model = model
        self.fields = self.model.fields_with_base()
        self.pres = [precompute(gp, INTEREST_POINTS) for gp in self.fields]
        self.version += 1

    def weights(self, target: _Target) -> np.ndarray:
        """``w_ji`` (3.34) of the target's measurements, recomputed only after a new measurement or model."""
        key = (self.version, len(target.measurements))
        if target.association[0] != key:
            target.association = (key, association_probabilities(self.model, target.track()))
        return target.association[1]


@dataclass(frozen=True)
class _MissionStart:
    """What a mission's seed fixes before its first step, the same for every strategy.

    The prior training tracks, the model learned from them, the held-out
    test set and its RMS error (5.4), and the states of the world and
    learning streams after drawing them.
    """

    tracks: tuple
    model: DPGPModel
    tests: tuple
    rms: float
    world_state: dict
    learn_state: dict


@lru_cache(maxsize=4)
def _mission_start(prior: str, seed: int, s: MissionSettings) -> _MissionStart:
    """The start of every mission of (``prior``, ``seed``, ``s``), computed once per process.

    The strategies of one study row share it: the first Gibbs fit and the
    first RMS evaluation are the same for all of them (the streams are
    spawned from the seed, the model does not depend on the strategy).
    """
    world, _, _, learn_rng, test_rng = (np.random.default_rng(q) for q in np.random.SeedSequence(seed).spawn(5))
    tracks = tuple(prior_tracks(prior, world))
    model = fit_dpgp(tracks, learn_rng, s.gibbs)
    tests = []
    for _ in range(s.test_trajectories):
        traj = simulate_trajectory(int(test_rng.integers(N_FIELDS)), test_rng)
        tests.append((traj, _observed(traj, s.zooms[0], test_rng)))
    return _MissionStart(tracks, model, tuple(tests), rms_velocity_error(model, tests),
                         world.bit_generator.state, learn_rng.bit_generator.state)


def run_mission(strategy: str, prior: str, seed: int, settings: MissionSettings = MissionSettings()) -> dict:
    """Simulate one mission; returns the RMS-error history and observation statistics.

    Returns
    -------
    dict with ``times`` (steps at which the model was evaluated, 0 first),
    ``rms`` (5.4) at those times, ``final_rms``, ``first_field_observed``
    (fraction of the field-1 targets that entered and were measured at least
    once, NaN if none entered), ``targets``, ``measurements``, ``updates``.
    """
    check_strategy(strategy)
    s = settings
    start = _mission_start(prior, seed, s)
    world, sensor, plan_rng, learn_rng = (np.random.default_rng(q) for q in np.random.SeedSequence(seed).spawn(4))
    world.bit_generator.state, learn_rng.bit_generator.state = start.world_state, start.learn_state
    learner = _Learner(start.tracks, s, learn_rng, start.model)
    tests = start.tests
    times, rms = [0], [start.rms]

    targets: list[_Target] = []
    new_tracks: list[TrackData] = []
    spawned_first = seen_first = n_targets = n_measurements = 0
    fov = FovChoice((7.5, 7.5, s.zooms[0].lx, s.zooms[0].ly), 0)
    seen_last: list[bool] = []

    def finish(t: _Target) -> None:
        nonlocal seen_first
        track = t.track()
        if t.traj.field == 0 and track is not None:
            seen_first += 1
        if track is not None:
            new_tracks.append(track)

    for k in range(1, s.steps + 1):
        if len(targets) < s.max_targets and world.uniform() < s.spawn_probability:
            f = int(world.integers(N_FIELDS))
            traj = simulate_trajectory(f, world, s.dt)
            if traj.positions.shape[0] > 1:
                entry = traj.positions[0] + s.entry_std * world.standard_normal(2)
                ps = initial_particles(entry, s.entry_std**2, learner.model.field_prior(), s.particles, sensor)
                targets.append(_Target(traj, 0, ps))
                seen_last.append(False)
                n_targets += 1
                spawned_first += int(f == 0)
        # Targets move one step (2.6); those leaving W finish their trajectory.
        alive, alive_seen = [], []
        for t, seen in zip(targets, seen_last):
            if t.step + 1 >= t.traj.positions.shape[0]:
                finish(t)
            else:
                alive.append(replace(t, step=t.step + 1))
                alive_seen.append(seen)
        targets, seen_last = alive, alive_seen
        # Predict (4.47)-(4.51), plan the FOV, measure (2.5), update (4.52).
        for t in targets:
            t.particles = _reweighted(predict(t.particles, learner.fields, s.dt, sensor), learner.weights(t))
        sets = [t.particles for t in targets]
        if strategy == "dpgp-ekl":
            fov = plan_ekl(sets, learner.pres, s.zooms, fallback=fov)
        elif strategy == "mi":
            fov = plan_mi(sets, s.zooms, fallback=fov)
        elif strategy == "heuristic":
            fov = plan_heuristic(sets, seen_last, fov, s.zooms)
        else:
            fov = plan_random(plan_rng, s.zooms)
        zoom = s.zooms[fov.level]
        seen_last = []
        for t in targets:
            m = measure(t.position, t.traj.velocities[t.step], fov.rect, zoom, sensor)
            if m is None:
                t.particles = update_not_seen(t.particles, fov.rect)
            else:
                t.measurements.append((m[0], m[1], zoom.sigma_v**2))
                n_measurements += 1
                t.particles = update_seen(t.particles, m[0], zoom.sigma_x**2, learner.weights(t))
            seen_last.append(m is not None)
        if len(new_tracks) >= s.update_every:
            learner.tracks.extend(new_tracks)
            new_tracks = []
            learner.refit()
            for t in targets:
                t.particles = _refielded(t.particles, learner.weights(t), sensor)
            times.append(k)
            rms.append(rms_velocity_error(learner.model, tests))
    return {
        "times": np.array(times),
        "rms": np.array(rms),
        "final_rms": float(rms[-1]),
        "first_field_observed": seen_first / spawned_first if spawned_first else float("nan"),
        "targets": n_targets,
        "measurements": n_measurements,
        "updates": len(times) - 1,
    }
