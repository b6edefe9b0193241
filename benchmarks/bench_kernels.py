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
    from sensorplan.solvers.potential.baselines.cell_decomposition import connectivity_graph, decompose_pieces
    from sensorplan.solvers.potential.treasure_hunt import draw_scenario

    reference = load_reference("potential", "reference_baselines")
    scenario = draw_scenario(np.random.default_rng(5), 40, 17)
    ws, robot = scenario.workspace, Robot()
    slices = [target_goal(ws.targets[i], robot, scenario.starts[0][:2], ws).slice for i in scenario.assigned[0]]
    pieces = sum(decompose_pieces(ws, robot, slices), [])
    cells = [t for piece, _ in pieces for t in piece]
    groups = np.concatenate([np.full(len(piece), k if complete else -1) for k, (piece, complete) in enumerate(pieces)])
    fast_s, slow_s, fast, slow = time_pair(lambda: connectivity_graph(cells, groups.astype(int)),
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
def _cell_graph(seed: int = 5):
    """The cell-decomposition graph of one treasure-hunt robot (40 targets, 17 obstacles) and a
    position with its links, as the CD planner builds them."""
    from sensorplan.models.geometry import Robot, target_goal
    from sensorplan.solvers.potential.baselines import cell_decomposition
    from sensorplan.solvers.potential.treasure_hunt import draw_scenario

    scenario = draw_scenario(np.random.default_rng(seed), 40, 17)
    ws, robot = scenario.workspace, Robot()
    slices = [target_goal(ws.targets[i], robot, scenario.starts[0][:2], ws).slice for i in scenario.assigned[0]]
    graph, pts = cell_decomposition.connectivity_graph(sum(cell_decomposition.decompose(ws, robot, slices), []))
    d = np.linalg.norm(pts - scenario.starts[0][:2], axis=1)
    links = [int(j) for j in np.argsort(d)[:8]]
    return graph, links, [float(d[j]) for j in links]


def bench_dijkstra(repeats: int) -> dict:
    """Dijkstra (4.2) from a robot's position on a cell-decomposition graph: compiled, networkx's tie
    rule (reference: networkx's ``dijkstra_predecessor_and_distance`` with the position added)."""
    import networkx as nx

    from sensorplan.solvers.potential.baselines.shortest_paths import AdjacencyArrays

    graph, links, lengths = _cell_graph()
    arrays = AdjacencyArrays(graph)
    arrays.dijkstra(links, lengths)  # compiled (numba's cache) before timing

    def reference():
        graph.add_edges_from((-1, j, {"length": d}) for j, d in zip(links, lengths))
        try:
            return nx.dijkstra_predecessor_and_distance(graph, -1, weight="length")
        finally:
            graph.remove_node(-1)

    fast_s, slow_s, (dist, first), (pred, expected) = time_pair(lambda: arrays.dijkstra(links, lengths), reference,
                                                                repeats)
    assert all(float(dist[arrays.index[v]]) == d for v, d in expected.items() if v != -1)
    assert all((-1 if first[arrays.index[v]] == -1 else arrays.nodes[first[arrays.index[v]]]) == p[0]
               for v, p in pred.items() if v != -1)
    return {"kernel": "graph Dijkstra", "size": f"{graph.number_of_nodes()} nodes", "fast_s": fast_s,
            "reference_s": slow_s}


def bench_legs(repeats: int) -> dict:
    """Roadmap-escape legs of a treasure-hunt robot with its two team mates standing (4.15): its own
    compiled step, stopped at the first near step (reference: the team-wide step of all three, VM,
    the full 15 s, then cut)."""
    from sensorplan.models import geometry as geo
    from sensorplan.solvers.potential.controller import simulate
    from sensorplan.solvers.potential.roadmap import local_planner
    from sensorplan.solvers.potential.treasure_hunt import draw_scenario

    reference = load_reference("potential", "reference_simulation")
    scenario = draw_scenario(np.random.default_rng(0), 27, 17)
    ws, rng = scenario.workspace, np.random.default_rng(100)
    single = geo.Workspace(ws.width, ws.height, ws.targets[:1], ws.obstacles, np.array([0.3]))
    planner = local_planner(ws, n_others=2)
    standing = scenario.starts[1:, :2]
    legs = []
    for _ in range(6):
        start = np.r_[geo.free_configuration(rng, ws, geo.Robot()), 0.0]
        legs.append((start, start[:2] + rng.uniform(-5, 5, 2), rng.uniform(-np.pi, np.pi)))
    fast_s, slow_s, fast, slow = time_pair(
        lambda: [simulate(planner, single, s, t_final=15.0, xi=x, beta=np.array([b]), measure=False, standing=standing,
                          stop_when_near=True) for s, x, b in legs],
        lambda: [reference.simulate_team(planner, single, [s], t_final=15.0, xi=[x], beta=[np.array([b])],
                                         measure=False, standing=standing)[0] for s, x, b in legs], repeats)
    for a, b in zip(fast, slow):
        assert np.array_equal(a.chi, b.chi[:len(a.t)]) and np.array_equal(a.u, b.u[:len(a.t)])
        near = np.flatnonzero(b.mode > 0)
        assert len(a.t) == (near[0] + 1 if near.size else len(b.t))
    return {"kernel": "escape legs, 2 standing", "size": f"6 legs, {sum(len(a.t) for a in fast)} of "
            f"{sum(len(b.t) for b in slow)} steps, {planner.solo.class_name()}", "fast_s": fast_s, "reference_s": slow_s}


def bench_fov(repeats: int) -> dict:
    """Which active targets the FOV meets (Def. 1) at 2 000 poses in the densest cell: one FOV polygon
    and one vectorised intersects (reference: affinity transforms and one test per candidate)."""
    from sensorplan.models.geometry import Robot
    from sensorplan.solvers.potential.controller import TargetFinder
    from sensorplan.solvers.potential.treasure_hunt import draw_scenario

    reference = load_reference("potential", "reference_geometry")
    ws = draw_scenario(np.random.default_rng(3), 40, 17).workspace
    finder = TargetFinder(ws, Robot())
    rng = np.random.default_rng(1)
    poses = np.column_stack([rng.uniform(0, 60, (2000, 2)), rng.uniform(-np.pi, np.pi, 2000)])
    near = finder.near(poses[:, :2])
    active = np.ones(len(ws.targets))
    fast_s, slow_s, fast, slow = time_pair(
        lambda: [finder.seen_among(q, active, n) for q, n in zip(poses, near)],
        lambda: [reference.seen_among(finder, q, active, n) for q, n in zip(poses, near)], repeats)
    assert fast == slow
    return {"kernel": "FOV target test", "size": f"2000 poses, 40 targets, {sum(map(len, fast))} hits",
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


def bench_adp_critic_phase(repeats: int) -> dict:
    """One cycle's critic phase of a full-size chapter-6 row (default variant, critic 2 x 30, T = 400, compiled):
    the two equal critics trained as one and copied vs both trained (the loop before, same compiled kind)."""
    from sensorplan.models.switched import chapter6_example
    from sensorplan.solvers.switched.adp.hybrid import initialise, make_optimiser
    from sensorplan.studies.catalog.hybrid_adp import options_for

    options = options_for({"horizon": 100, "variant": "default", "learning_rate": 5e-2, "critic_width": 30})
    learner, w = initialise(chapter6_example(N=100), options, seed=3)
    rolls = [learner.simulate(w)]

    def both(weights):
        X, _, _, b, A, mask = learner.critic_inputs(weights, rolls)
        targets = learner.backward_costates(b, A, rolls[0].x[-1])
        weighted, optimiser = mask * learner.sample_weights(targets), make_optimiser("adam", options.eta)
        for _ in range(options.T):
            g, _ = learner.critic_gradient(weights.critic, X, learner.k_all, targets, weighted)
            weights.critic = optimiser.step(weights.critic, g)
        return weights

    def one(weights):
        learner.adapt_critic(weights, rolls)
        return weights

    one(w.copy()), both(w.copy())  # build and load the libraries outside the timing
    fast_s, slow_s, fast, slow = time_pair(lambda: one(w.copy()), lambda: both(w.copy()), repeats)
    assert np.array_equal(fast.critic, slow.critic), "the shared critic left the two trained together"
    return {"kernel": "hybrid ADP critic phase", "size": "N=100, critics 2 x 30, T=400", "fast_s": fast_s,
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


def bench_nlp_library(repeats: int) -> dict:
    """visibility-sweep's information-MPC NLP library for a new grid cell (alpha pi/6, gamma 3.5 m) on a cold
    cache: linked from the compiled object a sibling cell of the same structure (alpha pi/12) left in the cache,
    against compiled from its C as before. Both include building the OCP and generating the C."""
    import math
    import os
    import tempfile

    from sensorplan.models.tracking import TrackingParameters
    from sensorplan.ocp import codegen
    from sensorplan.solvers.visibility.mpc import InformationMPC
    from sensorplan.solvers.visibility.simulation import simulate

    reference = load_reference("ocp", "reference_nlp_library")
    cell, sibling = TrackingParameters(alpha=math.pi / 6, gamma=3.5), TrackingParameters(alpha=math.pi / 12, gamma=3.5)
    linking = codegen._build_library
    saved = os.environ.get("SENSORPLAN_CACHE")
    with tempfile.TemporaryDirectory() as scratch:
        def build(folder, builder, params=cell):
            os.environ["SENSORPLAN_CACHE"] = str(Path(scratch, folder))
            codegen._build_library = builder
            mpc = InformationMPC(params, horizon=3)
            mpc.ocp.solver("ipopt", mpc.options)
            return mpc

        def linked():  # the cell's library is new every time; the sibling's structure object stays
            for library in Path(scratch, "fast", "casadi").glob("nlp_*.so"):
                library.unlink()
            return build("fast", linking)

        runs = iter(range(10 * repeats))
        try:
            build("fast", linking, sibling)  # the structure object, compiled once (outside the timing)
            fast_s, slow_s, fast, slow = time_pair(
                linked, lambda: build(f"direct{next(runs)}", reference.build_library), repeats)
            loops = [simulate(mpc, params=cell, steps=40, seed=3) for mpc in (fast, slow)]  # solvers loaded
        finally:
            codegen._build_library = linking
            if saved is None:
                os.environ.pop("SENSORPLAN_CACHE", None)
            else:
                os.environ["SENSORPLAN_CACHE"] = saved
    assert np.array_equal(loops[0].controls, loops[1].controls) and np.array_equal(loops[0].estimate, loops[1].estimate)
    return {"kernel": "MPC NLP library, new cell", "size": "4 MB of C, linked vs compiled -O1", "fast_s": fast_s,
            "reference_s": slow_s}


def bench_dpgp_compiled(repeats: int) -> dict:
    """The compiled Gibbs chain against the previous Python block-updated chain, default settings 200/40/5."""
    from sensorplan.solvers.camera.dpgp import GibbsData, GibbsSettings, sample_assignments
    from sensorplan.solvers.camera.mission import prior_tracks

    reference = load_reference("camera", "reference_dpgp_blocks")
    settings = GibbsSettings()
    tracks = prior_tracks("IIP", np.random.default_rng(7)) + prior_tracks("LIP", np.random.default_rng(8))
    data = GibbsData([t.thinned(settings.max_points) for t in tracks], settings.length_scale)
    sample_assignments(data, np.random.default_rng(0), GibbsSettings(burn_in=1, samples=1))  # load the compiled chain
    fast_s, slow_s, fast, slow = time_pair(
        lambda: sample_assignments(data, np.random.default_rng(1), settings),
        lambda: reference.sample_assignments(data, np.random.default_rng(1), settings), repeats)
    assert fast == slow, "the compiled chain left the Python block chain"
    return {"kernel": "dpgp Gibbs chain, compiled", "size": f"{len(tracks)} tracks, 400 sweeps", "fast_s": fast_s,
            "reference_s": slow_s}


def bench_gp_predict(repeats: int) -> dict:
    """GP mean and variance (3.30)-(3.31) at 50 particles, 200 times: LAPACK trtrs directly vs solve_triangular."""
    from scipy.linalg import solve_triangular

    from sensorplan.models.gp import fit_gp, se_kernel

    rng = np.random.default_rng(3)
    positions = rng.uniform(0, 20, (300, 2))
    gp = fit_gp(positions, rng.standard_normal((300, 2)), 0.05, 4.0)
    clouds = [rng.uniform(0, 20, (50, 2)) for _ in range(200)]

    def reference():
        out = []
        for x in clouds:
            kx = se_kernel(x, gp.positions, gp.length_scale)
            w = solve_triangular(gp.chol, kx.T, lower=True)
            out.append((kx @ gp.alpha, np.maximum(1.0 - np.sum(w**2, axis=0), 0.0)))
        return out

    fast_s, slow_s, fast, slow = time_pair(lambda: [gp.predict(x) for x in clouds], reference, repeats)
    assert all(np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) for a, b in zip(fast, slow))
    return {"kernel": "GP predict (trtrs direct)", "size": "300-point field, 200 x 50 particles", "fast_s": fast_s,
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


BENCHES = {"dpgp": bench_dpgp, "dpgp-compiled": bench_dpgp_compiled, "gp-predict": bench_gp_predict,
           "rectangle": bench_rectangle, "ekl_levels": bench_ekl_levels,
           "simulate": bench_simulate, "team": bench_team, "a1": bench_a1, "adp-jacobian": bench_adp_jacobian,
           "adp-sensor": bench_adp_sensor, "adp-chapter6": bench_adp_chapter6,
           "adp-critic-phase": bench_adp_critic_phase, "goals": bench_goals,
           "cells": bench_cells, "chain": bench_chain, "nlp-library": bench_nlp_library, "dijkstra": bench_dijkstra,
           "legs": bench_legs, "fov": bench_fov, "sphere": bench_sphere}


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
