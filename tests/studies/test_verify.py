"""Every built-in check of ``sensorplan verify`` passes, each as its own test (so that they spread
over the test workers); the family test folders test what the checks catch."""
import pytest

from sensorplan.studies import registry, verify

# checks whose docs promise more random points than the default minimum of 20
MIN_POINTS = {"potential-gradient": 1000, "potential-gradient-dilated": 1000, "alpha-dot": 1000,
              **{f"detection-gradient-{kind}": 50 for kind in ("boundary-vs-ad", "boundary-vs-fd", "ad-vs-fd",
                                                              "boundary-symbolic-vs-ad")}}
CHECKS = verify.builtin_checks()


def test_every_check_module_declares_checks():
    for entry in registry.entries(verify.CHECKS).values():
        assert verify.checks_of(entry.load()), entry.module
    assert len(CHECKS) >= 20 and set(MIN_POINTS) <= set(CHECKS)


@pytest.mark.parametrize("name", sorted(CHECKS))
def test_builtin_check_passes(name):
    (result,) = verify.run_checks([name], checks=CHECKS)
    assert result.name == name
    assert result.passed, result.to_dict()
    assert result.n_points >= MIN_POINTS.get(name, 20)
