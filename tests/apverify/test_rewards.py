"""Belief rewards: negative entropy, PWLC sets, lifted state rewards, sympy expressions."""

from __future__ import annotations

import json
import math
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import xlogy

from apverify.rewards import (REWARD_KINDS, ExpressionReward, NegativeEntropy, PWLCReward, StateReward,
                              max_belief_reward, parse_reward_expression, quadratic_reward, renyi_reward,
                              reward_from_json, tsallis_reward)


def beliefs(n, min_mass=1e-3):
    """Hypothesis strategy: interior beliefs over n states (every mass >= about min_mass)."""
    return st.lists(st.floats(min_mass, 1.0), min_size=n, max_size=n).map(
        lambda w: np.asarray(w) / np.sum(w))


def hand_neg_entropy(B):
    B = np.asarray(B, float)
    return xlogy(B, B).sum(axis=-1)


# --------------------------------------------------------------------------- existing kinds

def test_negative_entropy_zero_log_zero_and_offset():
    rho = NegativeEntropy()
    assert rho.value([1.0, 0.0, 0.0]) == 0.0
    assert rho.value([0.5, 0.5]) == pytest.approx(-math.log(2))
    assert NegativeEntropy(offset=math.log(1 / 3)).value(np.full(3, 1 / 3)) == pytest.approx(2 * math.log(1 / 3))


def test_pwlc_reward_is_max_of_dot_products():
    V = np.array([[1.0, 0.0], [0.0, 1.0]])
    rho = PWLCReward(V)
    B = np.array([[0.2, 0.8], [0.9, 0.1]])
    np.testing.assert_allclose(rho.value(B), [0.8, 0.9])


# --------------------------------------------------------------------------- StateReward

def test_state_reward_is_linear_and_pwlc_with_one_vector():
    R = np.array([1.0, -2.0, 0.5])
    rho = StateReward(R)
    B = np.random.default_rng(0).dirichlet(np.ones(3), size=(4, 5))
    np.testing.assert_allclose(rho.value(B), B @ R)
    assert rho.is_pwlc and isinstance(rho, PWLCReward) and rho.n_vectors == 1
    np.testing.assert_array_equal(rho.gradient(B[0]), np.broadcast_to(R, (5, 3)))


def test_state_reward_exact_fractions_and_json_round_trip():
    R = np.array([Fraction(1, 3), Fraction(-2, 7)], dtype=object)
    rho = StateReward(R)
    b = np.array([Fraction(1, 2), Fraction(1, 2)], dtype=object)
    assert rho.value(b) == Fraction(1, 3) / 2 - Fraction(2, 7) / 2
    back = reward_from_json(json.loads(json.dumps(rho.to_json())))
    assert isinstance(back, StateReward) and back.kind == "state"
    assert list(back.R) == [Fraction(1, 3), Fraction(-2, 7)]


def test_state_reward_rejects_a_matrix():
    with pytest.raises(ValueError, match=r"StateReward.R: expected shape \(S,\)"):
        StateReward(np.ones((2, 2)))


# --------------------------------------------------------------------------- expressions

@pytest.mark.parametrize("text", ["sum(b*log(b))", "b1*log(b1) + b2*log(b2) + b3*log(b3)",
                                  "b_1*ln(b_1) + b_2*ln(b_2) + b_3*ln(b_3)"])
def test_expression_entropy_matches_hand_formula_including_corners(text):
    rho = ExpressionReward(text, 3)
    B = np.vstack([np.eye(3), [[0.5, 0.5, 0.0]], np.random.default_rng(1).dirichlet(np.ones(3), 20)])
    np.testing.assert_allclose(rho.value(B), hand_neg_entropy(B), atol=1e-14)
    assert np.all(np.isfinite(rho.value(B)))  # 0 ln 0 = 0, not nan


def test_expression_is_vectorised_over_leading_axes():
    rho = quadratic_reward(4)
    B = np.random.default_rng(2).dirichlet(np.ones(4), size=(3, 5))
    assert rho.value(B).shape == (3, 5)
    assert rho.gradient(B).shape == (3, 5, 4)
    assert rho.hessian(B).shape == (3, 5, 4, 4)
    np.testing.assert_allclose(rho.value(B), (B ** 2).sum(-1) - 1)  # −Σ b(1−b) = Σ b² − 1 on Δ


def test_constant_gradient_components_broadcast():
    rho = ExpressionReward("2*b1 + 3", 2)
    B = np.array([[0.3, 0.7], [1.0, 0.0]])
    np.testing.assert_array_equal(rho.gradient(B), [[2.0, 0.0], [2.0, 0.0]])
    np.testing.assert_allclose(rho.value(B), [3.6, 5.0])


@settings(max_examples=30, deadline=None)
@given(b=beliefs(3, 0.02))
@pytest.mark.parametrize("make", [quadratic_reward, lambda n: tsallis_reward(n, 3.0),
                                  lambda n: renyi_reward(n, 0.5), lambda n: ExpressionReward("sum(b*log(b))", n)])
def test_gradient_and_hessian_match_central_differences(make, b):
    rho = make(3)
    h = 1e-6
    E = np.eye(3)
    fd = (rho.value(b + h * E) - rho.value(b - h * E)) / (2 * h)
    np.testing.assert_allclose(rho.gradient(b), fd, rtol=1e-5, atol=1e-6)
    fd2 = (rho.gradient(b + h * E) - rho.gradient(b - h * E)) / (2 * h)
    np.testing.assert_allclose(rho.hessian(b), fd2, rtol=1e-4, atol=1e-4)


def test_entropy_gradient_is_infinite_at_the_boundary():
    g = ExpressionReward("sum(b*log(b))", 2).gradient(np.array([1.0, 0.0]))
    assert g[0] == pytest.approx(1.0) and g[1] == -np.inf


def test_named_rewards_match_their_formulas():
    B = np.random.default_rng(3).dirichlet(np.ones(3), 10)
    np.testing.assert_allclose(tsallis_reward(3, 2.0).value(B), (B ** 2).sum(-1) - 1)
    np.testing.assert_allclose(renyi_reward(3, 0.5).value(B), np.log(np.sqrt(B).sum(-1)) / (0.5 - 1))
    np.testing.assert_allclose(max_belief_reward(3).value(B), B.max(-1))
    assert not max_belief_reward(3).is_smooth and quadratic_reward(3).is_smooth
    with pytest.raises(ValueError, match="q > 0"):
        renyi_reward(3, 1.0)
    with pytest.raises(ValueError, match="q > 0"):
        tsallis_reward(3, -1.0)


def test_parse_syntax_xor_power_rational_and_vector_functions():
    expr, syms = parse_reward_expression("b1^2 + 0.5*b_2", 2)
    b1, b2 = syms
    assert expr == b1 ** 2 + sp.Rational(1, 2) * b2
    expr, syms = parse_reward_expression("max(b) + prod(b)", 3)
    assert expr == sp.Max(*syms) + syms[0] * syms[1] * syms[2]
    assert parse_reward_expression("b3", None)[1] == syms  # n inferred from the largest index


@pytest.mark.parametrize("text, n, message", [
    ("b1 + x", 2, "unknown symbols"),
    ("b + 1", 2, "may only appear inside"),
    ("b3", 2, "expected states b1..b2, found b3"),
    ("b0 + b1", 2, "numbered from 1"),
    ("sum(b", 2, "does not parse"),
    ("sum(b*log(b))", None, "give n_states"),
])
def test_parse_errors_name_the_problem(text, n, message):
    with pytest.raises(ValueError, match=message):
        ExpressionReward(text, n)


def test_wrong_belief_width_is_rejected():
    with pytest.raises(ValueError, match=r"expected beliefs of shape \(\.\.\., 3\)"):
        quadratic_reward(3).value(np.array([0.5, 0.5]))


def test_expression_from_sympy_expression():
    b1, b2 = sp.symbols("b1 b2")
    rho = ExpressionReward(b1 ** 2 + b2 ** 2)
    assert rho.n_states == 2
    np.testing.assert_allclose(rho.value([0.25, 0.75]), 0.625)
    with pytest.raises(ValueError, match="expected symbols"):
        ExpressionReward(sp.Symbol("x") + b1)


def test_expression_json_round_trip_and_registry():
    assert {"expr", "state", "pwlc", "neg-entropy"} <= set(REWARD_KINDS)
    rho = ExpressionReward("-sum(b*(1-b))", 3)
    d = json.loads(json.dumps(rho.to_json()))
    assert d == {"kind": "expr", "expr": "-sum(b*(1-b))", "n_states": 3}
    back = reward_from_json(d)
    assert back == rho and back == quadratic_reward(3)
    assert back != ExpressionReward("sum(b*log(b))", 3)
    B = np.random.default_rng(4).dirichlet(np.ones(3), 5)
    np.testing.assert_allclose(back.value(B), rho.value(B))
