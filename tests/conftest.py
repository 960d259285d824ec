"""Shared test settings: hypothesis profiles (``ci`` is loaded when the CI variable is set)."""

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("dev", max_examples=40, deadline=None)
settings.register_profile("ci", max_examples=120, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
PROFILE = "ci" if os.environ.get("CI") else os.environ.get("HYPOTHESIS_PROFILE", "dev")
settings.load_profile(PROFILE)

#: Examples of the reader-fuzzing tests (tests/apverify/test_reader_fuzz.py, marked slow): in the
#: ``ci`` profile 10,000 ``.pomdp`` mutants (about a minute on one core) and 2,000 JSON models and
#: generator specs each (the schema validation costs ~15 ms a model); 200 each otherwise.
FUZZ_EXAMPLES = ({"pomdp": 10_000, "json": 2_000, "spec": 2_000} if PROFILE == "ci"
                 else {"pomdp": 200, "json": 200, "spec": 200})

DATA = Path(__file__).parent / "data"


@pytest.fixture
def peer_models_dir() -> Path:
    return DATA / "peer-models"
