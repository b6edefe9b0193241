"""Compiled CasADi functions give the virtual machine's numbers bit for bit."""
import numpy as np
import pytest

from sensorplan.ocp import codegen
from sensorplan.solvers.potential import controller
from sensorplan.solvers.potential.scenarios import concave_obstacle


@pytest.fixture
def compiling(monkeypatch, tmp_path):
    if codegen.shutil.which("cc") is None and codegen.shutil.which("gcc") is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv("SENSORPLAN_COMPILE", "1")
    monkeypatch.setenv("SENSORPLAN_CACHE", str(tmp_path))
    return tmp_path


def test_compiled_closed_loop_step_is_bitwise_the_virtual_machine(compiling):
    ws, start = concave_obstacle()
    loop = controller.closed_loop_for(ws)
    machine = controller.team_step(loop.step, 1)
    fast = codegen.compiled(machine)
    assert fast.class_name() == "External" and list(compiling.rglob("*.so"))
    rng = np.random.default_rng(0)
    for _ in range(20):
        args = [rng.uniform(-3, 3, machine.size_in(i)) for i in range(machine.n_in())]
        for a, b in zip(machine(*args), fast(*args)):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    again = codegen.compiled(machine)  # from the cache: no second library
    assert len(list(compiling.rglob("*.so"))) == 1 and again.class_name() == "External"
    assert codegen.compiled(fast) is fast


def test_no_compiler_returns_the_function(monkeypatch):
    monkeypatch.setenv("SENSORPLAN_COMPILE", "0")
    ws, _ = concave_obstacle()
    machine = controller.team_step(controller.closed_loop_for(ws).step, 1)
    assert codegen.compiled(machine) is machine


def test_large_functions_stay_on_the_virtual_machine(compiling):
    ws, _ = concave_obstacle()
    machine = controller.team_step(controller.closed_loop_for(ws).step, 1)
    assert codegen.compiled(machine, max_instructions=100) is machine


def test_processes_needing_one_library_at_once_compile_it_once(compiling, monkeypatch):
    import threading

    import casadi as ca

    x = ca.SX.sym("x", 3)
    function = ca.Function("lock_probe", [x], [ca.sin(x) * ca.sumsqr(x)])
    runs = []
    real_run = codegen.subprocess.run

    def slow_compiler(*args, **kwargs):
        runs.append(args)
        threading.Event().wait(0.5)  # a slow compile: the other caller arrives while it runs
        return real_run(*args, **kwargs)

    monkeypatch.setattr(codegen.subprocess, "run", slow_compiler)
    results = [None, None]

    def build(i):  # each thread opens the lock file itself, as another process would
        results[i] = codegen.compiled(function)

    threads = [threading.Thread(target=build, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(runs) == 1 and all(r.class_name() == "External" for r in results)
    assert len(list(compiling.rglob("*.so"))) == 1


def test_native_flags_key_the_library_by_the_machine_and_keep_the_bits(compiling, monkeypatch):
    ws, _ = concave_obstacle()
    machine = controller.team_step(controller.closed_loop_for(ws).step, 1)
    native = ("-O2", codegen.NATIVE, "-shared", "-fPIC", "-ffp-contract=off")
    def libraries():
        return len(list(compiling.rglob("*.so")))

    before = libraries()
    fast = codegen.compiled(machine, flags=native)
    assert libraries() == before + 1
    rng = np.random.default_rng(1)
    args = [rng.uniform(-3, 3, machine.size_in(i)) for i in range(machine.n_in())]
    for a, b in zip(machine(*args), fast(*args)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    monkeypatch.setattr(codegen, "native_target", lambda compiler: "another-processor")
    codegen.compiled(machine, flags=native)  # another machine's processor: its own library
    assert libraries() == before + 2
    monkeypatch.setattr(codegen, "native_target", lambda compiler: "")
    plain = codegen.compiled(machine, flags=native)  # no -march=native support: compiled without it
    assert plain.class_name() == "External" and libraries() == before + 3
