"""The slow reference kernels of the potential family live beside its tests."""
import importlib.util
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def reference_simulation():
    path = Path(__file__).with_name("reference_simulation.py")
    spec = importlib.util.spec_from_file_location("potential_reference_simulation", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
