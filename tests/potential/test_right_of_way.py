"""Right-of-way rule of the team simulation: an extra clearance in (4.15) makes one robot yield."""
import numpy as np
import pytest

from sensorplan.models.errors import InputError
from sensorplan.solvers.potential.controller import closed_loop_for, simulate_team, yield_clearances
from sensorplan.solvers.potential.scenarios import narrow_passage
from sensorplan.studies.catalog import ip_narrow_passage as npp


def test_robot_yields_to_every_robot_of_lower_index():
    np.testing.assert_array_equal(yield_clearances(0, 3, 0.5), [0.0, 0.0])
    np.testing.assert_array_equal(yield_clearances(1, 3, 0.5), [0.5, 0.0])
    np.testing.assert_array_equal(yield_clearances(2, 3, 0.5), [0.5, 0.5])
    ws, starts = narrow_passage(5.0)
    with pytest.raises(InputError):
        simulate_team(closed_loop_for(ws, n_robots=2), ws, starts, 1.0, yield_clearance=-1.0)


def test_in_the_5m_passage_robot_2_gives_way_and_both_measure():
    """Gap 5 m (single lane for the potential): with the rule robot 1 never backs off along the
    passage, robot 2 backs off by more than a metre, both measure within T_FINAL, no collision."""
    point = {"gap": 5.0, "rule": "yield"}
    ws, (a, b) = npp.simulate_point(point, 0)
    back_a = np.max(a.chi[:, 0] - np.minimum.accumulate(a.chi[:, 0]))  # robot 1 drives to -x
    back_b = np.max(np.maximum.accumulate(b.chi[:, 0]) - b.chi[:, 0])  # robot 2 drives to +x
    assert back_a < 1e-6 and back_b > 1.0
    row = npp.run(point, 0)
    assert row["both_measured"] and not row["collision"] and row["robot_clearance"] > 0.5
