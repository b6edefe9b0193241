"""The fast geometry and graph kernels of the treasure hunt give the bits of their slow
references (tests/potential/reference_geometry.py; networkx's Dijkstra)."""
import networkx as nx
import numpy as np
import pytest
import shapely

from sensorplan.models.geometry import Robot
from sensorplan.solvers.potential.baselines.shortest_paths import AdjacencyArrays
from sensorplan.solvers.potential.controller import TargetFinder
from sensorplan.solvers.potential.treasure_hunt import draw_scenario


@pytest.fixture(scope="module")
def reference_geometry(load_reference):
    return load_reference(__file__, "reference_geometry")


def test_fov_polygon_has_the_coordinates_of_the_affinity_transforms(reference_geometry):
    rng = np.random.default_rng(0)
    robot = Robot()
    angles = np.r_[rng.uniform(-10, 10, 200), np.arange(-8, 9) * np.pi / 2, 0.0, -0.0, 1e-17, np.pi]
    for theta in angles:
        q = np.r_[rng.uniform(-5, 65, 2), theta]
        fast, slow = robot.fov_polygon(q), reference_geometry.fov_polygon(robot, q)
        np.testing.assert_array_equal(shapely.get_coordinates(fast), shapely.get_coordinates(slow))
        assert np.array_equal(np.signbit(shapely.get_coordinates(fast)), np.signbit(shapely.get_coordinates(slow)))


def test_targets_seen_and_c_obstacles_are_the_references(reference_geometry):
    scenario = draw_scenario(np.random.default_rng(3), 40, 17)
    ws, robot = scenario.workspace, Robot()
    finder = TargetFinder(ws, robot)
    rng = np.random.default_rng(1)
    active = rng.uniform(size=len(ws.targets)) > 0.2
    hits = 0
    for _ in range(400):
        q = np.r_[rng.uniform(0, 60, 2), rng.uniform(-np.pi, np.pi)]
        near = finder.near(q[None, :2])[0]
        fast = finder.seen_among(q, active, near)
        assert fast == reference_geometry.seen_among(finder, q, active, near)
        hits += len(fast)
    assert hits > 0
    for fast, slow in zip(ws.c_obstacles(robot.radius), reference_geometry.c_obstacles(ws, robot), strict=True):
        assert shapely.equals_exact(fast, slow, tolerance=0.0)


def _random_graph(rng, n, p, zero_share):
    """An undirected graph with small integer lengths (many exact ties), some of them zero."""
    G = nx.Graph()
    G.add_nodes_from(rng.permutation(n).tolist())  # adjacency order is not node order
    for u in range(n):
        for v in range(u, n):
            if rng.uniform() < p:
                length = 0.0 if rng.uniform() < zero_share else float(rng.integers(1, 4))
                G.add_edge(int(v), int(u), length=length) if rng.uniform() < 0.5 else G.add_edge(u, v, length=length)
    return G


@pytest.mark.parametrize("seed", range(12))
def test_dijkstra_has_networkx_distances_and_first_predecessors(seed):
    """Distances and the first predecessor of every node (the one networkx's paths follow) from a
    temporary source, on graphs with exact ties, zero-length arcs, self-loops and unreached nodes."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 60))
    G = _random_graph(rng, n, float(rng.uniform(0.03, 0.3)), zero_share=[0.0, 0.2, 0.5][seed % 3])
    links = rng.choice(n, size=int(rng.integers(1, min(n, 8))), replace=False).tolist()
    lengths = [float(rng.integers(0, 3)) for _ in links]
    dist, first = AdjacencyArrays(G).dijkstra(links, lengths)
    source = "here"
    G.add_edges_from((source, j, {"length": d}) for j, d in zip(links, lengths))
    pred, expected = nx.dijkstra_predecessor_and_distance(G, source, weight="length")
    nodes = [v for v in G if v != source]
    assert {v: float(dist[k]) for k, v in enumerate(nodes) if np.isfinite(dist[k])} == \
        {v: d for v, d in expected.items() if v != source}
    for k, v in enumerate(nodes):
        if v in pred:
            assert (source if first[k] == -1 else nodes[first[k]]) == pred[v][0]
        else:
            assert first[k] == -2
