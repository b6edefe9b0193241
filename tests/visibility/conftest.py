"""The slow reference kernels of the visibility family live beside its tests."""
import importlib.util
from pathlib import Path

import pytest


def load_reference(name: str):
    path = Path(__file__).with_name(f"{name}.py")
    spec = importlib.util.spec_from_file_location(f"visibility_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def reference_a1():
    return load_reference("reference_a1")
