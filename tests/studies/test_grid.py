"""Grid expansion, point keys and seeds: a point's identity is its parameters."""
import numpy as np
import pytest

from sensorplan.models.errors import InputError
from sensorplan.studies import engine, grid


def test_adding_axis_values_keeps_every_other_seed_and_hash(toy):
    small = engine.make_plan(toy, set_items=["omega=2,3"])
    large = engine.make_plan(toy, set_items=["omega=1,2,3,5"])
    by_key = {(t.point_key, t.replicate): (t.seed, t.param_hash) for t in large.tasks}
    for t in small.tasks:
        assert by_key[(t.point_key, t.replicate)] == (t.seed, t.param_hash)
    assert len({t.seed for t in large.tasks}) == len(large.tasks)  # every row its own stream


def test_seed_offset_and_version_change_the_rows():
    point = {"a": 1, "b": 0.5}
    s0 = grid.derive_seed("s", point, 0, 0)
    assert s0 == grid.derive_seed("s", dict(reversed(list(point.items()))), 0, 0)  # order-free
    assert s0 != grid.derive_seed("s", point, 1, 0)
    assert s0 != grid.derive_seed("s", point, 0, 1)
    assert s0 != grid.derive_seed("t", point, 0, 0)
    assert 0 <= s0 < 2 ** 63
    assert grid.param_hash("s", "1", "k", 0, s0) != grid.param_hash("s", "2", "k", 0, s0)


def test_seed_ignores_gives_common_random_numbers():
    a = grid.derive_seed("s", {"method": "x", "n": 3}, 2, 0, ignore=("method",))
    b = grid.derive_seed("s", {"method": "y", "n": 3}, 2, 0, ignore=("method",))
    c = grid.derive_seed("s", {"method": "y", "n": 4}, 2, 0, ignore=("method",))
    assert a == b != c


def test_expand_is_the_cartesian_product_in_declared_order():
    points = grid.expand({"a": [1, 2], "b": ["x", "y", "z"]})
    assert len(points) == 6 and points[0] == {"a": 1, "b": "x"} and points[-1] == {"a": 2, "b": "z"}


def test_quick_grid_axes_default_to_the_first_full_value(toy):
    plan = engine.make_plan(toy, quick=True)
    assert plan.grid == {"omega": [1, 2], "damping": [0.1], "steps": [200], "delay_s": [0.0]}
    assert len(plan.tasks) == 2 * toy.quick_replicates


def test_set_coerces_by_axis_type(toy):
    plan = engine.make_plan(toy, set_items=["damping=1", "omega=4", "replicates=3"], seed=5)
    assert plan.grid["damping"] == [1.0] and isinstance(plan.grid["damping"][0], float)
    assert plan.grid["omega"] == [4] and plan.replicates == 3 and plan.base_seed == 5


def test_config_file_and_set_precedence(toy, tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('replicates = 4\nseed = 2\n[grid]\nomega = [3, 5]\ndamping = 1\n')
    plan = engine.make_plan(toy, config=str(path), set_items=["omega=8"])
    assert plan.grid["omega"] == [8] and plan.grid["damping"] == [1.0]
    assert plan.replicates == 4 and plan.base_seed == 2
    yaml_path = tmp_path / "c.yaml"
    yaml_path.write_text("grid:\n  omega: [2]\n")
    assert engine.make_plan(toy, config=str(yaml_path)).grid["omega"] == [2]


@pytest.mark.parametrize("item", ["omega=1.5", "nope=1", "omega=", "omega=1,,2", "omega=1,1", "damping=nan",
                                  "replicates=0", "replicates=x", "=3", "omega"])
def test_bad_set_items_raise_input_error(toy, item):
    with pytest.raises(InputError):
        engine.make_plan(toy, set_items=[item])


def test_numpy_axis_values_are_accepted():
    assert grid.check_axis("a", list(np.array([1.0, 2.0])), "f") == [1.0, 2.0]


def test_excluded_points_are_left_out_and_the_others_keep_their_seeds(toy):
    import dataclasses

    trimmed = dataclasses.replace(toy, exclude=({"omega": 3, "damping": 0.3},))
    full = engine.make_plan(toy, set_items=["omega=2,3", "damping=0.1,0.3"])
    plan = engine.make_plan(trimmed, set_items=["omega=2,3", "damping=0.1,0.3"])
    kept = {(t.point_key, t.replicate): (t.seed, t.param_hash) for t in full.tasks}
    assert all(not (t.point["omega"] == 3 and t.point["damping"] == 0.3) for t in plan.tasks)
    assert len(plan.tasks) == len(full.tasks) * 3 // 4 and plan.n_points == 3 and full.n_points == 4
    assert all(kept[(t.point_key, t.replicate)] == (t.seed, t.param_hash) for t in plan.tasks)
    assert plan.describe()["exclude"] == [{"omega": 3, "damping": 0.3}]
