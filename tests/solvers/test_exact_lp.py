"""Tests of solvers.exact_lp: δ(α, Q) in rational arithmetic against values derived by hand,
against HiGHS (differential), on ties constructed exactly at δ = ε on both sides, on degenerate
LPs, on the ε-ties float64 leaves open in exact VI on shuttle.95 (fixture), and its hook in
solvers.prune.region_lp._decide. Every verdict is checked by its certificate with :func:`check_verdict`
(Fractions, no LP)."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from solvers.prune import lark, region_lp
from solvers.exact_lp import ExactLPError, check_verdict, decide, exact_region_lp

F = Fraction
FIXTURE = Path(__file__).parent / "data" / "shuttle_eps_ties.npz"


def _highs(alpha, Q):
    """δ and the optimal belief by scipy's HiGHS on the primal max α·b − v, Qb ≤ v, b ∈ Δ."""
    n, S = Q.shape
    res = linprog(np.r_[-alpha, 1.0], A_ub=np.hstack([Q, -np.ones((n, 1))]), b_ub=np.zeros(n),
                  A_eq=np.r_[np.ones(S), 0.0][None], b_eq=[1.0], bounds=[(0, 1)] * S + [(None, None)],
                  method="highs")
    assert res.status == 0
    return -res.fun, res.x[:S]


def _exact_delta_bracket(alpha, Q, res):
    """Weak duality by hand: min_q (α − q)·b ≤ δ ≤ max_s (α − λᵀQ)_s for the result's b and λ."""
    a = [F(x) for x in alpha]
    Qr = [[F(x) for x in row] for row in Q]
    low = min(sum((ai - qi) * bi for ai, qi, bi in zip(a, q, res.belief)) for q in Qr)
    mu = [sum(lk * q[s] for lk, q in zip(res.lam, Qr)) for s in range(len(a))]
    high = max(ai - ms for ai, ms in zip(a, mu))
    return low, high


# ---------------------------------------------------------------------------------------------
# values derived by hand


def test_three_states_weighted_corners():
    """α = 0 against 3e₁, 2e₂, e₃: δ = −min_b max(3b₁, 2b₂, b₃); equal at 3b₁ = 2b₂ = b₃ = t with
    Σb = 11t/6 = 1, so δ = −6/11, b = (2/11, 3/11, 6/11), and λ = b (λᵀQ = (6/11)·1)."""
    Q = np.array([[3, 0, 0], [0, 2, 0], [0, 0, 1]], dtype=object)
    res = exact_region_lp([0, 0, 0], Q)
    assert res.delta == F(-6, 11)
    assert res.belief == (F(2, 11), F(3, 11), F(6, 11))
    assert res.lam == (F(2, 11), F(3, 11), F(6, 11))


def test_two_states_non_dyadic_and_the_float_as_its_rational():
    """α = (c, c) against e₁, e₂: δ = c − max(b₁, b₂) is largest at b = (½, ½): δ = c − ½. With
    c = 3/5 exactly δ = 1/10; with the float 0.6 it is the float's rational minus ½ (not 1/10)."""
    Q = np.eye(2)
    res = exact_region_lp([F(3, 5), F(3, 5)], Q)
    assert res.delta == F(1, 10) and res.belief == (F(1, 2), F(1, 2)) and res.lam == (F(1, 2), F(1, 2))
    res = exact_region_lp(np.array([0.6, 0.6]), Q)
    assert res.delta == F(5404319552844595, 9007199254740992) - F(1, 2)
    assert res.delta != F(1, 10)


def test_one_state_and_one_vector():
    """S = 1: δ = α − max q. |Q| = 1: δ = max_s (α − q)(s) at the corner of that state."""
    assert exact_region_lp([3.0], [[2.0], [5.0]]).delta == -2
    res = exact_region_lp([1.0, 4.0, 2.0], [[0.5, 1.0, 3.0]])
    assert res.delta == 3 and res.belief == (0, 1, 0) and res.lam == (1,)


# ---------------------------------------------------------------------------------------------
# ties at δ = ε, constructed exactly in dyadic numbers


def _tie(S: int, extra: int, rng, lift: float):
    """Q: the S unit vectors and ``extra`` vectors q ≤ (1/S)·1 (so q·b ≤ 1/S at the uniform b);
    α = (1/S + lift)·1 (S a power of two: every entry is exact in float). δ = lift exactly: b
    uniform gives min_q (α − q)·b = 1/S + lift − 1/S, and λ uniform on the unit vectors gives
    α − λᵀQ = lift·1."""
    E = np.eye(S)
    X = 1.0 / S - rng.integers(0, 64, size=(extra, S)) / 2.0 ** 12
    Q = np.vstack([E, X])[rng.permutation(S + extra)]
    return np.full(S, 1.0 / S + lift), Q


@pytest.mark.parametrize("S", [2, 4, 8])
def test_a_tie_at_epsilon_is_dominated_and_a_hair_above_is_useful(S):
    rng = np.random.default_rng(S)
    alpha, Q = _tie(S, 20, rng, 1e-9)
    eps = float(F(alpha[0]) - F(1, S))                 # δ exactly (a float: Sterbenz), ≈ 1e-9
    useful, res = decide(alpha, Q, eps)
    assert res.delta == F(eps) and not useful
    assert check_verdict(alpha, Q, eps, False, res)
    up = alpha + 2.0 ** -40                             # exact in float
    useful, res = decide(up, Q, eps)
    assert res.delta == F(eps) + F(1, 2 ** 40) and useful
    assert check_verdict(up, Q, eps, True, res)
    # the certificates are strict: neither verifies the other side
    assert not check_verdict(up, Q, eps, False, res)


@settings(max_examples=30, deadline=None)
@given(st.sampled_from([2, 4, 8]), st.integers(0, 30), st.integers(-40, 40), st.integers(0, 2**31 - 1))
def test_dyadic_ties_on_both_sides_of_epsilon(S, extra, k, seed):
    """δ = ε + k·2⁻⁵⁰ exactly: useful iff k > 0, and _decide (float LPs, then the exact method)
    gives the same side."""
    rng = np.random.default_rng(seed)
    alpha, Q = _tie(S, extra, rng, 2.0 ** -30)
    eps = 2.0 ** -30 - k * 2.0 ** -50
    useful, res = decide(alpha, Q, eps)
    assert res.delta == F(2 ** -30) and useful is (k > 0)
    assert check_verdict(alpha, Q, eps, useful, res)
    shift, scale = region_lp._normaliser(np.vstack([alpha[None], Q]))
    lp = region_lp._RegionLP.get(S, shift, scale)
    lp.add_many(Q)
    ans = region_lp._decide(lp, alpha, Q, eps)
    assert ans is not None and ans[0] is (k > 0)


# ---------------------------------------------------------------------------------------------
# differential against HiGHS


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 8), st.integers(1, 40), st.integers(0, 2**31 - 1))
def test_delta_agrees_with_highs_and_the_start_does_not_change_it(S, n, seed):
    """Well-conditioned random LPs (entries ~N(0, 1), α pushed to δ ≈ 1e-9 by subtracting
    HiGHS's δ − 1e-9): exact δ within 1e-9 of HiGHS's; the same exact δ from HiGHS's belief as a
    start and from the closed-form basis (two pivot paths); b and λ bracket δ exactly."""
    rng = np.random.default_rng(seed)
    Q = rng.normal(size=(n, S))
    alpha = rng.normal(size=S)
    d0, _ = _highs(alpha, Q)
    alpha = alpha - (d0 - 1e-9)                        # δ ≈ 1e-9 (rounding aside)
    d_highs, b_highs = _highs(alpha, Q)
    cold = exact_region_lp(alpha, Q)
    warm = exact_region_lp(alpha, Q, start=b_highs)
    assert warm.delta == cold.delta
    assert abs(float(cold.delta) - d_highs) <= 1e-9
    assert abs(float(cold.delta) - 1e-9) <= 1e-9
    for res in (cold, warm):
        low, high = _exact_delta_bracket(alpha, Q, res)
        assert low == res.delta == high
        assert all(x >= 0 for x in res.belief) and sum(res.belief) == 1
        assert all(x >= 0 for x in res.lam) and sum(res.lam) == 1


def test_a_float_optimum_as_start_needs_no_pivot():
    """From HiGHS's optimal belief the guessed basis is optimal as it stands (the design: factor
    the float basis exactly, pivot only to repair it)."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        Q, alpha = rng.normal(size=(30, 6)), rng.normal(size=6)
        _, b = _highs(alpha, Q)
        res = exact_region_lp(alpha, Q, start=b)
        assert res.start == "given" and res.pivots == 0


@pytest.mark.parametrize("start", ["dirichlet", "corner", "lam-only", "garbage"])
def test_a_wrong_start_costs_pivots_not_the_answer(start):
    rng = np.random.default_rng(3)
    Q, alpha = rng.normal(size=(25, 5)), rng.normal(size=5)
    ref = exact_region_lp(alpha, Q).delta
    s = {"dirichlet": rng.dirichlet(np.ones(5)), "corner": np.eye(5)[2],
         "lam-only": (None, rng.dirichlet(np.ones(25))), "garbage": np.array([np.nan, 1, 2, 3, 4])}[start]
    assert exact_region_lp(alpha, Q, start=s).delta == ref


# ---------------------------------------------------------------------------------------------
# degenerate LPs


@pytest.mark.parametrize("start", [None, "uniform", "corner"])
def test_many_constraints_through_one_vertex(start):
    """q_k = 1 + z_k, z_k ∈ ±Z with Σ_s z_k(s) = 0 (dyadic), α = 1: at the uniform b every one
    of the 2·60 constraints is tight ((α − q_k)·b = 0), and for every b some ±z_k has −z_k·b ≤ 0,
    so δ = 0 — a highly degenerate optimum (Bland's rule on the degenerate pivots terminates)."""
    rng = np.random.default_rng(11)
    S = 6
    Z = rng.integers(-8, 9, size=(60, S)).astype(float)
    Z -= Z.mean(axis=1, keepdims=True)                 # zero sums, entries in (1/6)ℤ ...
    Z = np.round(Z * 64) / 64                          # ... made dyadic ...
    Z[:, -1] = -Z[:, :-1].sum(axis=1)                  # ... with exactly zero sums
    Q = 1.0 + np.vstack([Z, -Z])
    s = {None: None, "uniform": np.full(S, 1 / S), "corner": np.eye(S)[0]}[start]
    res = exact_region_lp(np.ones(S), Q, start=s)
    assert res.delta == 0
    low, high = _exact_delta_bracket(np.ones(S), Q, res)
    assert low == 0 == high


def test_duplicated_vectors_and_alpha_in_q():
    """α ∈ Q (δ ≤ 0: λ = e_α gives α − λᵀQ = 0; δ = 0 for a vector of Q's upper envelope, e.g.
    the best at a corner) and every vector repeated: degenerate in λ too."""
    rng = np.random.default_rng(5)
    Q = rng.normal(size=(10, 4))
    Qd = np.vstack([Q, Q, Q])
    top = set(Q.argmax(axis=0).tolist())
    for k in range(10):
        res = exact_region_lp(Q[k], Qd)
        assert res.delta <= 0 and (res.delta == 0 or k not in top)
        useful, res = decide(Q[k], Qd, 0.0)
        assert not useful and check_verdict(Q[k], Qd, 0.0, False, res)


# ---------------------------------------------------------------------------------------------
# input


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nan_and_inf_are_refused_by_position(bad):
    Q = np.eye(3)
    a = np.zeros(3)
    a[1] = bad
    with pytest.raises(ValueError, match=r"alpha.*finite.*\[0, 1\]"):
        exact_region_lp(a, Q)
    Q2 = Q.copy()
    Q2[2, 0] = bad
    with pytest.raises(ValueError, match=r"Q.*finite.*\[2, 0\]"):
        exact_region_lp(np.zeros(3), Q2)
    with pytest.raises(ValueError, match="epsilon"):
        decide(np.zeros(3), Q, bad)


def test_shapes_are_checked():
    with pytest.raises(ValueError, match="Q: expected at least one vector"):
        exact_region_lp([1.0, 2.0], np.zeros((0, 2)))
    with pytest.raises(ValueError, match="rows of 2 entries"):
        exact_region_lp([1.0, 2.0], np.zeros((3, 3)))
    with pytest.raises(ValueError, match="1-D"):
        exact_region_lp([[1.0, 2.0]], np.zeros((3, 2)))
    with pytest.raises(TypeError, match="expected a number"):
        decide([1.0], [[1.0]], True)


# ---------------------------------------------------------------------------------------------
# the ε-ties float64 leaves open on shuttle.95 (exact VI to H = 18 and 20)


def _fixture():
    data = np.load(FIXTURE)
    return [(data[f"alpha_{i}"], data[f"Q_{i}"], float(data[f"epsilon_{i}"])) for i in range(int(data["count"]))]


def _fresh_lp(alpha, Q):
    """A new HiGHS model (no warm start carried over from other tests)."""
    region_lp._LP_CACHE.__dict__.pop("by_size", None)
    shift, scale = region_lp._normaliser(np.vstack([alpha[None], Q]))
    lp = region_lp._RegionLP.get(Q.shape[1], shift, scale)
    lp.add_many(Q)
    return lp


def test_the_shuttle_ties_are_decided_with_exact_certificates():
    """Each LP that exact VI on shuttle.95 could not decide in float64 (α, ε and Q cut to the exact
    λ's support plus the 16 vectors of least slack: δ is unchanged by the cut) is decided, with
    δ within 1.6e-9 of ε and the verdict checked by its certificate; HiGHS's δ (scipy, default
    tolerances 1e-7) is within 1e-7 of it, not within 1e-9: float64 cannot place these ties."""
    ties = _fixture()
    assert len(ties) >= 4
    sides = set()
    for alpha, Q, eps in ties:
        useful, res = decide(alpha, Q, eps)
        assert check_verdict(alpha, Q, eps, useful, res)
        assert abs(res.delta - F(eps)) < 1.6e-9
        assert abs(_highs(alpha, Q)[0] - float(res.delta)) < 1e-7
        sides.add(useful)
        ans = region_lp._decide(_fresh_lp(alpha, Q), alpha, Q, eps)
        assert ans is not None and ans[0] is useful
    assert sides == {True, False}                      # ties on both sides of ε


def test_the_hook_decides_what_the_float_lps_leave_open(monkeypatch):
    """Without the exact step _decide gives up (None, one lp.failures) on some shuttle ties; with
    it, the same LPs are decided, counted in lp.exact, and a dominance comes back without μ."""
    ties = _fixture()
    open_ = []
    shipped = region_lp._exact_verdict
    monkeypatch.setattr(region_lp, "_exact_verdict", lambda *a: None)
    for alpha, Q, eps in ties:
        lp = _fresh_lp(alpha, Q)
        if region_lp._decide(lp, alpha, Q, eps) is None:
            assert lp.failures == 1
            open_.append((alpha, Q, eps))
    assert open_                                       # the premise: float64 leaves ties open
    monkeypatch.setattr(region_lp, "_exact_verdict", shipped)
    for alpha, Q, eps in open_:
        lp = _fresh_lp(alpha, Q)
        useful, b, value, mu = region_lp._decide(lp, alpha, Q, eps)
        assert lp.failures == 0 and lp.exact == 1
        assert useful is decide(alpha, Q, eps)[0]
        assert mu is None
        assert (value > eps) is useful
        stats: dict = {}
        (wb, margin), = region_lp.find_witnesses([(alpha, Q)], eps, stats)
        assert stats["lp_failures"] == 0 and stats["lp_exact"] == 1 and stats["lp_exact_s"] > 0
        assert (wb is not None) is useful


def test_the_last_fallbacks_tie_from_test_prune_is_dominated_exactly():
    """The 8-vector tie of test_prune (scipy's certificate bounds δ by 8.5e-10): exactly, δ < ε
    and the certificate λ verifies it."""
    from tests.solvers.test_prune import _TIE_ALPHA, _TIE_Q

    alpha, Q = np.array(_TIE_ALPHA), np.array(_TIE_Q)
    useful, res = decide(alpha, Q, 1e-9)
    assert not useful and check_verdict(alpha, Q, 1e-9, False, res)
    assert 5e-10 < res.delta < F(1e-9)


def test_the_result_is_verified_before_it_is_returned(monkeypatch):
    """A broken pivot (the entering column with its sign flipped) cannot return a wrong δ: the
    integer update or the final check raises ExactLPError."""
    from solvers import exact_lp

    rng = np.random.default_rng(2)
    Q, alpha = rng.normal(size=(20, 4)), rng.normal(size=4)
    orig = exact_lp._Simplex.column

    def flipped(self, j):
        c = orig(self, j)
        return -c if j >= 0 else c

    monkeypatch.setattr(exact_lp._Simplex, "column", flipped)
    with pytest.raises(ExactLPError):
        exact_region_lp(alpha, Q)


@pytest.mark.slow
def test_exact_vi_on_shuttle_to_18_has_no_lp_failure(peer_models_dir):
    """Exact VI on shuttle.95 to H = 18 (where float64 left 4 ties open): no lp_failures, the
    ties decided exactly (~2 min)."""
    import warnings

    from apverify.io import load_model
    from solvers.exact_vi import ExactVISolver

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = load_model(peer_models_dir / "shuttle.95.POMDP")
    failures = exact = 0
    for t, pol, stats in ExactVISolver(18, terminal="zero").iterate(model):
        failures += stats.get("lp_failures", 0)
        exact += stats.get("lp_exact", 0)
    assert failures == 0 and exact >= 1


@pytest.mark.parametrize("name,H", [("4x3.95.POMDP", 4), ("shuttle.95.POMDP", 5)])
def test_exact_vi_with_every_lp_decided_exactly_gives_the_same_sets(name, H, peer_models_dir, monkeypatch):
    """Differential, end to end: exact VI with HiGHS's and scipy's answers thrown away (one LP at
    a time, every region LP then decided by exact_lp alone) keeps the same vectors as with the
    float LPs, at every epoch."""
    import warnings

    from apverify.io import load_model
    from solvers.exact_vi import ExactVISolver

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = load_model(peer_models_dir / name)
    ref = [(pol.vectors, stats.get("lp_exact", 0)) for _, pol, stats in ExactVISolver(H, terminal="zero").iterate(model)]
    monkeypatch.setattr(lark, "BATCH", 1)
    monkeypatch.setattr(region_lp._RegionLP, "solve", lambda self, alpha: None)
    monkeypatch.setattr(region_lp._RegionLP, "_fallback", lambda self, a: None)
    exact = 0
    for (V, _), (t, pol, stats) in zip(ref, ExactVISolver(H, terminal="zero").iterate(model)):
        assert stats.get("lp_failures", 0) == 0
        exact += stats.get("lp_exact", 0)
        assert pol.vectors.shape == V.shape, t
        assert np.array_equal(np.unique(pol.vectors, axis=0), np.unique(V, axis=0)), t
    assert exact > 0 and all(e == 0 for _, e in ref)
