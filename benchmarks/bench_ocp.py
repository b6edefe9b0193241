"""Benchmark: the OCP core against rockit and ``casadi.Opti`` on the same problems, in one run.

Problems (same discretisation everywhere: multiple shooting, RK4 per interval):

- ``vdp``: CasADi's Van der Pol direct-multiple-shooting example
  (``docs/examples/python/direct_multiple_shooting.py``): T = 10 s, 4 RK4
  steps per interval, ``L = x1^2 + x2^2 + u^2`` integrated by the same RK4,
  ``|u| <= 1``, ``x1 >= -0.25``, ``x(0) = [0, 1]``;
- ``unicycle``: minimum-time second-order unicycle (2.4) from ``(0, 0, 0)`` at
  rest to ``(10, 5, pi/2)`` at rest (the ``sensorplan solve unicycle``
  default), ``|a| <= 5``, ``|w| <= pi/10``, ``|v| <= 2``, 2 RK4 steps per
  interval, free ``T`` in ``[0.01, 1e4]`` from the guess 10 s, all else 0.

Variants, all with the same IPOPT options (silent, ``tol 1e-8``):

- ``core``: :class:`sensorplan.ocp.OCP`, bounds as variable bounds, IPOPT, SX virtual machine;
- ``core_c``: the same with compiled evaluation (``compiled=True``; the
  compile time is reported, and is cached on disk for later runs);
- ``core_fatrop``, ``core_fatrop_c``: the core with fatrop (the unicycle's free
  horizon by automatic time scaling), virtual machine / compiled;
- ``rockit``: rockit-meco's ``Ocp`` with ``MultipleShooting(N, M, intg="rk")``, ``expand=True``;
- ``opti``: ``casadi.Opti`` written out by hand (bounds as ``opti.bounded`` constraints), ``expand=True``.

Each variant is built once (build time: declaring, transcribing, compiling,
creating the solver; Opti's and rockit's first solve creates their nlpsol and
counts as build), then all variants of a problem are solved round-robin
``--repeats`` times, each solve cold from the same initial guess, so that a
drifting machine load affects all alike. Reported per variant: the median wall
time of the solve call and its process CPU time, iterations, cost, and for the
core the solver's own split into function evaluations and the rest (linear
algebra, line search: ``solver_wall_s - function_s``). Ratios: ``core / rockit``,
``core / opti`` (the best core IPOPT variant against each), and
``core_fatrop / core`` per evaluation mode.

Also, per case, the NLPs that IPOPT sees (:func:`nlp_structure`; ``--no-structure`` leaves it out), and
with ``--goals K`` instead the compiled core against Opti on ``K`` seeded unicycle goals (:func:`goal_sweep`).

Run: ``python benchmarks/bench_ocp.py [--repeats R] [--cases vdp:200,unicycle:50,unicycle:200] [--no-rockit]
[--no-structure] [--goals K [--seed S]] [--json]``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import time

import casadi as ca
import numpy as np

from sensorplan.models import unicycle
from sensorplan.models.errors import SolverError
from sensorplan.models.integrators import rk4
from sensorplan.ocp import OCP, FreeTime

IPOPT = {"print_level": 0, "sb": "yes", "tol": 1e-8}
CORE_IPOPT = {f"ipopt.{k}": v for k, v in IPOPT.items()}
VDP_T, VDP_M = 10.0, 4
UNI_M, UNI_START, UNI_GOAL = 2, (0.0, 0.0, 0.0), (10.0, 5.0, math.pi / 2)
BOUNDS = unicycle.Bounds()


def vdp_rhs(x, u):
    return ca.vertcat((1 - x[1] ** 2) * x[0] - x[1] + u, x[0])


# ---------------------------------------------------------------------- the core
def core_vdp(N):
    ocp = OCP(N=N, T=VDP_T)
    x, u = ocp.state("x", 2), ocp.control("u")
    x0 = ocp.parameter("x0", 2)
    ocp.set_ode(vdp_rhs(x, u), integrator="rk4", substeps=VDP_M)
    ocp.add_stage_cost(x[0] ** 2 + x[1] ** 2 + u ** 2)
    ocp.subject_to_initial(x == x0)
    ocp.set_bounds(u, -1, 1)
    ocp.set_bounds(x[0], -0.25, np.inf)
    return ocp, {"x0": [0.0, 1.0]}


def core_unicycle(N, goal=UNI_GOAL):
    ocp = OCP(N=N, T=FreeTime(guess=10.0, lb=1e-2, ub=1e4))
    x, u = ocp.state("x", unicycle.NX), ocp.control("u", unicycle.NU)
    ocp.set_ode(unicycle.ode_rhs(x, u), integrator="rk4", substeps=UNI_M)
    ocp.minimize_time()
    ocp.set_bounds(u, [-BOUNDS.a_max, -BOUNDS.w_max], [BOUNDS.a_max, BOUNDS.w_max])
    ocp.set_bounds(x[3], -BOUNDS.v_max, BOUNDS.v_max)
    ocp.subject_to_initial(x == [*UNI_START, 0.0])
    ocp.subject_to_final(x[:2] == goal[:2])
    ocp.subject_to_final(x[3] == 0)
    ocp.subject_to_final(ca.sin(x[2] - goal[2]) == 0)
    ocp.subject_to_final(ca.cos(x[2] - goal[2]) >= 0)
    return ocp, {}


CORE = {"vdp": core_vdp, "unicycle": core_unicycle}


def build_core(problem, N, solver, compiled, **setup):
    ocp, params = CORE[problem](N, **setup)
    options = CORE_IPOPT if solver == "ipopt" else {}
    first = ocp.solve(params=params, solver=solver, options=options, compiled=compiled)  # builds

    def solve():
        sol = ocp.solve(params=params, solver=solver, options=options, compiled=compiled)
        return sol.cost, sol.iterations, {"function_s": sol.timings["function_s"],
                                          "solver_wall_s": sol.timings["solver_wall_s"]}

    return solve, {k: first.timings[k] for k in ("transcribe_s", "compile_s", "nlpsol_s")}


# ---------------------------------------------------------------------- Opti
def opti_vdp(N):
    opti = ca.Opti()
    X, U = opti.variable(2, N + 1), opti.variable(1, N)
    J = 0
    for k in range(N):
        x_end, q = rk4(lambda x, _t, u=U[:, k]: (vdp_rhs(x, u), x[0] ** 2 + x[1] ** 2 + u ** 2),
                       X[:, k], VDP_T / N, VDP_M)
        J = J + q
        opti.subject_to(X[:, k + 1] == x_end)
    opti.minimize(J)
    opti.subject_to(X[:, 0] == [0.0, 1.0])
    opti.subject_to(opti.bounded(-1, U, 1))
    opti.subject_to(X[0, :] >= -0.25)
    return opti, J, [(X, 0.0), (U, 0.0)]


def opti_unicycle(N, goal=UNI_GOAL):
    opti = ca.Opti()
    X, U, T = opti.variable(4, N + 1), opti.variable(2, N), opti.variable()
    for k in range(N):
        x_end, _ = rk4(lambda x, _t, u=U[:, k]: (unicycle.ode_rhs(x, u), 0), X[:, k], T / N, UNI_M)
        opti.subject_to(X[:, k + 1] == x_end)
    opti.minimize(T)
    opti.subject_to(opti.bounded(-BOUNDS.a_max, U[0, :], BOUNDS.a_max))
    opti.subject_to(opti.bounded(-BOUNDS.w_max, U[1, :], BOUNDS.w_max))
    opti.subject_to(opti.bounded(-BOUNDS.v_max, X[3, :], BOUNDS.v_max))
    opti.subject_to(opti.bounded(1e-2, T, 1e4))
    opti.subject_to(X[:, 0] == [*UNI_START, 0.0])
    opti.subject_to(X[:2, -1] == goal[:2])
    opti.subject_to(X[3, -1] == 0)
    opti.subject_to(ca.sin(X[2, -1] - goal[2]) == 0)
    opti.subject_to(ca.cos(X[2, -1] - goal[2]) >= 0)
    return opti, T, [(X, 0.0), (U, 0.0), (T, 10.0)]


OPTI = {"vdp": opti_vdp, "unicycle": opti_unicycle}


def build_opti(problem, N, **setup):
    opti, objective, initial = OPTI[problem](N, **setup)
    opti.solver("ipopt", {"expand": True, "print_time": False}, IPOPT)

    def solve():
        for variable, value in initial:
            opti.set_initial(variable, value)
        sol = opti.solve()
        return float(sol.value(objective)), int(sol.stats()["iter_count"]), {}

    start = time.perf_counter()
    solve()  # the first Opti solve creates the nlpsol: count it as build
    return solve, {"nlpsol_s": time.perf_counter() - start}


# ---------------------------------------------------------------------- rockit
def rockit_vdp(rockit, N):
    ocp = rockit.Ocp(T=VDP_T)
    x, u = ocp.state(2), ocp.control()
    ocp.set_der(x, vdp_rhs(x, u))
    ocp.add_objective(ocp.integral(x[0] ** 2 + x[1] ** 2 + u ** 2))
    ocp.subject_to(ocp.at_t0(x) == ca.vertcat(0.0, 1.0))
    ocp.subject_to(-1 <= (u <= 1))
    ocp.subject_to(x[0] >= -0.25)
    ocp.method(rockit.MultipleShooting(N=N, M=VDP_M, intg="rk"))
    return ocp, None


def rockit_unicycle(rockit, N):
    ocp = rockit.Ocp(T=rockit.FreeTime(10.0))
    x, u = ocp.state(4), ocp.control(2)
    ocp.set_der(x, unicycle.ode_rhs(x, u))
    ocp.add_objective(ocp.T)
    ocp.subject_to(-BOUNDS.a_max <= (u[0] <= BOUNDS.a_max))
    ocp.subject_to(-BOUNDS.w_max <= (u[1] <= BOUNDS.w_max))
    ocp.subject_to(-BOUNDS.v_max <= (x[3] <= BOUNDS.v_max))
    ocp.subject_to(ocp.at_t0(x) == ca.vertcat(*UNI_START, 0.0))
    ocp.subject_to(ocp.at_tf(x[:2]) == ca.vertcat(*UNI_GOAL[:2]))
    ocp.subject_to(ocp.at_tf(x[3]) == 0)
    ocp.subject_to(ca.sin(ocp.at_tf(x[2]) - UNI_GOAL[2]) == 0)
    ocp.subject_to(ca.cos(ocp.at_tf(x[2]) - UNI_GOAL[2]) >= 0)
    ocp.subject_to(ocp.T >= 1e-2)
    ocp.method(rockit.MultipleShooting(N=N, M=UNI_M, intg="rk"))
    return ocp, ocp.T


ROCKIT = {"vdp": rockit_vdp, "unicycle": rockit_unicycle}


def build_rockit(problem, N):
    import rockit  # the bench extra: pip install -e ".[bench]"

    ocp, free_time = ROCKIT[problem](rockit, N)
    ocp.solver("ipopt", {"expand": True, "print_time": False, "ipopt": IPOPT})

    def solve():
        if free_time is not None:
            ocp.set_initial(free_time, 10.0)
        sol = ocp.solve()
        objective = sol.value(ocp.T) if free_time is not None else float(sol.stats["iterations"]["obj"][-1])
        return float(objective), int(sol.stats["iter_count"]), {}

    start = time.perf_counter()
    solve()
    return solve, {"nlpsol_s": time.perf_counter() - start}


# ---------------------------------------------------------------------- the NLPs IPOPT sees
def core_forms(problem, N):
    """The core's NLPs for IPOPT as ``{form: (x, p, f, g, lbx, ubx, lbg, ubg, x0, p value)}``: its own transcription
    (a free horizon as one scalar ``T``, bounds as variable bounds) and, for a free horizon, the time-scaled
    form that fatrop gets (a state ``T_k`` per node with ``T_{k+1} = T_k``)."""
    ocp, params = CORE[problem](N)
    p = np.concatenate([np.ravel(value) for value in params.values()]) if params else np.zeros(0)
    forms = {}
    for form, time_state in (("core", False), ("core_time_state", True)):
        if time_state and not ocp.free_time:
            continue
        nlp = ocp.transcribe(time_state=time_state)
        x0 = nlp.pack(np.zeros((N + 1, ocp.nx)), np.zeros((N, ocp.nu)), 10.0 if ocp.free_time else None)
        forms[form] = (nlp.w, nlp.p, nlp.f, nlp.g, nlp.lbw, nlp.ubw, nlp.lbg, nlp.ubg, x0, p)
    return forms


def opti_form(problem, N):
    """Opti's NLP (bounds as constraints), expanded to SX like ``expand=True``."""
    opti, _, initial = OPTI[problem](N)
    for variable, value in initial:
        opti.set_initial(variable, value)
    expanded = ca.Function("opti_nlp", [opti.x], [opti.f, opti.g]).expand()
    x = ca.SX.sym("x", opti.nx)
    f, g = expanded(x)
    value = lambda expr: np.ravel(opti.debug.value(expr, opti.initial()))  # noqa: E731
    inf = np.full(opti.nx, np.inf)
    return {"opti": (x, ca.SX(0, 1), f, g, -inf, inf, value(opti.lbg), value(opti.ubg), value(opti.x), np.zeros(0))}


def nlp_structure(problem, N, repeats):
    """Per NLP form: sizes and sparsity of what IPOPT sees, its iterations, the objective after the first
    iteration, and CPU time per iteration (all, and IPOPT's own: outside function evaluations), medians of
    ``repeats`` cold solves with the benchmark's IPOPT options."""
    rows = []
    for form, (x, parameters, f, g, lbx, ubx, lbg, ubg, x0, p) in {**core_forms(problem, N),
                                                                  **opti_form(problem, N)}.items():
        lam = ca.SX.sym("lam", g.numel())
        hessian = ca.triu(ca.hessian(f + ca.dot(lam, g), x)[0])
        solver = ca.nlpsol(f"form_{form}", "ipopt", {"x": x, "f": f, "g": g, "p": parameters},
                           {"print_time": False, "record_time": True, **CORE_IPOPT})
        cpu, own = [], []
        for _ in range(repeats):
            solver(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
            stats = solver.stats()
            iterations = int(stats["iter_count"])
            functions = sum(v for k, v in stats.items() if k.startswith("t_proc_nlp_"))
            cpu.append(stats["t_proc_total"] / iterations)
            own.append((stats["t_proc_total"] - functions) / iterations)
        equality = np.asarray(lbg) == np.asarray(ubg)
        rows.append({"form": form, "n": x.numel(), "bounded": int(np.sum(np.isfinite(lbx) | np.isfinite(ubx))),
                     "m_eq": int(equality.sum()), "m_ineq": int((~equality).sum()),
                     "jac_nnz": ca.jacobian(g, x).nnz(), "hess_nnz": hessian.nnz(), "iterations": iterations,
                     "f_after_1": float(stats["iterations"]["obj"][1]),
                     "ms_per_iter": 1e3 * statistics.median(cpu), "own_ms_per_iter": 1e3 * statistics.median(own)})
    return rows


# ---------------------------------------------------------------------- measuring
def variants(problem, N, include_rockit=True):
    builders = {"core": lambda: build_core(problem, N, "ipopt", False),
                "core_c": lambda: build_core(problem, N, "ipopt", True),
                "core_fatrop": lambda: build_core(problem, N, "fatrop", False),
                "core_fatrop_c": lambda: build_core(problem, N, "fatrop", True),
                "opti": lambda: build_opti(problem, N)}
    if include_rockit:
        builders["rockit"] = lambda: build_rockit(problem, N)
    return builders


def measure(builders: dict, repeats: int) -> dict:
    """Build every variant, then time their cold solves round-robin."""
    solvers, build = {}, {}
    for name, builder in builders.items():
        start = time.perf_counter()
        solvers[name], build[name] = builder()
        build[name]["build_s"] = time.perf_counter() - start
    wall = {name: [] for name in solvers}
    cpu = {name: [] for name in solvers}
    extra = {name: [] for name in solvers}
    results = {}
    for _ in range(repeats):
        for name, solve in solvers.items():
            start, start_cpu = time.perf_counter(), time.process_time()
            cost, iterations, breakdown = solve()
            wall[name].append(time.perf_counter() - start)
            cpu[name].append(time.process_time() - start_cpu)
            extra[name].append(breakdown)
            results[name] = (cost, iterations)
    rows = {}
    for name in solvers:
        row = {"variant": name, **build[name], "solve_s": statistics.median(wall[name]),
               "solve_cpu_s": statistics.median(cpu[name]), "cost": results[name][0],
               "iterations": results[name][1]}
        if extra[name][0]:
            row["function_s"] = statistics.median(e["function_s"] for e in extra[name])
            row["solver_other_s"] = statistics.median(e["solver_wall_s"] - e["function_s"] for e in extra[name])
        rows[name] = row
    return rows


def ratios(by: dict) -> dict:
    core = min(("core", "core_c"), key=lambda name: by[name]["solve_s"])
    out = {"best core (IPOPT)": core}
    for other in ("rockit", "opti"):
        if other in by:
            out[f"solve {core}/{other}"] = by[core]["solve_s"] / by[other]["solve_s"]
            out[f"cpu {core}/{other}"] = by[core]["solve_cpu_s"] / by[other]["solve_cpu_s"]
    if "opti" in by:
        per_iteration = {name: by[name]["solve_cpu_s"] / by[name]["iterations"] for name in (core, "opti")}
        out[f"cpu per iteration {core}/opti"] = per_iteration[core] / per_iteration["opti"]
        out["cpu core_fatrop_c/opti (the core's default solver)"] = by["core_fatrop_c"]["solve_cpu_s"] \
            / by["opti"]["solve_cpu_s"]
    for mode in ("", "_c"):
        out[f"solve core_fatrop{mode}/core{mode}"] = by[f"core_fatrop{mode}"]["solve_s"] / by[f"core{mode}"]["solve_s"]
    return out


def goal_sweep(N: int, goals: int, seed: int, repeats: int) -> dict:
    """The compiled core (IPOPT) against Opti(expand) on ``goals`` seeded minimum-time unicycle goals.

    Goals: position uniform in [-10, 10]^2 m, heading uniform in [-pi, pi), from
    ``(0, 0, 0)`` at rest, every solve cold from the benchmark's guess. Per
    goal the ratio of median solve CPU times; over goals its median with a
    95 % bootstrap interval (10 000 resamples). The claim ``core_c / Opti <=
    0.6`` is reproduced if the interval lies below 0.6, refuted if above it,
    else inconclusive (also with fewer than 6 comparable goals: failed solves
    and goals where the two reach different local minima are left out).
    """
    rng = np.random.default_rng(seed)
    rows = []
    for goal in rng.uniform([-10.0, -10.0, -math.pi], [10.0, 10.0, math.pi], size=(goals, 3)):
        goal = tuple(float(g) for g in goal)
        try:
            by = measure({"core_c": lambda goal=goal: build_core("unicycle", N, "ipopt", True, goal=goal),
                          "opti": lambda goal=goal: build_opti("unicycle", N, goal=goal)}, repeats)
        except (SolverError, RuntimeError) as exc:  # a failed solve (Opti raises RuntimeError): left out
            rows.append({"goal": goal, "failed": str(exc).strip().splitlines()[-1], "ratio": None})
            continue
        core, opti = by["core_c"], by["opti"]
        if not math.isclose(core["cost"], opti["cost"], rel_tol=1e-6):  # different local minima: not comparable
            rows.append({"goal": goal, "failed": f"different local minima {core['cost']}, {opti['cost']}",
                         "ratio": None})
            continue
        rows.append({"goal": goal, "T": core["cost"], "iterations": (core["iterations"], opti["iterations"]),
                     "cpu_s": (core["solve_cpu_s"], opti["solve_cpu_s"]),
                     "ratio": core["solve_cpu_s"] / opti["solve_cpu_s"],
                     "ratio_per_iteration": (core["solve_cpu_s"] / core["iterations"])
                     / (opti["solve_cpu_s"] / opti["iterations"])})
    ratios = np.array([r["ratio"] for r in rows if r["ratio"] is not None])
    if ratios.size == 0:
        return {"N": N, "seed": seed, "goals": rows, "median_ratio": math.nan, "interval": (math.nan, math.nan),
                "verdict": "inconclusive"}
    boot = np.median(rng.choice(ratios, size=(10_000, ratios.size)), axis=1)
    low, high = np.quantile(boot, [0.025, 0.975])
    verdict = "inconclusive" if ratios.size < 6 else "reproduced" if high <= 0.6 else "refuted" if low > 0.6 \
        else "inconclusive"
    return {"N": N, "seed": seed, "goals": rows, "median_ratio": float(np.median(ratios)),
            "interval": (float(low), float(high)), "verdict": verdict}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=11)
    parser.add_argument("--cases", default="vdp:200,unicycle:50,unicycle:200", help="problem:N, comma-separated")
    parser.add_argument("--no-rockit", action="store_true", help="leave rockit out (it is an optional extra)")
    parser.add_argument("--no-structure", action="store_true",
                        help="leave out the table of the NLPs IPOPT sees (core, time-scaled core, Opti)")
    parser.add_argument("--goals", type=int, default=0,
                        help="instead: the compiled core against Opti on this many seeded unicycle goals")
    parser.add_argument("--seed", type=int, default=11, help="seed of the goals (--goals)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    if args.goals:
        return print_goal_sweeps(args)
    report = {"uptime": _uptime(), "runs": []}
    for case in args.cases.split(","):
        problem, N = case.split(":")
        by = measure(variants(problem, int(N), not args.no_rockit), args.repeats)
        costs = [row["cost"] for row in by.values()]
        assert max(costs) - min(costs) <= 1e-6 * abs(costs[0]), f"{case}: variants disagree: {costs}"
        run = {"problem": problem, "N": int(N), "rows": list(by.values()), "ratios": ratios(by)}
        if not args.no_structure:
            run["structure"] = nlp_structure(problem, int(N), args.repeats)
        report["runs"].append(run)
    _publish(report, args.json, _print_runs)


def _publish(report: dict, as_json: bool, print_text) -> None:
    """Print ``report`` (with the load after the run) as JSON or, through ``print_text``, as text."""
    report["uptime_after"] = _uptime()
    if as_json:
        print(json.dumps(report))
        return
    print(f"load before: {report['uptime']}\nload after:  {report['uptime_after']}")
    print_text(report)


def _print_runs(report: dict) -> None:
    for run in report["runs"]:
        print(f"\n{run['problem']} N={run['N']}")
        print(f"  {'variant':14} {'build_s':>8} {'compile_s':>9} {'solve_s':>8} {'cpu_s':>8} {'iter':>5} "
              f"{'fun_s':>7} {'other_s':>7} {'cost':>14}")
        for r in run["rows"]:
            print(f"  {r['variant']:14} {r['build_s']:8.3f} {r.get('compile_s', 0.0):9.2f} {r['solve_s']:8.4f} "
                  f"{r['solve_cpu_s']:8.4f} {r['iterations']:5d} {r.get('function_s', float('nan')):7.4f} "
                  f"{r.get('solver_other_s', float('nan')):7.4f} {r['cost']:14.10f}")
        for key, value in run["ratios"].items():
            print(f"  {key} = {value:.3f}" if isinstance(value, float) else f"  {key}: {value}")
        if "structure" in run:
            print(f"  {'NLP for IPOPT':16} {'n':>5} {'bounded':>7} {'m_eq':>5} {'m_ineq':>6} {'jac_nnz':>7} "
                  f"{'hess_nnz':>8} {'iter':>5} {'f_after_1':>9} {'ms/iter':>7} {'own ms/iter':>11}")
            for r in run["structure"]:
                print(f"  {r['form']:16} {r['n']:5d} {r['bounded']:7d} {r['m_eq']:5d} {r['m_ineq']:6d} "
                      f"{r['jac_nnz']:7d} {r['hess_nnz']:8d} {r['iterations']:5d} {r['f_after_1']:9.4f} "
                      f"{r['ms_per_iter']:7.3f} {r['own_ms_per_iter']:11.3f}")
    print("\ntargets: solve core/rockit <= 0.5, core/opti <= 0.6; core_fatrop/core <= 0.67 at N=200")


def print_goal_sweeps(args) -> None:
    report = {"uptime": _uptime(), "sweeps": []}
    for case in args.cases.split(","):
        problem, N = case.split(":")
        if problem == "unicycle":
            report["sweeps"].append(goal_sweep(int(N), args.goals, args.seed, args.repeats))
    _publish(report, args.json, _print_sweeps)


def _print_sweeps(report: dict) -> None:
    for sweep in report["sweeps"]:
        print(f"\nunicycle N={sweep['N']}, {len(sweep['goals'])} goals (seed {sweep['seed']}): core_c / opti solve CPU")
        for r in sweep["goals"]:
            goal = ", ".join(f"{g:6.2f}" for g in r["goal"])
            if r["ratio"] is None:
                print(f"  goal ({goal}): {r['failed']}: left out")
                continue
            print(f"  goal ({goal}): T {r['T']:7.3f}  iterations {r['iterations'][0]:3d} / {r['iterations'][1]:3d}  "
                  f"cpu {r['cpu_s'][0]:.4f} / {r['cpu_s'][1]:.4f} s  ratio {r['ratio']:.3f}  "
                  f"per iteration {r['ratio_per_iteration']:.3f}")
        low, high = sweep["interval"]
        print(f"  median ratio {sweep['median_ratio']:.3f}, 95% bootstrap interval [{low:.3f}, {high:.3f}]: "
              f"claim core_c/opti <= 0.6 {sweep['verdict']}")


def _uptime() -> str:
    try:
        return "load average " + ", ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:  # pragma: no cover - not available on this platform
        return "unknown"


if __name__ == "__main__":
    main()
