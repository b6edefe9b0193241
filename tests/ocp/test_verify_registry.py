"""`sensorplan verify` fails (exit 1) when a declared closed form is wrong."""
import json

import numpy as np

from sensorplan.models import unicycle
from sensorplan.studies import cli, registry, verify
from sensorplan.studies.verify import central_difference, compare, register_check

NAME = "test.wrong_unicycle_phi"


def _wrong_phi(q, u, dt):
    """(4.99) with the sign of the heading column flipped: a deliberately wrong closed form."""
    phi, _ = unicycle.discrete_jacobians_closed_form(q, u, dt)
    phi[:2, 2] *= -1
    return phi


@register_check(NAME)
def _check(rng):
    step = unicycle.discrete()
    pairs = []
    for _ in range(20):
        q, u, dt = rng.normal(size=3), rng.normal(size=2), 0.1
        pairs.append((_wrong_phi(q, u, dt), central_difference(lambda z: np.asarray(step(z, u, dt)).ravel(), q)))
    return compare(NAME, pairs, 1e-6, floor=1.0)


def test_verify_exits_1_on_a_wrong_closed_form(capfd):
    assert cli.main(["verify", "--plugin", __file__, NAME, "--json"]) == 1
    report = json.loads(capfd.readouterr().out)
    assert report["passed"] is False and report["checks"][0]["name"] == NAME
    assert report["checks"][0]["max_rel_err"] > 1e-3
    assert cli.main(["verify", "unicycle.discrete_jacobians", "--json"]) == 0
    assert json.loads(capfd.readouterr().out)["passed"] is True
    assert cli.main(["verify", NAME]) == 2  # not a built-in check without its plugin: bad input


def test_a_module_declares_its_own_checks_only():
    declared = verify.checks_of(registry.load_file(__file__, "--plugin", prefix="test_checks"))
    assert list(declared) == [NAME]
    assert NAME not in verify.builtin_checks() and "unicycle.discrete_jacobians" in verify.builtin_checks()
