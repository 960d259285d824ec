"""Theorem 5's counterexample, recomputed by a second, independent evaluator.

The thm5 check measures Q tables with ``solvers.tree``. Here Q*_2(b, 𝔞) on ``parity:k=1`` is
rebuilt from ``tests.naive_tree.optimal_value`` (the naive oracle, a separate belief-tree implementation) and the
Bayes update, and compared with the tree and with the closed form: at the uniform belief,

    Q*_2({0,1}) − Q*_2({1}) − [Q*_2({0}) − Q*_2(∅)] = γ² ln 2,

a supermodular gain of two conditionally independent, noiseless sensors.
"""

import math

import numpy as np
import pytest

from apverify.beliefs import update
from tests.naive_tree import optimal_value
from apverify.frameworks import RhoPOMDP
from apverify.problems import parity_dynamics
from solvers.tree import q_table


def q2_independent(model, b, action):
    """Q*_2(b, 𝔞) = ρ(b) + γ Σ_z Pr(z | b, 𝔞) V*_1(b^{𝔞,z}), V*_1 from the naive oracle."""
    rho = model.belief_reward
    post, probs = update(b, model.transition(action), model.observation(action))
    problem = RhoPOMDP(model)
    cont = sum(p * optimal_value(problem, 1, belief=post[z]) for z, p in enumerate(probs) if p > 0)
    return float(rho.value(b)) + model.discount * cont


def test_parity_q_table_is_supermodular_by_gamma_squared_ln2_in_both_evaluators():
    m = parity_dynamics(k=1)
    b = m.initial_belief
    q = {a: q2_independent(m, b, a) for a in [(), (0,), (1,), (0, 1)]}
    gap = q[(0, 1)] - q[(1,)] - (q[(0,)] - q[()])
    assert gap == pytest.approx(m.discount ** 2 * math.log(2), abs=1e-12)
    table = q_table(m, np.array([b]), 2, kind="optimal")
    for a, v in q.items():
        assert table.q(0, a) == pytest.approx(v, abs=1e-12)


def test_with_budget_two_the_violation_vanishes():
    m = parity_dynamics(k=2)
    b = m.initial_belief
    q = {a: q2_independent(m, b, a) for a in [(), (0,), (1,), (0, 1)]}
    assert q[(0, 1)] - q[(1,)] - (q[(0,)] - q[()]) <= 1e-12
