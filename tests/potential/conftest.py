"""The slow reference kernels of the potential family live beside its tests."""
import importlib.util
from pathlib import Path

import pytest


def _load(name: str):
    path = Path(__file__).with_name(f"{name}.py")
    spec = importlib.util.spec_from_file_location(f"potential_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def reference_simulation():
    return _load("reference_simulation")


@pytest.fixture(scope="session")
def reference_baselines():
    return _load("reference_baselines")
