"""The local planner's fast paths give the bits of the full runs: one moving robot among standing
ones evaluates its own step (not the whole team's), and a leg used up to its first near step
stops there (tests/potential/reference_simulation.py keeps the team-wide loop)."""
import numpy as np
import pytest
import shapely

from sensorplan.models import geometry as geo
from sensorplan.ocp import codegen
from sensorplan.solvers.potential.controller import ObstacleSlots, SoloStepper, TeamStepper, simulate
from sensorplan.solvers.potential.roadmap import local_planner
from sensorplan.solvers.potential.treasure_hunt import draw_scenario


def _same(a, b, upto=None):
    k = len(a.t) if upto is None else upto
    for name in ("t", "chi", "u", "mode", "lyap", "lyap_dot", "rho"):
        np.testing.assert_array_equal(getattr(a, name)[:k], getattr(b, name)[:k])


def _legs(seed, n_legs):
    """Legs between random free poses of a treasure-hunt workspace, two other robots standing."""
    scenario = draw_scenario(np.random.default_rng(seed), 27, 17)
    ws, rng, robot = scenario.workspace, np.random.default_rng(seed + 100), geo.Robot()
    single = geo.Workspace(ws.width, ws.height, ws.targets[:1], ws.obstacles, np.array([0.3]))
    for _ in range(n_legs):
        start = np.r_[geo.free_configuration(rng, ws, robot), 0.0]
        goal = start[:3] + np.r_[rng.uniform(-6, 6, 2), 0.0]
        yield single, start, goal, scenario.starts[1:, :2]


@pytest.mark.parametrize("seed", [0, 1])
def test_one_robot_among_standing_ones_is_its_team_column(seed, reference_simulation):
    for ws, start, goal, standing in _legs(seed, 3):
        planner = local_planner(ws, n_others=len(standing))
        kwargs = dict(t_final=6.0, xi=[goal[:2]], beta=[np.array([goal[2]])], measure=False, standing=standing)
        fast = simulate(planner, ws, start, t_final=6.0, xi=goal[:2], beta=np.array([goal[2]]), measure=False,
                        standing=standing)
        _same(fast, reference_simulation.simulate_team(planner, ws, [start], **kwargs)[0])


@pytest.mark.parametrize("seed", [2, 3])
def test_a_leg_stopped_at_its_first_near_step_is_the_prefix_of_the_full_leg(seed):
    stopped_early = 0
    for ws, start, goal, standing in _legs(seed, 4):
        planner = local_planner(ws, n_others=len(standing))
        args = dict(t_final=15.0, xi=goal[:2], beta=np.array([goal[2]]), measure=False, standing=standing)
        full = simulate(planner, ws, start, **args)
        short = simulate(planner, ws, start, stop_when_near=True, **args)
        near = np.flatnonzero(full.mode > 0)
        assert len(short.t) == (near[0] + 1 if near.size else len(full.t))
        _same(short, full, upto=len(short.t))
        stopped_early += len(short.t) < len(full.t)
    assert stopped_early > 0


def test_slot_overflow_rules_out_the_early_stop():
    """Six obstacles around one point overflow five slots there: the run is not cut short."""
    ring = [shapely.Point(30 + 2.2 * np.cos(a), 30 + 2.2 * np.sin(a)).buffer(0.5, quad_segs=2)
            for a in np.linspace(0, 2 * np.pi, 7)[:-1]]
    ws = geo.Workspace(60.0, 60.0, (shapely.box(5, 5, 6, 6),), tuple(ring), np.array([0.3]))
    planner = local_planner(ws)
    assert not ObstacleSlots(ws, planner).never_overflows()
    far = geo.Workspace(60.0, 60.0, ws.targets, tuple(ring[:5]), ws.values)
    assert ObstacleSlots(far, local_planner(far)).never_overflows()
    args = dict(t_final=4.0, xi=np.array([10.0, 10.0]), beta=np.array([0.0]), measure=False)
    short = simulate(planner, ws, np.array([10.2, 10.0, 0.0, 0.0]), stop_when_near=True, **args)
    assert short.mode[0] > 0 and len(short.t) == 81  # near at once, yet the full 4 s


@pytest.mark.slow
def test_compiled_solo_step_is_the_virtual_machine_team_column(monkeypatch, tmp_path):
    """With compilation on, the compiled step of the moving robot gives the team's column bit for bit."""
    monkeypatch.setenv("SENSORPLAN_COMPILE", "1")
    monkeypatch.setenv("SENSORPLAN_CACHE", str(tmp_path))
    ws, start, goal, standing = next(_legs(4, 1))
    planner = local_planner(ws, n_others=2)
    if not codegen.find_compiler() or planner.solo.is_a("SXFunction"):
        pytest.skip("no C compiler")
    solo, team = SoloStepper(planner), TeamStepper(planner)
    rng = np.random.default_rng(0)
    for stepper in (solo, team):
        stepper.dt[:], stepper.V[:], stepper.size[:] = 0.05, 0.3, (60.0, 60.0)
    for _ in range(50):
        chi = np.r_[start[:2] + rng.uniform(-3, 3, 2), rng.uniform(-3, 3), rng.uniform(-2, 2)]
        for stepper in (solo, team):
            stepper.chi[0], stepper.chi[1:, :2] = chi, standing
            stepper.xi[0], stepper.beta[0], stepper.active[0] = goal[:2], goal[2], 1.0
            stepper.dilated[0] = np.tile(goal[:2], len(stepper.dilated[0]) // 2)
            stepper.slots[0] = ObstacleSlots(ws, planner).select(chi)
            stepper.evaluate()
        for a, b in zip(solo.out, team.out):
            np.testing.assert_array_equal(a[0], b[0])
