"""Theorem 5's hypothesis z^{t:k} ⊥ given s^k (apverify.independence) and the ci-multistep check."""

import itertools

import numpy as np
import pytest

from apverify.independence import NAME, decide_multistep_ci, reading_steps
from apverify.model import ActivePerceptionPOMDP
from apverify.problems import from_spec
from proofs_checks._common import belief_set
from proofs_checks.ci_multistep import MultiStepIndependence


def _decide(spec, h=2, n=3):
    m = from_spec(spec)
    return decide_multistep_ci(m, belief_set(m, n, h, 0), h)


def test_static_world_holds_structurally_for_every_belief_and_policy():
    h = _decide("ring:cells=4,k=2,stay=1.0", h=3)
    assert h.status == "holds" and h.method == "exact" and h.scope["policies"] == "every policy"
    assert "identity" in h.reason


def test_a_permutation_world_holds_too():
    T = np.roll(np.eye(3), 1, axis=1)  # the target walks deterministically around the ring
    base = from_spec("ring:cells=3,k=2")
    m = ActivePerceptionPOMDP(T, [np.asarray(o) for o in base.sensors], budget=2)
    h = decide_multistep_ci(m, belief_set(m, 2, 2, 0), 3)
    assert h.status == "holds" and "permutation" in h.reason


@pytest.mark.parametrize("spec", ["ring:cells=3,k=1", "ring:cells=5,k=2", "parity:k=1",
                                  "random:states=3,sensors=2,k=1,seed=0"])
def test_moving_targets_fail_with_an_exact_pair(spec):
    h = _decide(spec)
    assert h.status == "fails" and h.method == "exact" and "exact in rational arithmetic" in h.reason


def test_the_pair_found_is_dependent_by_an_independent_enumeration():
    """ring:cells=3,k=1 at the uniform belief: brute-force joint of (s1, s2, z_cam0, z_cam1) at step 1."""
    m = from_spec("ring:cells=3,k=1")
    T = np.asarray(m.transition(()), float)
    O0, O1 = (np.asarray(o, float) for o in m.sensors[:2])
    b = np.full(3, 1 / 3)
    J = np.zeros((2, 2, 3))  # z0, z1, s2
    for s0, s1, s2, z0, z1 in itertools.product(range(3), range(3), range(3), range(2), range(2)):
        J[z0, z1, s2] += b[s0] * T[s0, s1] * O0[s1, z0] * O1[s1, z1] * T[s1, s2]
    ps = J.sum(axis=(0, 1))
    cond = J / ps
    prod = cond.sum(axis=1)[:, None, :] * cond.sum(axis=0)[None, :, :]
    assert np.abs(cond - prod).max() > 1e-2  # dependent given the next state
    h = decide_multistep_ci(m, b[None], 2)
    assert h.status == "fails"


def test_correlated_sensors_fail_at_one_step():
    h = _decide("xor:states=2,k=2", h=1)
    assert h.status == "fails" and "eq. 16" in h.reason


def test_uninformative_sensors_in_a_moving_world_are_undecided():
    m = ActivePerceptionPOMDP(np.full((2, 2), 0.5), [np.full((2, 2), 0.5), np.full((2, 2), 0.5)], budget=2)
    h = decide_multistep_ci(m, m.initial_belief[None], 2)
    assert h.status == "undecided"


def test_terminal_zero_rewards_one_reading_fewer():
    assert reading_steps(2) == 2 and reading_steps(2, "zero") == 1 and reading_steps(1, "zero") == 1
    assert _decide("parity:k=1", h=reading_steps(2, "zero")).status == "holds"  # eq. 16 only


def test_ci_multistep_check_is_violated_on_moving_targets_and_holds_when_static():
    c = MultiStepIndependence()
    r = c.check(from_spec("ring:cells=3,k=1"), horizon=2)
    assert r.verdict == "violated" and r.hypotheses[0].holds and r.witness["name"] == NAME
    assert c.check(from_spec("parity:k=1"), horizon=2).verdict == "violated"
    assert c.check(from_spec("ring:cells=3,k=2,stay=1.0"), horizon=3).verdict == "holds"
    assert c.check(from_spec("xor:states=2,k=2"), horizon=2).verdict == "vacuous"
