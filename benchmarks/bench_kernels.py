"""Fast study kernels against their slow reference implementations, side by side in one process.

    python benchmarks/bench_kernels.py [--only dpgp ...] [--repeats 3] [--json]

Each kernel is timed with its reference on the same inputs (median of
``--repeats`` runs, alternating fast and reference) and the script checks the
two agree before printing ``speedup = reference_s / fast_s``. The references
are the ones the tests check against (``tests/*/reference_*.py``).
"""
from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from sensorplan.studies.blas import single_threaded_blas

TESTS = Path(__file__).resolve().parents[1] / "tests"


def load_reference(family: str, name: str):
    """The slow reference module ``tests/<family>/<name>.py`` (registered, as dataclasses look it up)."""
    spec = importlib.util.spec_from_file_location(f"{family.replace('/', '_')}_{name}", TESTS / family / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def time_pair(fast, slow, repeats: int) -> tuple[float, float, object, object]:
    fast_s, slow_s = [], []
    for _ in range(repeats):
        for call, times in ((fast, fast_s), (slow, slow_s)):
            start = time.perf_counter()
            out = call()
            times.append(time.perf_counter() - start)
            if call is fast:
                fast_out = out
            else:
                slow_out = out
    return statistics.median(fast_s), statistics.median(slow_s), fast_out, slow_out


def bench_dpgp(repeats: int) -> dict:
    """Collapsed Gibbs chain of camera-ekl-map's MIP training set (80 sweeps)."""
    from sensorplan.solvers.camera.dpgp import GibbsData, GibbsSettings, sample_assignments
    from sensorplan.solvers.camera.mission import prior_tracks

    reference = load_reference("camera", "reference_dpgp")
    settings = GibbsSettings(burn_in=40, samples=8, thinning=5)
    tracks = prior_tracks("MIP", np.random.default_rng(7))
    data = GibbsData([t.thinned(settings.max_points) for t in tracks], settings.length_scale)
    fast_s, slow_s, fast, slow = time_pair(
        lambda: sample_assignments(data, np.random.default_rng(1), settings),
        lambda: reference.sample_assignments(data, np.random.default_rng(1), settings), repeats)
    assert fast[1] == slow[1] and {frozenset(g) for g in fast[0]} == {frozenset(g) for g in slow[0]}, \
        "the block-updated chain left the reference chain"
    return {"kernel": "dpgp Gibbs chain", "size": f"{len(tracks)} tracks, 80 sweeps", "fast_s": fast_s,
            "reference_s": slow_s}


def bench_simulate(repeats: int) -> dict:
    """The IP closed loop (4.22)-(4.27) from ip-roadmap's trapped start, 40 s at 20 Hz (one
    ``converge`` chunk of the escape-chain estimate)."""
    from sensorplan.solvers.potential.controller import simulate_team, team_step
    from sensorplan.studies.catalog.ip_roadmap import trapped_state

    reference = load_reference("potential", "reference_simulation")
    ws, loop, tr = trapped_state("concave")  # the loop's team step compiled (unless SENSORPLAN_COMPILE=0)
    machine = dataclasses.replace(loop, team=team_step(loop.step, 1))  # evaluated by the SX virtual machine
    start = [tr.chi[0]]
    fast_s, slow_s, fast, slow = time_pair(lambda: simulate_team(loop, ws, start, 40.0),
                                           lambda: reference.simulate_team(machine, ws, start, 40.0), repeats)
    assert np.array_equal(fast[0].chi, slow[0].chi) and np.array_equal(fast[0].u, slow[0].u)
    return {"kernel": "IP closed-loop simulate", "size": f"{len(fast[0].t)} steps, 1 robot, {loop.team.class_name()}",
            "fast_s": fast_s,
            "reference_s": slow_s}


def bench_team(repeats: int) -> dict:
    """A treasure-hunt team of three (27 targets, 17 obstacles), 20 s."""
    from sensorplan.solvers.potential.controller import closed_loop_for, simulate_team, team_step
    from sensorplan.solvers.potential.treasure_hunt import IP_PARAMETERS, draw_scenario

    reference = load_reference("potential", "reference_simulation")
    scenario = draw_scenario(np.random.default_rng(3), 27, 17)
    loop = closed_loop_for(scenario.workspace, n_robots=3, params=IP_PARAMETERS)
    machine = dataclasses.replace(loop, team=team_step(loop.step, 3))
    args = (scenario.workspace, list(scenario.starts), 20.0)
    fast_s, slow_s, fast, slow = time_pair(lambda: simulate_team(loop, *args, assigned=scenario.assigned),
                                           lambda: reference.simulate_team(machine, *args,
                                                                           assigned=scenario.assigned), repeats)
    assert all(np.array_equal(a.chi, b.chi) for a, b in zip(fast, slow))
    return {"kernel": "IP team simulate", "size": f"3 robots, 400 steps, {loop.team.class_name()}", "fast_s": fast_s,
            "reference_s": slow_s}


def bench_goals(repeats: int) -> dict:
    """Treasure-hunt IP team of three in the densest cell (40 targets, 17 obstacles), 20 s: goals of a
    robot's active targets only (the reference plans every target's goal at every replan)."""
    from sensorplan.solvers.potential.controller import closed_loop_for, simulate_team
    from sensorplan.solvers.potential.treasure_hunt import IP_PARAMETERS, draw_scenario

    reference = load_reference("potential", "reference_simulation")
    scenario = draw_scenario(np.random.default_rng(11), 40, 17)
    loop = closed_loop_for(scenario.workspace, n_robots=3, params=IP_PARAMETERS)
    args = (loop, scenario.workspace, list(scenario.starts), 20.0)
    fast_s, slow_s, fast, slow = time_pair(lambda: simulate_team(*args, assigned=scenario.assigned),
                                           lambda: reference.simulate_team(*args, assigned=scenario.assigned),
                                           repeats)
    assert all(np.array_equal(a.chi, b.chi) and a.measured == b.measured for a, b in zip(fast, slow))
    return {"kernel": "IP team, active goals", "size": "3 robots, 40 targets, 400 steps", "fast_s": fast_s,
            "reference_s": slow_s}


def bench_cells(repeats: int) -> dict:
    """Connectivity graph of the information cell decomposition of one treasure-hunt robot (40 targets)."""
    from sensorplan.models.geometry import Robot, target_goal
    from sensorplan.solvers.potential.baselines.cell_decomposition import connectivity_graph, decompose
    from sensorplan.solvers.potential.treasure_hunt import draw_scenario

    reference = load_reference("potential", "reference_baselines")
    scenario = draw_scenario(np.random.default_rng(5), 40, 17)
    ws, robot = scenario.workspace, Robot()
    slices = [target_goal(ws.targets[i], robot, scenario.starts[0][:2], ws).slice for i in scenario.assigned[0]]
    cells = sum(decompose(ws, robot, slices), [])
    fast_s, slow_s, fast, slow = time_pair(lambda: connectivity_graph(cells),
                                           lambda: reference.connectivity_graph(cells), repeats)
    assert np.array_equal(fast[1], slow[1]) and list(fast[0].edges(data=True)) == list(slow[0].edges(data=True))
    return {"kernel": "cell connectivity graph", "size": f"{len(cells)} cells", "fast_s": fast_s,
            "reference_s": slow_s}


def bench_chain(repeats: int) -> dict:
    """ip-roadmap's chain estimate (4.40): closed-loop runs from 200 milestones around the trap of
    the Fig. 5.3 scene, side by side (64 columns) against one ``converge`` call each."""
    from sensorplan.solvers.potential.escape_chain import Settling, converge_all, milestone_pdf
    from sensorplan.studies.catalog.ip_roadmap import trapped_state

    reference = load_reference("potential", "reference_baselines")
    ws, loop, tr = trapped_state("concave")
    qs = milestone_pdf(loop, ws, tr.chi[-1], 12.0).sample(np.random.default_rng(1), 200)
    fast_s, slow_s, fast, slow = time_pair(lambda: converge_all(loop, ws, qs, Settling()),
                                           lambda: reference.converge_all(loop, ws, qs, Settling()), repeats)
    assert all(a.target == b.target and np.array_equal(a.end, b.end) for a, b in zip(fast, slow))
    return {"kernel": "escape-chain convergence", "size": f"200 milestones, {loop.team.class_name()}",
            "fast_s": fast_s, "reference_s": slow_s}
def _same_adp_run(fast, slow) -> bool:
    return ([h.as_dict() for h in fast.history] == [h.as_dict() for h in slow.history]
            and all(np.array_equal(getattr(fast.weights, part), getattr(slow.weights, part))
                    for part in ("critic", "actor", "mode")))


def bench_adp_chapter6(repeats: int) -> dict:
    """hybrid-adp's chapter-6 row (default variant, N = 100, critic 2 x 30, compiled), 2 cycles: per-row cost
    with the functions shared by seeds (after the first row) vs rebuilt and JIT-compiled for each row."""
    from sensorplan.models.switched import chapter6_example
    from sensorplan.solvers.switched.adp.hybrid import hybrid_adp
    from sensorplan.studies.catalog.hybrid_adp import options_for

    reference = load_reference("switched/adp", "reference_adp")
    options = dataclasses.replace(options_for({"horizon": 100, "variant": "default", "learning_rate": 5e-2,
                                               "critic_width": 30}), max_cycles=2)
    lq = chapter6_example(N=100)
    hybrid_adp(lq, options, seed=0)  # the per-process build (and compile, if not cached on disk)
    fast_s, slow_s, fast, slow = time_pair(
        lambda: hybrid_adp(lq, options, seed=3),
        lambda: reference.hybrid_adp(lq, reference.ADPOptions(**options.__dict__), seed=3), repeats)
    assert _same_adp_run(fast, slow), "the fast learner left the reference"
    return {"kernel": "hybrid ADP chapter-6 row", "size": "N=100, 2 cycles, T=400, M=100", "fast_s": fast_s,
            "reference_s": slow_s}


def bench_adp_sensor(repeats: int) -> dict:
    """hybrid-adp's sensor row (descent cycle, N = 20, full-size networks), 2 cycles."""
    from sensorplan.models.switched_nonlinear import SwitchedSensor
    from sensorplan.solvers.switched.adp.hybrid import hybrid_adp, preset

    reference = load_reference("switched/adp", "reference_adp")
    options = preset("descent", init="constant", init_control=(0.5, 0.0), max_cycles=2, tol=0.0, jit=True)
    sensor = SwitchedSensor()
    hybrid_adp(sensor, options, seed=0)
    fast_s, slow_s, fast, slow = time_pair(
        lambda: hybrid_adp(sensor, options, seed=3),
        lambda: reference.hybrid_adp(sensor, reference.ADPOptions(**{**options.__dict__, "jit": False}), seed=3),
        repeats)
    assert _same_adp_run(fast, slow), "the fast descent cycle left the reference"
    return {"kernel": "hybrid ADP sensor row", "size": "N=20, 2 descent cycles", "fast_s": fast_s,
            "reference_s": slow_s}


def bench_adp_jacobian(repeats: int) -> dict:
    """The Levenberg-Marquardt critic Jacobian of the sensor row (1203 weights x 60 residuals), 200 evaluations:
    compiled, evaluated into numpy buffers vs the virtual machine through DM."""
    from sensorplan.models.switched_nonlinear import SwitchedSensor
    from sensorplan.solvers.switched.adp.descent import DescentCycle
    from sensorplan.solvers.switched.adp.hybrid import initialise, preset

    reference = load_reference("switched/adp", "reference_adp")
    options = preset("descent", init="constant", init_control=(0.5, 0.0), jit=True)
    learner, w = initialise(SwitchedSensor(), options, seed=3)
    fast_fit = DescentCycle(learner).critic_fit
    slow_learner = reference.HybridADP(learner.problem, reference.ADPOptions(**{**options.__dict__, "jit": False}),
                                       learner.scales)
    slow_fit = reference.DescentCycle(slow_learner).critic_fit
    X = np.random.default_rng(0).uniform(-2, 2, (3, 20))
    fast_s, slow_s, fast, slow = time_pair(
        lambda: [fast_fit(w.critic[:, 0], X, learner.k) for _ in range(200)][-1],
        lambda: [[v.full() for v in slow_fit(w.critic[:, 0], X, learner.k)] for _ in range(200)][-1], repeats)
    assert all(np.array_equal(a, b) for a, b in zip(fast, slow))
    return {"kernel": "hybrid ADP LM Jacobian", "size": "1203 x 60, 200 calls", "fast_s": fast_s,
            "reference_s": slow_s}


def _mission_clouds(rng, cases: int):
    """Particle clouds like a camera-intruder step: 4 targets x 6 fields x 50 particles, weights equal per field."""
    out = []
    for _ in range(cases):
        centres = rng.uniform(2, 18, (4, 1, 1, 2))
        points = (centres + rng.normal(0, 1.5, (4, 6, 50, 2))).reshape(-1, 2)
        weights = np.repeat(rng.dirichlet(np.ones(24)) / 50, 50) * rng.uniform(0.5, 1.5, points.shape[0])
        out.append((points, weights))
    return out


def bench_rectangle(repeats: int) -> dict:
    """Max-weight rectangle (4.85)-(4.86) over 200 mission-like particle sets (1200 points each), both FOV sizes."""
    from sensorplan.solvers.camera.coverage import max_weight_rectangle

    reference = load_reference("camera", "reference_coverage")
    clouds = _mission_clouds(np.random.default_rng(11), 100)
    sizes = ((4.0, 4.0), (8.0, 8.0))
    max_weight_rectangle(*clouds[0], *sizes[0])  # compile (or load the cached compiled sweep) outside the timing
    fast_s, slow_s, fast, slow = time_pair(
        lambda: [max_weight_rectangle(p, w, *fov) for p, w in clouds for fov in sizes],
        lambda: [reference.max_weight_rectangle_python(p, w, *fov) for p, w in clouds for fov in sizes], repeats)
    assert fast == slow, "the compiled sweep chose another corner than the Python sweep"
    return {"kernel": "max-weight rectangle", "size": f"{len(fast)} searches, 1200 points", "fast_s": fast_s,
            "reference_s": slow_s}


def bench_ekl_levels(repeats: int) -> dict:
    """EKL weights (4.86) of 4 targets at both zoom levels: one rho (4.57) pass vs one pass per level."""
    from sensorplan.models.velocity_fields import ZOOM_LEVELS
    from sensorplan.solvers.camera.dpgp import GibbsSettings, fit_dpgp
    from sensorplan.solvers.camera.mission import INTEREST_POINTS, prior_tracks
    from sensorplan.models.expected_kl import precompute
    from sensorplan.solvers.camera.particle_filter import (ParticleSet, particle_information,
                                                           particle_information_levels)

    rng = np.random.default_rng(5)
    model = fit_dpgp(prior_tracks("IIP", rng), rng, GibbsSettings(burn_in=20, samples=4, thinning=2))
    pres = [precompute(gp, INTEREST_POINTS) for gp in model.fields_with_base()]
    n_fields = len(pres)
    sets = [ParticleSet(rng.uniform(0, 20, (n_fields, 50, 2)), np.full((n_fields, 50), 1.0 / (50 * n_fields)))
            for _ in range(40)]
    noise = [z.sigma_v**2 for z in ZOOM_LEVELS]
    fast_s, slow_s, fast, slow = time_pair(
        lambda: [particle_information_levels(ps, pres, noise) for ps in sets],
        lambda: [np.stack([particle_information(ps, pres, nv) for nv in noise]) for ps in sets], repeats)
    assert all(np.array_equal(a, b) for a, b in zip(fast, slow))
    return {"kernel": "EKL weights, all zooms", "size": f"{len(sets)} targets x {n_fields} fields x 50, 2 zooms",
            "fast_s": fast_s, "reference_s": slow_s}


def bench_a1(repeats: int) -> dict:
    """visibility-sweep's Algorithm A.1 closed loop (EKF + A.1), alpha = pi/2, gamma = 5 m, 300 steps."""
    from sensorplan.models.tracking import TrackingParameters
    from sensorplan.solvers.visibility.controllers import optimized_visibility_controller
    from sensorplan.solvers.visibility.simulation import simulate

    reference = load_reference("visibility", "reference_a1")
    params = TrackingParameters(alpha=np.pi / 2, gamma=5.0)
    simulate(optimized_visibility_controller, params=params, steps=300, seed=1)  # compile (or load) outside the timing
    fast_s, slow_s, fast, slow = time_pair(
        lambda: simulate(optimized_visibility_controller, params=params, steps=300, seed=1),
        lambda: simulate(reference.optimized_visibility_controller, params=params, steps=300, seed=1), repeats)
    assert np.array_equal(fast.controls, slow.controls) and np.array_equal(fast.estimate, slow.estimate)
    return {"kernel": "A.1 closed loop", "size": "300 steps, alpha pi/2, gamma 5 m", "fast_s": fast_s,
            "reference_s": slow_s}


def bench_sphere(repeats: int) -> dict:
    """Sphere branch and bound (exact switched LQR, n = 3): 400 random SPD matrices against half their kept set."""
    from sensorplan.solvers.switched.pruning import prune, sphere_cover

    reference = load_reference("switched", "reference_pruning")
    rng = np.random.default_rng(16)
    G = rng.standard_normal((400, 3, 3))
    P = G @ np.swapaxes(G, 1, 2) / 3 + 0.3 * np.eye(3)
    witnesses = P[prune(P, slack=1e-10, method="sphere").keep[::2]]
    fast_s, slow_s, fast, slow = time_pair(lambda: sphere_cover(P, witnesses, 1e-10),
                                           lambda: reference.sphere_cover(P, witnesses, 1e-10), repeats)
    assert np.array_equal(fast, slow)
    return {"kernel": "sphere branch and bound", "size": f"400 candidates, {len(witnesses)} witnesses, n = 3",
            "fast_s": fast_s, "reference_s": slow_s}


BENCHES = {"dpgp": bench_dpgp, "rectangle": bench_rectangle, "ekl_levels": bench_ekl_levels,
           "simulate": bench_simulate, "team": bench_team, "a1": bench_a1, "adp-jacobian": bench_adp_jacobian,
           "adp-sensor": bench_adp_sensor, "adp-chapter6": bench_adp_chapter6, "goals": bench_goals,
           "cells": bench_cells, "chain": bench_chain, "sphere": bench_sphere}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", choices=list(BENCHES))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    single_threaded_blas()
    results = []
    for name, bench in BENCHES.items():
        if args.only and name not in args.only:
            continue
        row = bench(args.repeats)
        row["speedup"] = row["reference_s"] / row["fast_s"]
        results.append(row)
        if not args.json:
            print(f"{row['kernel']:28s} {row['size']:34s} fast {row['fast_s']:8.3f} s  "
                  f"reference {row['reference_s']:8.3f} s  speedup {row['speedup']:5.2f}", flush=True)
    if args.json:
        print(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
