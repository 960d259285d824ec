"""Belief prediction, Bayes update, trees and sampling."""

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, strategies as st

from apverify.beliefs import (belief_tree, observation_probabilities, predict, sample_reachable,
                              sample_uniform, update, update_one)
from apverify.problems import ring_tracking
from apverify.strategies import active_perception_pomdps, beliefs, pomdps

from tests.apverify.test_model import tiger


def test_tiger_listen_hear_left_gives_085():
    m = tiger()
    b = update_one(m.initial_belief, m.transition(0), m.observation(0), z=0)
    assert b[0] == pytest.approx(0.85, abs=1e-15)
    b2 = update_one(b, m.transition(0), m.observation(0), z=0)
    # by hand: 0.85^2 / (0.85^2 + 0.15^2)
    assert b2[0] == pytest.approx(0.85**2 / (0.85**2 + 0.15**2))


def test_update_matches_bayes_rule_by_hand():
    m = ring_tracking(cells=3, k=1, p=0.7, stay=0.6)
    b = np.array([0.5, 0.3, 0.2])
    T, O = m.transition((1,)), m.observation((1,))
    post, probs = update(b, T, O)
    pred = np.array([b[0] * 0.6 + b[1] * 0.2 + b[2] * 0.2,
                     b[0] * 0.2 + b[1] * 0.6 + b[2] * 0.2,
                     b[0] * 0.2 + b[1] * 0.2 + b[2] * 0.6])
    assert probs[0] == pytest.approx(0.7 * pred[1])
    np.testing.assert_allclose(post[0], [0, 1, 0])
    np.testing.assert_allclose(post[1], pred * [1, 0.3, 1] / (1 - 0.7 * pred[1]))


def test_batched_update_equals_one_by_one():
    m = ring_tracking(cells=4, k=2, p=0.8, false_positive=0.1)
    B = sample_uniform(7, 4, seed=3)
    a = (0, 2)
    post, probs = update(B, m.transition(a), m.observation(a))
    assert post.shape == (7, 4, 4) and probs.shape == (7, 4)
    for i in range(7):
        for z in range(4):
            np.testing.assert_allclose(post[i, z], update_one(B[i], m.transition(a), m.observation(a), z))
    np.testing.assert_allclose(probs, observation_probabilities(B, m.transition(a), m.observation(a)))


def test_zero_probability_observation_gives_the_prediction():
    m = ring_tracking(cells=3, k=1, p=1.0)
    b = np.array([1.0, 0.0, 0.0])
    post, probs = update(b, np.eye(3), m.observation((2,)))
    assert probs[0] == 0
    np.testing.assert_array_equal(post[0], b)
    with pytest.raises(ValueError, match="probability 0"):
        update_one(b, np.eye(3), m.observation((2,)), 0)


def test_exact_update_stays_rational():
    h = Fraction(1, 2)
    T = np.array([[Fraction(1), Fraction(0)], [Fraction(0), Fraction(1)]], dtype=object)
    O = np.array([[Fraction(17, 20), Fraction(3, 20)], [Fraction(3, 20), Fraction(17, 20)]], dtype=object)
    post, probs = update(np.array([h, h], dtype=object), T, O)
    assert post[0, 0] == Fraction(17, 20) and probs[1] == h


@given(pomdps(), st.data())
def test_any_update_of_a_valid_model_is_a_distribution(model, data):
    b = data.draw(beliefs(model.n_states, allow_zeros=True))
    a = data.draw(st.integers(0, model.n_actions - 1))
    post, probs = update(b, model.transition(a), model.observation(a))
    assert np.all(post >= -1e-15) and np.allclose(post.sum(axis=-1), 1.0)
    assert probs.sum() == pytest.approx(1.0)
    # the expectation of the posterior is the prediction (law of total probability)
    np.testing.assert_allclose(probs @ post, predict(b, model.transition(a)), atol=1e-12)


@given(active_perception_pomdps(exact=True, max_states=3))
def test_exact_updates_are_exact_distributions(model):
    for a in model.actions()[:4]:
        post, probs = update(model.initial_belief, model.transition(a), model.observation(a))
        assert sum(probs) == 1
        assert all(sum(row) == 1 for row in post)


def test_belief_tree_levels_and_probabilities():
    m = ring_tracking(cells=3, k=1)
    tree = belief_tree(m, depth=2)
    # 4 actions (empty set + 3 singletons); the empty set has one observation, cameras two
    assert len(tree.beliefs[1]) == 1 + 3 * 2
    for d in (1, 2):
        # for each parent and action, the observation probabilities sum to 1
        key = tree.parent[d] * len(tree.actions) + tree.action[d]
        sums = np.bincount(key, weights=tree.prob[d])
        np.testing.assert_allclose(sums[sums > 0], 1.0)
    # the reach probabilities of each action sequence sum to 1: 4 sequences per level-1 node
    assert tree.reach[2].sum() == pytest.approx(len(tree.actions) ** 2)
    assert tree.all_beliefs().shape == (1 + 7 + len(tree.beliefs[2]), 3)


def test_sampling_is_seeded_and_valid():
    m = ring_tracking(cells=5, k=2)
    a = sample_reachable(m, 20, depth=4, seed=7)
    b = sample_reachable(m, 20, depth=4, seed=7)
    c = sample_reachable(m, 20, depth=4, seed=8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    np.testing.assert_allclose(a.sum(axis=1), 1.0)
    u = sample_uniform(500, 3, seed=1)
    np.testing.assert_allclose(u.mean(axis=0), 1 / 3, atol=0.05)
