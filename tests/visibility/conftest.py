"""The slow reference kernels of the visibility family live beside its tests."""
import pytest


@pytest.fixture(scope="session")
def reference_a1(load_reference):
    return load_reference(__file__, "reference_a1")
