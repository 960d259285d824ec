"""Tests for apverify.bounds: hand-computed values, the Theorem 6 sign finding, and Lemma 9 measured."""

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from apverify.bounds import (
    AffineBound, chi, conjectured_greedy_bellman_ratio, curvature_ratio, entropy_shift, eps_greedy_bound,
    eps_greedy_bound_derived, eps_prime, greedy_bellman_ratio, nemhauser_ratio, nonnegativity_shift,
    partition_matroid_ratio, tangent_error, theorem7_bound,
)
from apverify.maximize import exhaustive_argmax, greedy_argmax
from apverify.setfun import SetFunction, epsilon_submodularity, set_to_mask

BETA = 1 - math.exp(-1)


def neg_entropy(b):
    b = np.asarray(b, dtype=float)
    nz = b[b > 0]
    return float(np.sum(nz * np.log(nz)))


# --------------------------------------------------------------------------- hand values

def test_nemhauser_ratio():
    assert nemhauser_ratio() == pytest.approx(0.6321205588285577, abs=1e-15)
    assert nemhauser_ratio(1) == 1.0 and nemhauser_ratio(2) == 0.75
    assert nemhauser_ratio(3) == pytest.approx(1 - 8 / 27)
    finite = [nemhauser_ratio(K) for K in range(1, 50)]
    assert all(a > b > nemhauser_ratio() for a, b in zip(finite, finite[1:]))
    with pytest.raises(ValueError, match="K"):
        nemhauser_ratio(0)


def test_greedy_bellman_ratios():
    assert greedy_bellman_ratio(0) == 1.0
    assert greedy_bellman_ratio(1) == pytest.approx(0.3995764, abs=1e-7)
    assert greedy_bellman_ratio(2) == pytest.approx(0.3995764 ** 2, abs=1e-7)
    assert conjectured_greedy_bellman_ratio(1) == pytest.approx(0.6321206, abs=1e-7)
    for t in range(1, 8):
        assert conjectured_greedy_bellman_ratio(t) ** 2 == pytest.approx(greedy_bellman_ratio(t))
        assert conjectured_greedy_bellman_ratio(t) > greedy_bellman_ratio(t)
    with pytest.raises(ValueError):
        greedy_bellman_ratio(-1)


def test_chi():
    assert chi(1) == 1.0  # (1 - 1)^0 = 1
    assert chi(2) == 1.5
    assert chi(3) == pytest.approx(1 + 2 / 3 + 4 / 9)
    for K in range(2, 40):
        assert chi(K) == pytest.approx(K * (1 - (1 - 1 / K) ** K))
        assert chi(K - 1) < chi(K) < K
    assert chi(10 ** 4) / 10 ** 4 == pytest.approx(BETA, rel=1e-4)


def test_eps_bounds_and_eps_prime():
    assert eps_greedy_bound(10.0, 0.1, 2) == pytest.approx(10 * BETA - 4 * 1.5 * 0.1)
    assert eps_greedy_bound(1.0, 0.0, 5) == pytest.approx(BETA)
    assert eps_greedy_bound_derived(10.0, 0.1, 2) == pytest.approx(7.5 - 0.15)
    assert eps_greedy_bound_derived(3.0, 0.2, 4) > eps_greedy_bound(3.0, 0.2, 4)
    assert eps_prime(0.9, 0.1) == pytest.approx(0.76)
    assert eps_prime(0.0, 1.0) == 4.0
    assert tangent_error(2.0, 0.25, 0.5, 0.5) == pytest.approx(2.0)
    with pytest.raises(ValueError, match="gamma"):
        tangent_error(1.0, 0.1, 1.0, 1.0)


def test_theorem7_recursion_hand_values():
    assert theorem7_bound(0, 0.3, 4) == AffineBound(1.0, 0.0)
    for t in range(5):  # without approximation error it reduces to Theorem 4
        b = theorem7_bound(t, 0.0, 3)
        assert b.ratio == pytest.approx(greedy_bellman_ratio(t)) and b.offset == 0.0
    eps, K, g = 0.1, 2, 0.9
    d1 = 4 * chi(K) * eps * (1 + BETA)
    assert theorem7_bound(1, eps, K, g).offset == pytest.approx(d1)
    d2 = BETA * g * d1 + 4 * chi(K) * eps * (1 + BETA * BETA ** 2)
    b2 = theorem7_bound(2, eps, K, g)
    assert (b2.ratio, b2.offset) == (pytest.approx(BETA ** 4), pytest.approx(d2))
    assert b2(10.0) == pytest.approx(BETA ** 4 * 10 - d2)
    assert theorem7_bound(3, eps, K, 0.0).offset == pytest.approx(4 * chi(K) * eps * (1 + BETA ** 5))
    # the additive error stays bounded in t when beta * gamma < 1: limit 4 chi eps / (1 - beta gamma)
    assert theorem7_bound(200, eps, K, 1.0).offset < 4 * chi(K) * eps * 2 / (1 - BETA)


def test_matroid_and_curvature_ratios():
    assert partition_matroid_ratio() == 0.5
    assert curvature_ratio(1.0) == pytest.approx(BETA)
    assert curvature_ratio(0.0) == 1.0
    assert curvature_ratio(0.5) == pytest.approx(2 * (1 - math.exp(-0.5)))


# --------------------------------------------------------------------------- Theorem 6: the sign

@pytest.mark.parametrize("n_states", [2, 3, 5, 8])
def test_theorem6_shift_makes_reward_non_positive(n_states):
    """rho = -H + log(1/|S|) lies in [-2 log|S|, -log|S|]: never non-negative for |S| >= 2."""
    rng = np.random.default_rng(n_states)
    beliefs = np.vstack([rng.dirichlet(np.ones(n_states) * a, size=200) for a in (0.1, 1.0, 10.0)]
                        + [np.eye(n_states), np.full((1, n_states), 1 / n_states)])
    printed = np.array([neg_entropy(b) + entropy_shift(n_states) for b in beliefs])
    corrected = np.array([neg_entropy(b) + nonnegativity_shift(n_states) for b in beliefs])
    L = math.log(n_states)
    assert entropy_shift(n_states) == pytest.approx(-L) and nonnegativity_shift(n_states) == pytest.approx(L)
    assert np.all(printed <= -L + 1e-12) and np.all(printed >= -2 * L - 1e-12)
    assert printed.max() == pytest.approx(-L)       # at a point mass
    assert printed.min() == pytest.approx(-2 * L)   # at the uniform belief
    assert np.all(corrected >= -1e-12) and np.all(corrected <= L + 1e-12)
    assert corrected.min() == pytest.approx(0.0, abs=1e-12) and corrected.max() == pytest.approx(L)


def test_entropy_shift_single_state_is_zero():
    assert entropy_shift(1) == 0.0 and nonnegativity_shift(1) == 0.0
    with pytest.raises(ValueError, match="n_states"):
        entropy_shift(0)


# --------------------------------------------------------------------------- Lemma 9 measured

def _almost_submodular(n, covers, T, bump):
    """Coverage plus bump * [T ⊆ X]: monotone, non-negative, ε-submodular for a measurable ε."""
    cov = np.zeros(1 << n, dtype=np.int64)
    for i, items in enumerate(covers):
        cov[1 << i: 2 << i] = cov[: 1 << i] | set_to_mask(items)
    m = np.arange(1 << n)
    vals = [Fraction(bin(c).count("1")) for c in cov.tolist()]
    table = np.array(vals, dtype=object) + np.where((m & T) == T, bump, Fraction(0))
    return SetFunction(table)


@settings(max_examples=80)
@given(st.integers(3, 6).flatmap(lambda n: st.tuples(
    st.just(n), st.lists(st.lists(st.integers(0, 6), max_size=3), min_size=n, max_size=n),
    st.integers(1, (1 << n) - 1), st.fractions(0, 4), st.integers(1, 3))))
def test_lemma9_bounds_hold_on_eps_submodular_functions(args):
    n, covers, T, bump, K = args
    f = _almost_submodular(n, covers, T, bump)
    eps = epsilon_submodularity(f).figures["epsilon"]
    g = greedy_argmax(f, K).value
    opt = exhaustive_argmax(f, K).value
    assert g >= eps_greedy_bound_derived(float(opt), float(eps), K) - 1e-9
    assert g >= eps_greedy_bound(float(opt), float(eps), K) - 1e-9


def test_lemma9_additive_term_is_needed():
    """|X| plus 2·[{1,2} ⊆ X]: greedy takes {0,1} (value 2) while OPT = {1,2} = 4 > 2 / 0.75."""
    f = _almost_submodular(3, [[0], [1], [2]], 0b110, Fraction(2))
    eps = epsilon_submodularity(f).figures["epsilon"]
    g, opt = greedy_argmax(f, 2), exhaustive_argmax(f, 2)
    assert (eps, g.selected, g.value, opt.selected, opt.value) == (2, (0, 1), 2, (1, 2), 4)
    assert g.value < nemhauser_ratio(2) * opt.value
    assert g.value >= eps_greedy_bound_derived(4.0, 2.0, 2) == 0.0
