"""Test-session defaults.

CasADi functions and OCPs are evaluated by the SX virtual machine in the tests (``SENSORPLAN_COMPILE=0``):
compiling each closed loop and each OCP the tests build once would cost more than the tests themselves.
``tests/ocp/test_codegen.py`` checks compiled functions against the virtual machine bit for bit,
``tests/ocp/test_compiled.py`` compiled OCPs (``compiled=True``) against it; child processes inherit this.

``pytest`` runs the suite on two pytest-xdist workers (the target machine has two cores);
``pytest -n N`` chooses another count, ``-n 0`` or ``-p no:xdist`` runs serially. Tests that
must share one process are marked ``@pytest.mark.xdist_group("name")`` (``--dist loadgroup``).

Property tests that draw an example per CasADi or scipy evaluation take their example count from the
Hypothesis profile: ``default`` (the default run) or ``slow`` (more examples; ``pytest -m slow
--hypothesis-profile=slow``, or ``HYPOTHESIS_PROFILE=slow``).
"""
import importlib.util
import os
import sys
from pathlib import Path

import pytest
from hypothesis import settings

os.environ.setdefault("SENSORPLAN_COMPILE", "0")

settings.register_profile("default", max_examples=40)
settings.register_profile("slow", max_examples=150)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

WORKERS = 2


def _load_reference(test_file: str, name: str):
    folder = Path(test_file).parent
    spec = importlib.util.spec_from_file_location(f"{folder.name}_{name}", folder / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def load_reference():
    """``load_reference(__file__, "reference_x")``: the frozen slow reference module kept beside a family's
    tests (``tests/<family>/reference_x.py``); each fast kernel is checked against its reference."""
    return _load_reference


@pytest.hookimpl(tryfirst=True)
def pytest_cmdline_main(config):
    if not config.pluginmanager.hasplugin("xdist") or hasattr(config, "workerinput"):
        return
    if config.option.numprocesses is None and not config.option.collectonly and not config.option.usepdb:
        config.option.numprocesses = WORKERS
        if config.option.dist == "no":
            config.option.dist = "loadgroup"
