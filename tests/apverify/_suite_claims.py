"""Claims used by the suite tests (importable by worker processes and subprocesses)."""

import time

from apverify.claims import Claim, Hypothesis
from apverify import registry


class SleepyClaim(Claim):
    """Holds after sleeping ``delay`` seconds; violated on models with an even number of states."""

    id = "test-sleepy"
    statement = "a model has an odd number of states"

    def check(self, model, *, horizon=2, seed=0, delay=0.0, **options):
        time.sleep(delay)
        hyp = [Hypothesis("always", True, "no hypothesis")]
        ok = model.n_states % 2 == 1
        return self.result(model, hyp, ok, horizon=horizon, seed=seed,
                           figures={"states": model.n_states, "ratio_by_t": {"1": 1.0, "2": 0.9}},
                           witness=None if ok else {"states": model.n_states})


def install():
    registry.register("check", SleepyClaim.id, SleepyClaim)
