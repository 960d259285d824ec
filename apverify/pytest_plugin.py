"""A pytest plugin so that a project asserts the paper's guarantees on its own models.

Installed with apverify (entry point ``pytest11``), it adds

* the fixture ``apverify_claim`` — a callable ``apverify_claim(claim, model, horizon=2, **options)``
  that runs the check, attaches its JSON result to the test report and fails the test unless
  the verdict is ``holds`` or ``vacuous``;
* the marker ``@pytest.mark.apverify_claim("thm5-submodular", horizon=3)``, which asserts the
  claim on the test's ``model`` fixture before the test runs;
* the command-line option ``--apverify-horizon`` (default 2) used when a call gives none.

Example::

    def test_my_cameras_are_submodular(apverify_claim):
        apverify_claim("thm5-submodular", "cameras.json", horizon=3)
"""

from __future__ import annotations

import json

import pytest


def pytest_addoption(parser):
    group = parser.getgroup("apverify")
    group.addoption("--apverify-horizon", type=int, default=None,
                    help="default horizon for apverify_claim checks (default 2)")


def pytest_configure(config):
    config.addinivalue_line("markers", "apverify_claim(claim, **options): assert an apverify claim "
                            "on the test's `model` fixture before the test runs")


@pytest.fixture
def apverify_claim(request):
    """Assert a claim of the paper on a model; see :func:`apverify.claims.assert_claim`."""
    from apverify.claims import assert_claim

    default_h = request.config.getoption("--apverify-horizon") or 2

    def check(claim, model, horizon=None, **options):
        result = assert_claim(claim, model, horizon=horizon or default_h, **options)
        request.node.user_properties.append(("apverify", json.dumps(result.to_json())))
        return result

    return check


@pytest.fixture(autouse=True)
def _apverify_marker(request):
    marker = request.node.get_closest_marker("apverify_claim")
    if marker is None:
        yield
        return
    from apverify.claims import assert_claim

    if "model" not in request.fixturenames:
        raise pytest.UsageError("@pytest.mark.apverify_claim needs a `model` fixture in the test")
    model = request.getfixturevalue("model")
    claim = marker.args[0]
    assert_claim(claim, model, **marker.kwargs)
    yield
