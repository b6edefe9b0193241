"""The multiple-shooting core: independent transcriptions agree, declarations are checked, failures are typed."""
import itertools

import casadi as ca
import numpy as np
import pytest
import scipy.integrate

from sensorplan.models.errors import InputError, SolverError
from sensorplan.ocp.problem import OCP, FreeTime

TOL = {"ipopt.tol": 1e-10}
T, N, M = 10.0, 20, 4


def vdp(x, u):
    return ca.vertcat((1 - x[1] ** 2) * x[0] - x[1] + u, x[0])


def core_vdp(N=N, M=M, integrator="rk4"):
    ocp = OCP(N=N, T=T)
    x = ocp.state("x", 2)
    u = ocp.control("u")
    x0 = ocp.parameter("x0", 2)
    ocp.set_ode(vdp(x, u), integrator=integrator, substeps=M)
    ocp.add_stage_cost(x[0] ** 2 + x[1] ** 2 + u ** 2)
    ocp.subject_to_initial(x == x0)
    ocp.set_bounds(u, -1, 1)
    ocp.set_bounds(x[0], -0.25, np.inf)
    return ocp


def single_shooting_vdp(x0=(0.0, 1.0)):
    """Independent single shooting: the controls are the only unknowns, the states a recursion."""
    U = ca.SX.sym("U", N)
    h = T / N / M
    x, J, g = ca.SX(ca.DM(x0)), 0, []
    for k in range(N):
        for _ in range(M):
            def rhs(z):
                return vdp(z, U[k]), z[0] ** 2 + z[1] ** 2 + U[k] ** 2
            k1, q1 = rhs(x)
            k2, q2 = rhs(x + h / 2 * k1)
            k3, q3 = rhs(x + h / 2 * k2)
            k4, q4 = rhs(x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            J = J + h / 6 * (q1 + 2 * q2 + 2 * q3 + q4)
        g.append(x[0])
    solver = ca.nlpsol("ss", "ipopt", {"x": U, "f": J, "g": ca.vertcat(*g)},
                       {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, **TOL})
    res = solver(x0=0, lbx=-1, ubx=1, lbg=-0.25, ubg=np.inf)
    return float(res["f"]), np.asarray(res["x"]).ravel()


def collocation_vdp(N_col, d=3):
    """Independent Legendre collocation of degree d, x1 >= -0.25 at the nodes."""
    tau = np.append(0, ca.collocation_points(d, "legendre"))
    C, D, B = np.zeros((d + 1, d + 1)), np.zeros(d + 1), np.zeros(d + 1)
    for j in range(d + 1):
        p = np.poly1d([1])
        for r in range(d + 1):
            if r != j:
                p *= np.poly1d([1, -tau[r]]) / (tau[j] - tau[r])
        D[j] = p(1.0)
        C[j] = np.polyder(p)(tau)
        B[j] = np.polyint(p)(1.0)
    h = T / N_col
    w, lbw, ubw, g, J = [], [], [], [], 0
    Xk = ca.SX.sym("X0", 2)
    w.append(Xk)
    lbw += [0, 1]
    ubw += [0, 1]
    for k in range(N_col):
        Uk = ca.SX.sym(f"U{k}")
        Xc = [ca.SX.sym(f"X{k}_{j}", 2) for j in range(d)]
        w += [Uk, *Xc]
        lbw += [-1] + [-np.inf] * 2 * d
        ubw += [1] + [np.inf] * 2 * d
        Xend = D[0] * Xk
        for j in range(1, d + 1):
            xp = C[0, j] * Xk + sum(C[r + 1, j] * Xc[r] for r in range(d))
            g.append(h * vdp(Xc[j - 1], Uk) - xp)
            J = J + B[j] * h * (Xc[j - 1][0] ** 2 + Xc[j - 1][1] ** 2 + Uk ** 2)
            Xend = Xend + D[j] * Xc[j - 1]
        Xk = ca.SX.sym(f"X{k + 1}", 2)
        w.append(Xk)
        lbw += [-0.25, -np.inf]
        ubw += [np.inf, np.inf]
        g.append(Xend - Xk)
    solver = ca.nlpsol("col", "ipopt", {"x": ca.vertcat(*w), "f": J, "g": ca.vertcat(*g)},
                       {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, **TOL})
    res = solver(x0=0, lbx=lbw, ubx=ubw, lbg=0, ubg=0)
    return float(res["f"])


def test_single_shooting_gives_the_same_optimum():
    reference, u_ref = single_shooting_vdp()
    sol = core_vdp().solve(params={"x0": [0, 1]}, options=TOL)
    assert abs(sol.cost - reference) / reference <= 1e-8
    np.testing.assert_allclose(sol.u.ravel(), u_ref, atol=1e-6)


def test_collocation_and_cvodes_agree_with_rk4_to_discretisation_accuracy():
    # the continuous problem with piecewise-constant controls on 20 intervals, three ways:
    rk4 = core_vdp().solve(params={"x0": [0, 1]}, options=TOL).cost
    cvodes = core_vdp(integrator="cvodes").solve(params={"x0": [0, 1]}, options=TOL).cost
    colloc = collocation_vdp(N_col=20)
    assert abs(rk4 - cvodes) / cvodes < 2e-6  # RK4 with h = 0.125 s against CVODES at 1e-10 (3.5e-7)
    assert abs(colloc - cvodes) / cvodes < 2e-6  # degree-3 Legendre collocation per interval (2.2e-7)


def test_one_build_serves_many_parameter_values():
    ocp = core_vdp()
    a = ocp.solve(params={"x0": [0, 1]}, options=TOL)
    b = ocp.solve(params={"x0": [0.2, -0.5]}, options=TOL)
    assert len(ocp._solvers) == 1
    np.testing.assert_allclose(b.x[0], [0.2, -0.5], atol=1e-12)
    assert abs(a.cost - b.cost) > 1e-3
    warm = ocp.solve(params={"x0": [0.2, -0.5]}, guess=b, options=TOL)
    assert warm.iterations < b.iterations and abs(warm.cost - b.cost) < 1e-9


def test_time_symbol_and_sampling():
    # xdot = t (time-varying), quadrature of x: RK4 is exact for these polynomials
    ocp = OCP(N=4, T=2.0, t0=1.0)
    x = ocp.state("x")
    u = ocp.control("u")
    ocp.set_ode(ocp.t + u)
    ocp.add_stage_cost(u ** 2)
    ocp.subject_to_initial(x == 0)
    sol = ocp.solve()
    t = np.linspace(1.0, 3.0, 9)
    np.testing.assert_allclose(sol.x.ravel(), (sol.t ** 2 - 1) / 2, atol=1e-12)
    xs, us = sol.sample(t)
    np.testing.assert_allclose(xs.ravel(), (t ** 2 - 1) / 2, atol=1e-12)
    assert us.shape == (9, 1)
    with pytest.raises(InputError, match="t_fine"):
        sol.sample([0.5])  # before t0 = 1
    np.testing.assert_allclose(sol.value(x ** 2).ravel(), sol.x.ravel() ** 2)
    assert sol.value(u).shape == (4, 1)


def test_sample_reintegrates_between_nodes():
    sol = core_vdp(M=8).solve(params={"x0": [0, 1]})
    t_mid = sol.t[5] + 0.3
    xs, _ = sol.sample([t_mid])
    exact = scipy.integrate.solve_ivp(lambda t, z: np.asarray(vdp(z, sol.u[5, 0])).ravel().astype(float),
                                      (sol.t[5], t_mid), sol.x[5], rtol=1e-12, atol=1e-12).y[:, -1]
    np.testing.assert_allclose(xs[0], exact, atol=1e-8)


def double_integrator(N=40, horizon_in_path=False):
    """Minimum time from rest at 0 to rest at 1 with |a| <= 1: bang-bang, T = 2."""
    ocp = OCP(N=N, T=FreeTime(guess=1.0, lb=0.1, ub=10))
    p, v = ocp.state("p"), ocp.state("v")
    a = ocp.control("a")
    ocp.set_ode(ca.vertcat(v, a))
    ocp.minimize_time()
    ocp.set_bounds(a, -1, 1)
    ocp.subject_to_initial(ca.vertcat(p, v) == [0, 0])
    ocp.subject_to_final(ca.vertcat(p, v) == [1, 0])
    if horizon_in_path:  # a path constraint that uses the horizon: one T per node in fatrop's form
        ocp.subject_to(v * ocp.T <= 10)
    return ocp


def test_minimum_time_double_integrator_is_bang_bang():
    sol = double_integrator().solve(options=TOL)
    assert abs(sol.T - 2.0) < 1e-8  # exact for an even N: switch at the midpoint
    assert sol.t[-1] == pytest.approx(2.0)


def test_discrete_controls_with_bonmin_match_enumeration():
    target = np.array([0.4, 1.8, 2.1, 1.2])
    ocp = OCP(N=4, T=4.0)
    x = ocp.state("x")
    k = ocp.control("k", discrete=True)
    ocp.set_discrete(x + k)
    ocp.set_bounds(k, -1, 1)
    ref = ocp.parameter("ref", 4)
    ocp.subject_to_initial(x == 0)
    # cost on x_{k+1}: written through the dynamics
    stage = sum((ocp.t == i) * (x + k - ref[i]) ** 2 for i in range(4))
    ocp.add_stage_cost(stage)
    sol = ocp.solve(params={"ref": target}, solver="bonmin")
    best = min(itertools.product([-1, 0, 1], repeat=4),
               key=lambda ks: np.sum((np.cumsum(ks) - target) ** 2))
    np.testing.assert_allclose(sol.u.ravel(), best, atol=1e-6)
    assert sol.cost == pytest.approx(np.sum((np.cumsum(best) - target) ** 2), abs=1e-6)


def test_solver_failure_raises_with_status_or_returns_unsuccessful():
    ocp = OCP(N=10, T=1.0)
    x = ocp.state("x")
    u = ocp.control("u")
    ocp.set_ode(u)
    ocp.set_bounds(u, -1, 1)
    ocp.subject_to_initial(x == 0)
    ocp.subject_to_final(x == 5)  # unreachable in 1 s at |u| <= 1
    with pytest.raises(SolverError) as info:
        ocp.solve(solver="ipopt")
    assert info.value.status == "Infeasible_Problem_Detected" and info.value.solver == "ipopt"
    sol = ocp.solve(solver="ipopt", strict=False)
    assert not sol.success and sol.status == "Infeasible_Problem_Detected"
    with pytest.raises(SolverError) as info:  # the default (fatrop) fails too, with its own status
        ocp.solve()
    assert info.value.solver == "fatrop" and info.value.status


def test_declaration_errors_name_the_field():
    ocp = OCP(N=5, T=1.0)
    x = ocp.state("x", 2)
    u = ocp.control("u")
    stranger = ca.SX.sym("z")
    cases = [
        (lambda: OCP(N=0, T=1.0), "N"),
        (lambda: OCP(N=5, T=-1.0), "T"),
        (lambda: FreeTime(guess=-1.0), "T.guess"),
        (lambda: FreeTime(guess=2.0, lb=3.0, ub=1.0), "T"),
        (lambda: ocp.state("x"), "state 'x'"),
        (lambda: ocp.set_ode(x[0]), "ode"),
        (lambda: ocp.set_ode(ca.vertcat(x[1], stranger)), "ode"),
        (lambda: ocp.set_ode(ca.vertcat(x[1], u), integrator="euler"), "integrator"),
        (lambda: ocp.set_bounds(u, 1, -1), "bounds"),
        (lambda: ocp.set_bounds(x, [0, 0, 0], 1), "bounds lb"),
        (lambda: ocp.add_terminal_cost(u ** 2), "terminal cost"),
        (lambda: ocp.add_stage_cost(x), "stage cost"),
        (lambda: ocp.subject_to(ocp.bounded(1, x[0], 0)), "path constraint"),
        (lambda: ocp.subject_to(True), "path constraint"),
        (lambda: ocp.subject_to_final(u == 0), "final constraint"),
        (lambda: ocp.minimize_time(), "T"),
    ]
    for call, fieldname in cases:
        with pytest.raises(InputError) as info:
            call()
        assert info.value.field == fieldname, (fieldname, info.value)
    ocp.set_ode(ca.vertcat(x[1], u))
    with pytest.raises(InputError) as info:
        ocp.control("late")
    assert info.value.field == "control 'late'"
    p = ocp.parameter("p")
    ocp.subject_to(x[0] <= p)
    for kwargs, fieldname in [({"params": {}}, "params['p']"), ({"params": {"p": 1, "q": 2}}, "params"),
                              ({"params": {"p": [1, 2]}}, "params['p']"),
                              ({"params": {"p": 1}, "guess": {"x": np.zeros((3, 2))}}, "guess['x']"),
                              ({"params": {"p": 1}, "solver": "snopt"}, "solver"),
                              ({"params": {"p": 1}, "solver": "bonmin", "guess": {"w": 1}}, "guess")]:
        with pytest.raises(InputError) as info:
            ocp.solve(**kwargs)
        assert info.value.field == fieldname


def test_transcription_is_visible_and_stagewise():
    ocp = core_vdp(N=3, M=1)
    nlp = ocp.transcribe()
    assert nlp.w.shape == (3 * 3 + 2, 1)  # [x0, u0, x1, u1, x2, u2, x3]
    assert [nlp.w[i].name() for i in range(4)] == ["X_0_0", "X_0_1", "U_0", "X_1_0"]
    np.testing.assert_array_equal(nlp.lbw[[2, 5, 8]], -1)
    np.testing.assert_array_equal(nlp.lbw[[0, 3, 6, 9]], -0.25)
    assert nlp.g.shape[0] == 2 + 3 * 2 and all(nlp.equality)
    assert isinstance(nlp.f, ca.SX)  # expanded: SX throughout
    with pytest.raises(InputError, match="dynamics"):
        OCP(N=3, T=FreeTime(1.0)).solver("fatrop")


def test_foreign_symbols_are_rejected_by_identity():
    ocp = OCP(N=3, T=1.0)
    x = ocp.state("x", 2)
    impostor = ca.SX.sym("x", 2)  # same names x_0, x_1, not the OCP's symbol
    with pytest.raises(InputError, match="not declared on this OCP: x_0"):
        ocp.add_stage_cost(impostor[0] ** 2)
    with pytest.raises(InputError, match="not a declared state"):
        ocp.set_bounds(impostor, -1, 1)
    with pytest.raises(InputError, match="horizon"):
        ocp.add_terminal_cost(x[0] * ocp._T_symbol)


@pytest.mark.parametrize("solver", ["ipopt", "sqpmethod", "fatrop"])
def test_solvers_are_silent_by_default(solver, capfd):
    core_vdp(N=5, M=1).solve(params={"x0": [0, 1]}, solver=solver)
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_bonmin_is_silent_by_default(capfd):
    ocp = OCP(N=3, T=3.0)
    x = ocp.state("x")
    k = ocp.control("k", discrete=True)
    ocp.set_discrete(x + k)
    ocp.set_bounds(k, -2, 2)
    ocp.subject_to_initial(x == 0)
    ocp.add_terminal_cost((x - 2.6) ** 2)
    sol = ocp.solve(solver="bonmin")
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert sol.x[-1, 0] == pytest.approx(3.0)


def test_per_interval_parameters_track_a_reference():
    # x_{k+1} = x_k + u_k, cost sum (x_k - r_k)^2 + 1e-3 u_k^2: the state follows the reference r
    N = 6
    reference = np.array([0.0, 1.0, 3.0, 2.0, 2.0, -1.0])
    ocp = OCP(N=N, T=float(N))
    x = ocp.state("x")
    u = ocp.control("u")
    r = ocp.parameter("r", 1, grid="control")
    w = ocp.parameter("w")
    ocp.set_discrete(x + u)
    ocp.add_stage_cost((x - r) ** 2 + w * u ** 2)
    ocp.add_terminal_cost((x - r) ** 2)  # the final node holds the last row of r
    ocp.subject_to_initial(x == 0)
    sol = ocp.solve(params={"r": reference, "w": 1e-8})
    np.testing.assert_allclose(sol.x[:N, 0], reference, atol=1e-4)
    assert sol.x[N, 0] == pytest.approx(reference[-1], abs=1e-4)
    np.testing.assert_allclose(sol.value(x - r).ravel(), 0, atol=1e-4)
    flat = ocp.solve(params={"r": 1.5, "w": 1e-8})  # (n,): the same value on every interval
    np.testing.assert_allclose(flat.x[1:, 0], 1.5, atol=1e-4)
    with pytest.raises(InputError, match=r"params\['r'\]"):
        ocp.solve(params={"r": np.zeros(N + 1), "w": 0.0})
    with pytest.raises(InputError, match="grid"):
        ocp.parameter("q", 1, grid="state")


def test_warm_start_with_multipliers():
    ocp = core_vdp()
    cold = ocp.solve(params={"x0": [0, 1]})
    options = {"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-8, "ipopt.warm_start_bound_push": 1e-9,
               "ipopt.warm_start_mult_bound_push": 1e-9, "ipopt.warm_start_slack_bound_push": 1e-9}
    warm = ocp.solve(params={"x0": [0, 1]}, guess=cold, options=options)
    assert warm.success and warm.iterations <= 1 < cold.iterations  # primal and dual start at the optimum
    assert abs(warm.cost - cold.cost) < 1e-10


def test_fatrop_solves_a_free_horizon_by_time_scaling():
    ocp = double_integrator(horizon_in_path=True)
    sol = ocp.solve(solver="fatrop")
    assert sol.solver == "fatrop" and sol.time_state and sol.success
    assert abs(sol.T - 2.0) < 1e-6  # bang-bang, switch at the midpoint (exact for an even N)
    nlp = ocp.transcribe(time_state=True)
    assert nlp.ns == 3 and nlp.w.shape[0] == 41 * 3 + 40  # [p, v, T] at every node, no global T
    np.testing.assert_allclose(nlp.unpack(sol.w)[0], sol.x)
    ipopt = ocp.solve(solver="ipopt")
    assert not ipopt.time_state and abs(ipopt.T - sol.T) < 1e-6
    np.testing.assert_allclose(ipopt.x, sol.x, atol=1e-5)
    # a solution of one form starts the other
    assert ocp.solve(solver="ipopt", guess=sol).success and ocp.solve(solver="fatrop", guess=ipopt).success


def test_auto_picks_fatrop_unless_the_options_or_the_problem_say_otherwise():
    ocp = double_integrator(N=8)
    assert ocp.choose_solver() == "fatrop"
    assert ocp.choose_solver("auto", {"ipopt.tol": 1e-9}) == "ipopt"
    assert ocp.solve().solver == "fatrop"
    mixed = OCP(N=3, T=3.0)
    x, k = mixed.state("x"), mixed.control("k", discrete=True)
    mixed.set_discrete(x + k)
    assert mixed.choose_solver() == "bonmin"
    with pytest.raises(InputError, match="solver"):
        ocp.choose_solver("snopt")


def test_shifting_moves_every_node_one_interval_earlier():
    ocp = double_integrator(N=4)
    for time_state in (False, True):
        nlp = ocp.transcribe(time_state=time_state)
        x = np.arange(10.0).reshape(5, 2)
        u = 100 + np.arange(4.0).reshape(4, 1)
        w = nlp.shift_primal(nlp.pack(x, u, 3.0))
        x_s, u_s, T = nlp.unpack(w)
        np.testing.assert_array_equal(x_s, np.vstack([x[1:], x[-1:]]))
        np.testing.assert_array_equal(u_s, np.vstack([u[1:], u[-1:]]))
        assert T == 3.0
        lam = np.arange(nlp.lbg.size, dtype=float)
        shifted = nlp.shift_constraint_multipliers(lam)
        gap0, gap1 = nlp.rows[0]["gap"], nlp.rows[1]["gap"]
        np.testing.assert_array_equal(shifted[slice(*gap0)], lam[slice(*gap1)])
        initial, final = nlp.rows[0]["initial"], nlp.rows[-1]["final"]
        np.testing.assert_array_equal(shifted[slice(*initial)], lam[slice(*initial)])
        np.testing.assert_array_equal(shifted[slice(*final)], lam[slice(*final)])


def test_timings_cover_declaration_transcription_compilation_and_solve():
    sol = double_integrator(N=8).solve(solver="ipopt")
    keys = ("declare_s", "transcribe_s", "compile_s", "nlpsol_s", "build_s", "solve_s", "solver_wall_s",
            "function_s")
    assert all(k in sol.timings and sol.timings[k] >= 0 for k in keys)
    assert sol.timings["declare_s"] > 0 and sol.timings["transcribe_s"] > 0 and sol.timings["compile_s"] == 0
    assert sol.timings["build_s"] == pytest.approx(sol.timings["transcribe_s"] + sol.timings["nlpsol_s"])


def test_verbose_prints_the_solver_log(capfd):
    double_integrator(N=4).solve(solver="ipopt", verbose=True)
    out, _ = capfd.readouterr()
    assert "EXIT: Optimal Solution Found" in out
