"""Test-session defaults.

CasADi functions and OCPs are evaluated by the SX virtual machine in the tests (``SENSORPLAN_COMPILE=0``):
compiling each closed loop and each OCP the tests build once would cost more than the tests themselves.
``tests/ocp/test_codegen.py`` checks compiled functions against the virtual machine bit for bit,
``tests/ocp/test_compiled.py`` compiled OCPs (``compiled=True``) against it; child processes inherit this.

``pytest`` runs the suite on two pytest-xdist workers (the target machine has two cores);
``pytest -n N`` chooses another count, ``-n 0`` or ``-p no:xdist`` runs serially. Tests that
must share one process are marked ``@pytest.mark.xdist_group("name")`` (``--dist loadgroup``).
"""
import os

import pytest

os.environ.setdefault("SENSORPLAN_COMPILE", "0")

WORKERS = 2


@pytest.hookimpl(tryfirst=True)
def pytest_cmdline_main(config):
    if not config.pluginmanager.hasplugin("xdist") or hasattr(config, "workerinput"):
        return
    if config.option.numprocesses is None and not config.option.collectonly and not config.option.usepdb:
        config.option.numprocesses = WORKERS
        if config.option.dist == "no":
            config.option.dist = "loadgroup"
