"""Compiled evaluation: the same optimum and iterations as the virtual machine, a disk cache shared
between processes, and a one-line fallback without a C compiler."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from casadi import vertcat

from sensorplan.ocp.codegen import find_compiler

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="needs a C compiler")

#: CasADi's Van der Pol example on 10 intervals (one RK4 step each), as source for this process and a child.
VDP = """
from sensorplan.ocp import OCP


def vdp():
    ocp = OCP(N=10, T=10.0)
    x, u = ocp.state("x", 2), ocp.control("u")
    x0 = ocp.parameter("x0", 2)
    ocp.set_ode(vertcat((1 - x[1] ** 2) * x[0] - x[1] + u, x[0]))
    ocp.add_stage_cost(x[0] ** 2 + x[1] ** 2 + u ** 2)
    ocp.subject_to_initial(x == x0)
    ocp.set_bounds(u, -1, 1)
    ocp.subject_to(x[0] >= -0.25)
    return ocp
"""
#: A child process that builds the OCP, solves it twice (compiled) and prints what it saw.
CHILD = "import json\nfrom casadi import vertcat\n" + VDP + """
ocp = vdp()
first = ocp.solve(params={"x0": [0, 1]}, solver="ipopt", compiled=True)
second = ocp.solve(params={"x0": [0, 1]}, solver="ipopt", compiled=True)
print(json.dumps({"compiled": first.compiled, "compile_s": first.timings["compile_s"],
                  "cost": first.cost, "iterations": first.iterations, "second_compiled": second.compiled}))
"""


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ocp_cache")
    saved = os.environ.get("SENSORPLAN_CACHE")
    os.environ["SENSORPLAN_CACHE"] = str(folder)
    yield folder
    if saved is None:
        del os.environ["SENSORPLAN_CACHE"]
    else:
        os.environ["SENSORPLAN_CACHE"] = saved


def _child(env_changes: dict):
    env = {**os.environ, **env_changes}
    return subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, env=env, timeout=300)


def vdp():
    scope = {"vertcat": vertcat}
    exec(VDP, scope)
    return scope["vdp"]()


@pytest.mark.parametrize("solver", ["ipopt", "fatrop"])
def test_compiled_and_virtual_machine_agree(cache, solver):
    ocp = vdp()
    vm = ocp.solve(params={"x0": [0, 1]}, solver=solver, compiled=False)
    compiled = ocp.solve(params={"x0": [0, 1]}, solver=solver, compiled=True)
    assert compiled.compiled and not vm.compiled
    assert abs(compiled.cost - vm.cost) <= 1e-10
    assert compiled.iterations == vm.iterations
    assert compiled.timings["compile_s"] > 0 and vm.timings["compile_s"] == 0
    assert compiled.timings["build_s"] == pytest.approx(sum(compiled.timings[k] for k in
                                                            ("transcribe_s", "compile_s", "nlpsol_s")))
    libraries = sorted(cache.glob("casadi/nlp_*.so"))
    option = {"ipopt.tol": 1e-9} if solver == "ipopt" else {"fatrop.tol": 1e-9}  # steers the run, not the code
    again = ocp.solve(params={"x0": [0, 1]}, solver=solver, compiled=True, options=option)
    assert again.compiled and again.timings["compile_s"] == 0 and sorted(cache.glob("casadi/nlp_*.so")) == libraries


def test_a_second_process_reuses_the_cached_library(cache):
    vdp().solve(params={"x0": [0, 1]}, solver="ipopt", compiled=True)  # fills the cache (or finds it)
    libraries = sorted(cache.glob("casadi/nlp_*.so"))
    result = _child({})
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["compiled"] and out["second_compiled"] and out["compile_s"] == 0.0
    assert sorted(cache.glob("casadi/nlp_*.so")) == libraries  # nothing new was compiled


@pytest.mark.parametrize("compiler", ["/nonexistent/cc", "false"])
def test_without_a_working_compiler_one_line_and_the_virtual_machine(tmp_path, compiler):
    result = _child({"CC": compiler, "SENSORPLAN_CACHE": str(tmp_path)})
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert not out["compiled"] and not out["second_compiled"] and out["compile_s"] == 0.0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "virtual machine" in lines[0], result.stderr
    assert not list(tmp_path.glob("casadi/nlp_*.so"))


def scaled_vdp(scale: float, offset: float):
    """Van der Pol with two literal constants in its cost (a study's grid cell baked into the NLP)."""
    from sensorplan.ocp import OCP

    ocp = OCP(N=10, T=10.0)
    x, u = ocp.state("x", 2), ocp.control("u")
    x0 = ocp.parameter("x0", 2)
    ocp.set_ode(vertcat((1 - x[1] ** 2) * x[0] - x[1] + u, x[0]))
    ocp.add_stage_cost(scale * x[0] ** 2 + (x[1] - offset) ** 2 + u ** 2)
    ocp.subject_to_initial(x == x0)
    ocp.set_bounds(u, -1, 1)
    return ocp


def test_constants_as_data_puts_every_literal_back_exactly():
    import casadi as ca

    from sensorplan.ocp.codegen import CONSTANTS, constants_as_data, constants_source

    nlp = scaled_vdp(0.7, 0.3).transcribe(mapped=True)
    generator = ca.nlpsol("probe", "ipopt", {"x": nlp.w, "p": nlp.p, "f": nlp.f, "g": nlp.g})
    code = ca.CodeGenerator("nlp.c")
    code.add(generator.oracle())
    for name in generator.get_function():
        code.add(generator.get_function(name))
    source = code.dump()
    structure, literals = constants_as_data(source)
    assert {0.7, 0.3} <= {float(literal) for literal in literals}
    assert not any(f"={literal};" in structure for literal in literals)
    declaration = next(line for line in structure.splitlines() if line.startswith("extern const"))
    restored = structure.replace(
        f'#if defined(__GNUC__)\n__attribute__((visibility("hidden")))\n#endif\n{declaration}\n', "")
    for i, literal in enumerate(literals):
        restored = restored.replace(f"={CONSTANTS}[{i}];", f"={literal};", 1)
    assert restored == source
    assert all(literal in constants_source(literals) for literal in literals)


@pytest.mark.parametrize("solver", ["ipopt", "fatrop"])
def test_nlps_differing_in_constants_share_one_object_and_keep_the_bits(cache, load_reference, monkeypatch, solver):
    from sensorplan.ocp import codegen

    cells = [(0.7, 0.3), (1.3, 0.45)]
    before = set(cache.glob("casadi/nlp_structure_*.o"))
    fast = [scaled_vdp(*cell).solve(params={"x0": [0, 1]}, solver=solver, compiled=True) for cell in cells]
    structures = set(cache.glob("casadi/nlp_structure_*.o"))
    assert all(s.compiled for s in fast) and len(structures - before) == 1  # one compilation, two libraries
    assert fast[0].timings["compile_s"] > 0 and fast[1].timings["compile_s"] > 0
    reference = load_reference(__file__, "reference_nlp_library")
    monkeypatch.setenv("SENSORPLAN_CACHE", str(cache / "direct"))
    monkeypatch.setattr(codegen, "_build_library", reference.build_library)
    for cell, solution in zip(cells, fast):
        direct = scaled_vdp(*cell).solve(params={"x0": [0, 1]}, solver=solver, compiled=True)
        assert direct.compiled and direct.iterations == solution.iterations
        for name in ("w", "lam_x", "lam_g"):
            np.testing.assert_array_equal(getattr(direct, name), getattr(solution, name))
        assert direct.cost == solution.cost
    assert set(cache.glob("casadi/nlp_structure_*.o")) == structures


def test_two_cells_built_at_once_compile_their_structure_once(tmp_path, monkeypatch):
    import threading

    from sensorplan.ocp import codegen

    monkeypatch.setenv("SENSORPLAN_CACHE", str(tmp_path))
    compiles = []
    real_run = codegen.subprocess.run

    def slow_compiler(command, *args, **kwargs):
        if "-c" in command:
            compiles.append(command)
            threading.Event().wait(0.5)  # a slow compile: the other cell arrives while it runs
        return real_run(command, *args, **kwargs)

    monkeypatch.setattr(codegen.subprocess, "run", slow_compiler)
    solutions = [None, None]

    def solve(i, cell):  # each thread opens the lock files itself, as another process would
        solutions[i] = scaled_vdp(*cell).solve(params={"x0": [0, 1]}, solver="ipopt", compiled=True)

    threads = [threading.Thread(target=solve, args=(i, cell)) for i, cell in enumerate([(0.7, 0.3), (1.3, 0.45)])]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(compiles) == 1 and all(s.compiled and s.success for s in solutions)
    assert len(list(tmp_path.glob("casadi/nlp_*.so"))) == 2
