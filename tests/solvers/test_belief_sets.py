"""solvers.belief_sets: the factored reachable sampler against apverify.beliefs.sample_reachable,
and the point-based / pointwise pruning of solvers.pbvi."""

from __future__ import annotations

import numpy as np
import pytest

from apverify.beliefs import sample_reachable
from apverify.model import ActivePerceptionPOMDP
from apverify.problems import random_active_perception, ring_tracking
from apverify.variants import robot_tracking
from solvers.belief_sets import _factored, _sample_factored
from solvers.pbvi import PBVISolver, prune_vectors


def mixed_readings():
    """Sensors with 2, 3 and 1 readings (padding of the joint readings differs per set)."""
    rng = np.random.default_rng(2)
    T = rng.dirichlet(np.ones(4), size=4)
    sensors = [rng.dirichlet(np.ones(z), size=4) for z in (2, 3, 1, 3)]
    return ActivePerceptionPOMDP(T, sensors, budget=3)


def one_reading_sensor():
    """A sensor with one reading next to a binary one, on 12 states: the set {0} has one joint
    reading, whose probability sample_reachable sums pairwise (S >= 8 makes that visible)."""
    rng = np.random.default_rng(3)
    T = rng.dirichlet(np.ones(12), size=12)
    return ActivePerceptionPOMDP(T, [rng.dirichlet(np.ones(z), size=12) for z in (1, 2)], budget=2)


MODELS = {"ring-fp": lambda: ring_tracking(11, 3, false_positive=0.05), "ring": lambda: ring_tracking(9, 2),
          "one-reading": one_reading_sensor,
          "robot": lambda: robot_tracking(3, 1), "random": lambda: random_active_perception(5, 4, 2, readings=3),
          "mixed": mixed_readings, "ring-70": lambda: ring_tracking(70, 2, false_positive=0.01)}


@pytest.mark.parametrize("name", sorted(MODELS))
@pytest.mark.parametrize("depth", [1, 3])
def test_factored_sampler_gives_sample_reachables_beliefs_bit_for_bit(name, depth):
    m = MODELS[name]()
    assert _factored(m)
    for seed, n in ((0, 300), (7, 300), (1, 1), (2, 2)):     # one walk: no pairwise sum over states
        np.testing.assert_array_equal(_sample_factored(m, n, depth, seed=seed),
                                      sample_reachable(m, n, depth, seed=seed))


def test_pointwise_prune_with_beliefs_keeps_exactly_the_same_vectors():
    rng = np.random.default_rng(0)
    for _ in range(200):
        n, S = rng.integers(1, 40), rng.integers(1, 6)
        V = rng.integers(-3, 3, (n, S)).astype(float)       # many exact duplicates and dominations
        B = rng.dirichlet(np.ones(S), size=rng.integers(1, 30))
        np.testing.assert_array_equal(prune_vectors(V), prune_vectors(V, beliefs=B))


def test_belief_prune_keeps_v_on_b_and_at_most_one_vector_per_belief():
    m = ring_tracking(6, 2, false_positive=0.05)
    solve = {mode: PBVISolver(30, maximizer="exhaustive", beliefs=25, tangents="per-state:3", prune=mode).solve(m)
             for mode in ("belief", "pointwise")}
    B = solve["belief"].tables["V"].beliefs
    for t, pol in enumerate(solve["belief"].policies[1:], start=1):
        assert len(pol) <= len(B)
    # V_t on B equals the best of the unpruned backup on B at the first step ...
    v_b, v_p = (solve[k].tables["V"].values for k in ("belief", "pointwise"))
    np.testing.assert_allclose(v_b[1], v_p[1], rtol=0, atol=1e-12)
    # ... and afterwards can only be lower (fewer vectors at the posteriors; the exact max over
    # actions is monotone in Γ), never higher
    assert all(np.all(a <= b + 1e-9) for a, b in zip(v_b, v_p))
    with pytest.raises(ValueError, match="prune"):
        PBVISolver(2, prune="sometimes").solve(m)
