"""Suite-wide settings.

``pytest`` runs the suite on two pytest-xdist workers (the target machine has two cores);
``pytest -n N`` chooses another count, ``-n 0`` or ``-p no:xdist`` runs serially. Tests that
must share one process are marked ``@pytest.mark.xdist_group("name")`` (``--dist loadgroup``).
"""
import pytest

WORKERS = 2


@pytest.hookimpl(tryfirst=True)
def pytest_cmdline_main(config):
    if not config.pluginmanager.hasplugin("xdist") or hasattr(config, "workerinput"):
        return
    if config.option.numprocesses is None and not config.option.collectonly and not config.option.usepdb:
        config.option.numprocesses = WORKERS
        if config.option.dist == "no":
            config.option.dist = "loadgroup"
