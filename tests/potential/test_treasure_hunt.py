"""Treasure hunt pieces: beliefs and V_i (4.8) from models.sensors, N_c (5.1), the team, baselines, the quick study."""
import numpy as np
import pytest

from sensorplan.models import sensors, unicycle
from sensorplan.models.errors import InputError
from sensorplan.models.geometry import Robot
from sensorplan.solvers.potential.treasure_hunt import (
    Classification, GPR, N_ROBOTS, V_FLOOR, draw_classification, draw_scenario, run_method)
from sensorplan.solvers.potential.baselines.rrit import RRITParameters, importance
from sensorplan.studies.catalog import treasure_hunt as study


def test_scenario_beliefs_and_values_come_from_the_sensor_model():
    cls = draw_classification(np.random.default_rng(0), 40)
    assert np.allclose(cls.values, np.maximum(
        sensors.expected_information_value(cls.prior, cls.condition, GPR), V_FLOOR))
    assert np.all(cls.values <= np.log(2) + 1e-12)  # nats: at most H(theta) of a binary class
    measured = {0, 3, 7}
    b = cls.beliefs(measured)
    for i in range(40):
        expected = sensors.posterior(cls.prior[i], cls.z[i], cls.condition[i], GPR) if i in measured else cls.prior[i]
        assert np.allclose(b[i], expected)
    assert cls.performance(set()) == 0
    assert cls.performance(measured) == sensors.classification_performance(cls.truth, cls.prior, b)


def test_nc_counts_gpr_minus_ir_correct():
    cls = Classification(truth=np.array([0, 1]), prior=np.array([[0.4, 0.6], [0.3, 0.7]]),
                            condition=np.array([0, 0]), z=np.array([3, 0]), values=np.ones(2))
    assert cls.performance(set()) == 0
    assert cls.performance({0}) == 1  # a strong return in dry soil fixes target 0
    assert cls.performance({0, 1}) == 1  # target 1 was already right


def test_team_paths_keep_apart_and_metrics_come_from_the_sensor_module():
    scenario = draw_scenario(np.random.default_rng(2), 12, 6)
    paths = []
    row = run_method(scenario, "IP", 10.0, np.random.default_rng(0), paths=paths)
    assert len(paths) == N_ROBOTS
    assert row["D"] == pytest.approx(sum(sensors.distance_travelled(p) for p in paths))
    assert row["eta"] == pytest.approx(sensors.sensor_efficiency(row["N_c"], row["D"]))
    n = min(len(p) for p in paths)
    gaps = [np.linalg.norm(paths[a][:n, :2] - paths[b][:n, :2], axis=1).min() for a, b in ((0, 1), (0, 2), (1, 2))]
    assert min(gaps) > 2 * Robot().radius  # (4.15): the robots never overlap while moving together


def test_rrit_importance_prefers_far_in_exploration_and_targets_in_exploitation():
    p = RRITParameters()
    cand = np.array([[1.0, 0.0], [6.0, 0.0], [0.0, 6.0]])
    assert np.argmax(importance(cand, [0, 0], np.array([[0.0, 6.5]]), np.array([0.5]), False, p)) in (1, 2)
    assert np.argmax(importance(cand, [0, 0], np.array([[0.0, 6.5]]), np.array([0.5]), True, p)) == 2


def test_study_quick_point_and_claims(tmp_path):
    point = {"density": "obs-medium/tgt-low", "horizon": 20.0, "methods": "IP,RRT,PF"}
    row = study.run(point, 3)
    assert "IRD_D" not in row
    for method in ("IP", "RRT", "PF"):
        assert 0 < row[f"{method}_D"] <= N_ROBOTS * unicycle.V_MAX * point["horizon"]  # deviations.md, Table 5.2
        assert row[f"{method}_measured"] >= 0
        assert row[f"{method}_eta"] == pytest.approx(100 * row[f"{method}_N_c"] / row[f"{method}_D"])
    import pandas as pd
    table = pd.DataFrame([{**point, "replicate": 0, **row}, {**point, "replicate": 1, **row}])
    for claim in study.STUDY.claims:
        family, cell = claim.evaluate(table)
        assert cell.verdict == "inconclusive" and family.verdict == "inconclusive"  # 2 workspaces < min n
    assert study.plot_table(table, tmp_path)[0].exists()
    with pytest.raises(InputError):
        run_method(draw_scenario(np.random.default_rng(0), 5, 3), "nope", 5.0, np.random.default_rng(0))


@pytest.mark.slow
def test_paths_figure(tmp_path):
    import pandas as pd
    table = pd.DataFrame([{"density": "obs-medium/tgt-low", "horizon": 20.0}])
    assert study.plot_paths(table, tmp_path)[0].exists()


def test_ird_roadmap_edges_are_collision_free():
    from shapely import LineString
    from sensorplan.models.geometry import Robot, random_workspace
    from sensorplan.solvers.potential.baselines.ird import IRDParameters, build_prm
    ws = random_workspace(np.random.default_rng(4), 6, 6, width=30, height=30)
    G, pts = build_prm(ws, np.random.default_rng(5), IRDParameters(n_milestones=80))
    assert G.number_of_edges() > 50
    for a, b in G.edges:
        swept = LineString([pts[a], pts[b]]).buffer(Robot().radius)
        assert not any(o.intersects(swept) for o in ws.obstacles)


def test_cell_decomposition_cells_are_free_and_cover_the_free_space():
    import shapely
    from sensorplan.models.geometry import Robot, c_obstacle, random_workspace, target_goal
    from sensorplan.solvers.potential.baselines.cell_decomposition import (
        connectivity_graph, decompose)
    ws = random_workspace(np.random.default_rng(6), 5, 5, width=30, height=30)
    robot = Robot()
    slices = [target_goal(t, robot, (15, 15), ws).slice for t in ws.targets]
    observed, void = decompose(ws, robot, slices)
    free = ws.bounds.buffer(-robot.radius).difference(shapely.union_all([c_obstacle(o, robot) for o in ws.obstacles]))
    total = sum(c.area for c in observed + void)
    assert total == pytest.approx(free.area, rel=1e-6)
    assert all(c.area > 0 for c in observed) and observed
    G, pts = connectivity_graph(observed + void)
    assert G.number_of_edges() >= len(observed + void) - 1


def test_graph_following_replans_from_where_the_robot_is():
    """Regression: a leg that timed out used to count as reaching its node, so the robot
    ping-ponged between sliver-cell waypoints (here 100 s without reaching its one target)."""
    from sensorplan.solvers.potential.baselines.cell_decomposition import (
        run_cell_decomposition)
    seeds = np.random.SeedSequence(3).spawn(6)
    scenario = draw_scenario(np.random.default_rng(seeds[0]), 27, 17)
    assert scenario.assigned[1] == [25]
    measured, states = run_cell_decomposition(scenario.workspace, scenario.starts[1], [25], 100.0)
    assert 25 in measured and measured[25] < 60.0
    assert np.linalg.norm(states[-1, :2] - states[0, :2]) > 10.0


def test_settled_leg_ends_at_the_goal_heading():
    from sensorplan.models.geometry import random_workspace
    from sensorplan.solvers.potential.baselines.waypoint_legs import WaypointRobot
    ws = random_workspace(np.random.default_rng(2), 3, 0, width=20, height=20)
    robot = WaypointRobot(ws, np.array([5.0, 5.0, 0.0, 0.0]), [0])
    assert robot.drive(np.array([8.0, 5.0]), 2.0, 30.0, settle=True)
    assert abs(np.angle(np.exp(1j * (robot.chi[2] - 2.0)))) <= robot.heading_tolerance
    assert np.linalg.norm(robot.chi[:2] - [8.0, 5.0]) <= robot.planner.gains.epsilon_exit


def test_ip_against_rrt_and_pf_is_judged_per_cell():
    import pandas as pd
    rng = np.random.default_rng(0)
    rows = []
    for k in range(6):
        row = {"density": "obs-low/tgt-medium", "horizon": 20.0, "replicate": k}
        for method, level in (("IP", 3.0), ("RRT", 1.0), ("PF", 0.5), ("IRD", 3.5), ("CD", 2.0)):
            row[f"{method}_eta"] = level + 0.1 * rng.standard_normal()
        rows.append(row)
    table = pd.DataFrame(rows).assign(status="ok")
    by_id = {c.id: c for claim in study.STUDY.claims if claim.id.endswith("-eta") for c in claim.evaluate(table)}
    for other in ("rrt", "pf"):
        cell = by_id[f"ip-beats-{other}-eta/density=obs-low-tgt-medium,horizon=20"]
        assert cell.verdict == "reproduced" and cell.n == 6  # IRD above IP does not enter these claims
        assert by_id[f"ip-beats-{other}-eta"].verdict == "inconclusive"  # 1 of the 10 cells of Table 5.2
