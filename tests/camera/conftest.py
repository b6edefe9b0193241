"""Camera tests make many tiny BLAS calls: run them with single-threaded OpenBLAS
(see :mod:`sensorplan.studies.blas`). The slow reference kernels live beside the tests."""
import importlib.util
from pathlib import Path

import pytest

from sensorplan.studies.blas import single_threaded_blas

single_threaded_blas()


def load_reference(name: str):
    """A module of slow reference implementations kept in this folder."""
    spec = importlib.util.spec_from_file_location(f"camera_{name}", Path(__file__).with_name(f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def reference_dpgp():
    return load_reference("reference_dpgp")


@pytest.fixture(scope="session")
def reference_coverage():
    return load_reference("reference_coverage")
