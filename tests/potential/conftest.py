"""The slow reference kernels of the potential family live beside its tests."""
import pytest


@pytest.fixture(scope="session")
def reference_simulation(load_reference):
    return load_reference(__file__, "reference_simulation")


@pytest.fixture(scope="session")
def reference_baselines(load_reference):
    return load_reference(__file__, "reference_baselines")
