"""The derived rounding floor of the scalar comparisons (proofs_checks/_rounding.py; issue 26, deliverable 1):
Theorems 4/6/7's V^G >= r V* - d, Q's sign, Theorem 3's and the matroid's Q(a^G) >= r Q(a*), the convexity
gaps. Each decision is never finer than its proven rounding: a failure of twice the floor is reported, one of
half the floor is not, and the floor grows with the computation."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from apverify.bounds import greedy_bellman_ratio, nemhauser_ratio, theorem7_bound
from apverify.problems import from_spec
from apverify.setfun import rounding_floor, gamma_n
from proofs_checks import _rounding
from proofs_checks._cases import shift_weight
from proofs_checks._common import policy_set, q_cases
from proofs_checks._convexity import jensen_chord, midpoint_convexity
from proofs_checks._rounding import (at_most, mixture_rounding, ops_for, ratio_error, tree_rounding, value_error,
                                     worst_status)
from proofs_checks.thm3_nemhauser import lattice_records
from proofs_checks.thm4_greedy_bound import bound_errors, q_hypotheses, shifted_comparison
from proofs_checks.thm7_approx_bound import _compare as thm7_compare
from proofs_checks.thm7_approx_bound import _lower_errors
from solvers.tree import values as tree_values
from tests import naive_tree

#: a tolerance whose band (x100 on each side) lies far below every floor used here
TINY_TOL = 1e-30


def test_ops_for_makes_setfuns_floor_at_least_the_error():
    for err, scale in [(1e-14, 1.0), (3e-12, 40.0), (1e-16, 0.01), (5e-9, 2.0)]:
        n = ops_for(err, scale)
        assert rounding_floor(max(1.0, scale), n, 2) >= err
        if err >= 1e-14 * max(1.0, scale):        # and not much more than needed (above the subtraction's own)
            assert rounding_floor(max(1.0, scale), n // 2, 2) < err
    assert ops_for(None, 1.0) is None and ops_for(float('nan'), 1.0) is None
    assert rounding_floor(1.0, ops_for(float('inf'), 1.0), 2) == float('inf')


def test_the_comparison_floor_grows_with_the_computation():
    small, big = from_spec("ring:cells=3,k=1"), from_spec("ring:cells=5,k=2")
    a, g = np.array([2.0]), np.array([1.0])
    for m in (small, big):
        errs = [float(bound_errors(m, t, a, g, 0.0, greedy_bellman_ratio(t))[0]) for t in (1, 2, 3, 4)]
        assert all(x < y for x, y in zip(errs, errs[1:]))
    assert bound_errors(big, 2, a, g, 0.0, 0.5)[0] > bound_errors(small, 2, a, g, 0.0, 0.5)[0]
    # a larger shift adds its own rounding; the mixture count exceeds the plain one
    r = tree_rounding(small, 2)
    assert value_error(r, 1.0, shift=10.0, t=2) > value_error(r, 1.0, shift=0.0, t=2)
    assert mixture_rounding(small, 2).error > r.error
    # a reward whose rounding is not derived keeps setfun's default (None all the way)
    assert ratio_error(None, 2, a, g, 0.0, 0.5, 0.0) is None


def _bound_table(model, t, delta, shift):
    """V*_t at one belief and V^G_t = r (V* + s) - s - delta: a failure of eq. bound by exactly delta."""
    B = model.initial_belief[None]
    vs = np.asarray(tree_values(model, B, t, "optimal"), float)
    s = shift * shift_weight(model, t)
    r = greedy_bellman_ratio(t)
    vg = r * (vs + s) - s - delta
    return B, {t: (vs, vg)}, s, r


@pytest.mark.parametrize("shift", [np.log(3), 0.0])
def test_thm4_and_thm6_conclusion_reports_twice_the_floor_and_not_half(shift):
    m, t = from_spec("ring:cells=3,k=1"), 2
    B, _, s, r = _bound_table(m, t, 0.0, shift)
    vs = np.asarray(tree_values(m, B, t, "optimal"), float)
    a = vs + s
    floor = float(bound_errors(m, t, a, r * a, s, r)[0])
    assert floor > 1e-14       # derived: well above one rounding of |V|
    for factor, held in ((2.0, False), (0.5, True)):
        _, table, _, _ = _bound_table(m, t, factor * floor, shift)
        assert shifted_comparison(m, B, table, shift, tol=TINY_TOL)["held"] is held


def test_thm7_conclusion_reports_twice_the_floor_and_not_half():
    m, t, K, eps = from_spec("ring:cells=3,k=1"), 2, 1, 0.01
    B = m.initial_belief[None]
    vs = np.asarray(tree_values(m, B, t, "optimal"), float) + np.log(3) * shift_weight(m, t)
    bnd = theorem7_bound(t, eps, K, float(m.discount))
    floor = float(_lower_errors(m, t, vs, bnd(vs), 0.0, bnd, K, None)[0])
    assert floor > 1e-14
    for factor, held in ((2.0, False), (0.5, True)):
        table = {t: (vs, bnd(vs) - factor * floor)}
        assert thm7_compare(m, B, table, 0.0, {t: eps}, K, None, tol=TINY_TOL)[0] is held


def test_q_non_negativity_reports_twice_the_floor_and_not_half():
    m, t = from_spec("ring:cells=3,k=1"), 1
    B = m.initial_belief[None]
    specs = policy_set(m, t, 0, families=("optimal",))
    floor = float(value_error(tree_rounding(m, t), 0.0, t=t)) * (1 + 1e-6)
    for factor, status in ((2.0, "fails"), (0.5, "undecided")):   # within the floor: not refuted (sampled)
        def inject(name, tt, kind, arr, d=factor * floor):
            return arr - np.nanmin(arr) - d
        hyps, fig = q_hypotheses(m, B, t, specs, shift=0.0, tol=TINY_TOL, inject=inject)
        assert hyps[0].name == "non-negative" and hyps[0].status == status, hyps[0].reason


def _thm3_case(model, delta):
    """A real Q*_1 case of ``model`` (3 sensors, K = 2) whose table is replaced by one where greedy takes
    {0} then {0, 1} (value 1.1) and the optimum {1, 2} makes r Q(a*) - Q(a^G) = delta."""
    c = q_cases(model, model.initial_belief[None], 1, policy_set(model, 1, 0, families=("optimal",)))[0]
    v = np.full(8, np.nan)
    v[0], v[1], v[2], v[4], v[3], v[5] = 0.0, 1.0, 0.9, 0.9, 1.1, 1.05
    v[6] = (1.1 + delta) / nemhauser_ratio()
    v[7] = 2.0                                       # three sensors: beyond K = 2
    return dataclasses.replace(c, values=v)


def test_thm3_conclusion_reports_twice_the_floor_and_not_half():
    m = from_spec("ring:cells=3,k=2")
    c = _thm3_case(m, 0.0)
    floor = float(ratio_error(c.rounding, c.t, c.values[6], 1.1, 0.0, nemhauser_ratio(), gamma_n(4)))
    assert floor > 1e-15
    for factor, ok in ((2.0, False), (0.5, True)):
        case = _thm3_case(m, factor * floor)
        recs, _, _ = lattice_records(m, [case], shift=0.0, tol=TINY_TOL, ratio=nemhauser_ratio())
        assert recs[0].conclusion is ok


def test_midpoint_convexity_reports_twice_the_floor_and_not_half():
    m = from_spec("ring:cells=3,k=1")
    r = mixture_rounding(m, 1)
    w = np.array([0.3, -0.2, 0.5])
    pool = np.vstack([m.initial_belief, [0.2, 0.3, 0.5]])
    # V linear: every chord is exact but for rounding; the mixtures get a bump of delta
    e_scale = float(value_error(r, 0.5)) * 2.5 * (1 + 1e-6)       # >= the derived floor of each pair (|V| <= 0.5)
    for factor, status in ((2.0 * 2, "fails"), (0.5 / 4, "holds")):
        def value_fn(X, d=factor * e_scale):
            V = np.asarray(X, float) @ w
            n = len(V) // 3
            V[2 * n:] += d
            return V
        res = midpoint_convexity(value_fn, pool, 6, seed=1, tol=TINY_TOL, rounding=r)
        assert res["status"] == status, res


def test_jensen_chord_reports_twice_the_floor_and_not_half():
    m = from_spec("ring:cells=3,k=1")
    r = mixture_rounding(m, 0)
    w = np.array([0.3, -0.2, 0.5])
    b = np.array([0.2, 0.3, 0.5])
    base = jensen_chord(m, b, (), 0, lambda X: np.asarray(X, float) @ w, tol=TINY_TOL, rounding=r)
    n_mix = 1                                        # X = {} has one reading: one mixture, the last row
    floor = 2 * float(value_error(r, 0.5)) * (1 + 1e-3)
    assert base["status"] == "holds"
    for factor, status in ((4.0, "fails"), (0.25, "holds")):
        def value_fn(X, d=factor * floor):
            V = np.asarray(X, float) @ w
            V[-n_mix:] += d
            return V
        assert jensen_chord(m, b, (), 0, value_fn, tol=TINY_TOL, rounding=r)["status"] == status


def test_worst_status_finds_a_failure_that_is_not_the_largest_gap():
    # the largest gap lies within its (large) floor; a smaller gap with a small floor fails
    status, k = worst_status([1e-10, 5e-11], 1.0, [1e-9, 1e-13], tol=TINY_TOL)
    assert (status, k) == ("fails", 1)
    assert worst_status([1e-10, 5e-11], 1.0, None, tol=TINY_TOL) == ("fails", 0)


@settings(max_examples=12, deadline=None)
@given(states=st.integers(2, 4), sensors=st.integers(1, 3), seed=st.integers(0, 10_000), t=st.integers(1, 3))
def test_tree_and_naive_tree_differ_by_at_most_the_derived_bound(states, sensors, seed, t):
    """Soundness, differentially on random models: the tree and the naive tree compute V*_t and the
    comparisons built on it in different orders; each value is within E_t of the exact one, so the two
    differ by at most 2 E_t, and so does the difference of a comparison (r V* - V*: within the bound of
    ratio_error on each side)."""
    m = from_spec(f"random:states={states},sensors={sensors},k={min(2, sensors)},seed={seed}")
    rng = np.random.default_rng(seed)
    B = np.vstack([m.initial_belief, rng.dirichlet(np.ones(m.n_states), size=3)])
    a = np.asarray(tree_values(m, B, t, "optimal"), float)
    b = np.asarray(naive_tree.optimal_values(m, [t], beliefs=B)[t], float)
    r_t = tree_rounding(m, t)
    assert np.max(np.abs(a - b)) <= 2 * r_t.error
    r = greedy_bellman_ratio(t)
    err = ratio_error(r_t, t, a, a, 0.0, r, gamma_n(8 * t + 4))
    assert np.all(np.abs((r * a - a) - (r * b - b)) <= 2 * err)
    # so a decision taken on either computation agrees where the gap is beyond twice the floor
    for x, y, e, xn, yn in zip(r * a, a, err, r * b, b):
        if abs(x - y) > 2 * e and abs(x - y) > 1e-8 * max(1.0, abs(y)):
            assert at_most(x, y, abs(y), e) == at_most(xn, yn, abs(yn), e)


def test_other_rho_keeps_the_documented_default():
    """A rho whose rounding is not derived (a sympy expression) gets no count: None, so setfun's 256."""
    from apverify.rewards import ExpressionReward
    from proofs_checks._approx import with_reward

    m = with_reward(from_spec("ring:cells=3,k=1"), ExpressionReward("-sum(b*(1-b))", 3), " [quadratic]")
    assert tree_rounding(m, 2) is None and _rounding.value_error(None, 1.0) is None
    assert "ExpressionReward" in _rounding.__doc__


def test_without_the_derived_count_the_fixed_floor_hides_a_real_failure(monkeypatch):
    """Negative control: with setfun's fixed n = 256 (ops_for mutated to None), a failure of twice the derived
    floor at ring:cells=3,k=1, t = 2 lies below the fixed floor (about 1.1e-13) and is not reported — the
    derivation, not the tolerance, is what reports it."""
    m, t, shift = from_spec("ring:cells=3,k=1"), 2, np.log(3)
    B, _, s, r = _bound_table(m, t, 0.0, shift)
    a = np.asarray(tree_values(m, B, t, "optimal"), float) + s
    floor = float(bound_errors(m, t, a, r * a, s, r)[0])
    assert 2 * floor < rounding_floor(max(1.0, float(a[0])), 256, 2)
    _, table, _, _ = _bound_table(m, t, 2 * floor, shift)
    assert shifted_comparison(m, B, table, shift, tol=TINY_TOL)["held"] is False
    monkeypatch.setattr(_rounding, "ops_for", lambda error, scale: None)
    assert shifted_comparison(m, B, table, shift, tol=TINY_TOL)["held"] is True


def test_lemma8_posterior_error_floor_grows_and_decides():
    """Lemma 8's measured posterior error |(Q - Q~) - drho| / gamma against eta: its floor grows with t, and a
    measured error of eta plus twice the floor is a refutation while eta plus half of it is not."""
    from proofs_checks._approx import approximate
    from proofs_checks.lemma_eps_submodular import _post_error

    m = from_spec("ring:cells=3,k=1")
    approx, _, _ = approximate(m, "per-state:2", 0)
    errs = [_post_error(m, approx, t, None, 2.0, 0.1, float(m.discount)) for t in (1, 2, 3)]
    assert errs[0] < errs[1] < errs[2]
    eta = 0.05
    assert at_most(eta + 2 * errs[1], eta, 1.0, errs[1], tol=TINY_TOL) == "fails"
    assert at_most(eta + 0.5 * errs[1], eta, 1.0, errs[1], tol=TINY_TOL) == "holds"
