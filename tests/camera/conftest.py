"""Camera tests make many tiny BLAS calls: run them with single-threaded OpenBLAS
(see :mod:`sensorplan.studies.blas`). The slow reference kernels live beside the tests."""
import pytest

from sensorplan.studies.blas import single_threaded_blas

single_threaded_blas()


@pytest.fixture(scope="session")
def reference_dpgp(load_reference):
    return load_reference(__file__, "reference_dpgp")


@pytest.fixture(scope="session")
def reference_coverage(load_reference):
    return load_reference(__file__, "reference_coverage")


@pytest.fixture(scope="session")
def reference_dpgp_blocks(load_reference):
    return load_reference(__file__, "reference_dpgp_blocks")
