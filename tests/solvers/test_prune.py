"""Tests of solvers.prune: the witness LP against brute force, ε as pomdp-solve states it
(absolute, δ ≤ ε pruned), the two-state envelope against the LP, dominance certificates, and
the fallback when HiGHS fails."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solvers.prune import cross_sum as rr
from solvers.prune import lark, region_lp, simplex
from solvers.exact_vi import cross_sum
from solvers.prune import dominated_by_lp, find_witness, prune


def _delta_on_grid(alpha, others, n=20001):
    """δ(α, Q) for two states by brute force on a fine grid (a lower bound, tight to O(1/n))."""
    x = np.linspace(0, 1, n)
    B = np.stack([1 - x, x], axis=1)
    return float((B @ alpha - (B @ others.T).max(axis=1)).max())


def test_epsilon_is_absolute_and_strict():
    """(0, 0) against (1, −1), (−1, 1) has δ = 0; lifted by d it has δ = d: pruned iff d ≤ ε."""
    Q = np.array([[1.0, -1.0], [-1.0, 1.0]])
    for d, kept in [(0.0, False), (5e-10, False), (2e-9, True), (1e-3, True)]:
        V = np.vstack([Q, [d, d]])
        assert (2 in prune(V, epsilon=1e-9).tolist()) is kept, d
    # three states, LP path: the centre vector lifted by d over the three corner vectors
    Q3 = 3 * np.eye(3) - 1.0
    for d, kept in [(0.0, False), (5e-10, False), (2e-9, True)]:
        V = np.vstack([Q3, np.full(3, d)])
        assert (3 in prune(V, epsilon=1e-9).tolist()) is kept, d


def test_two_state_margin_at_a_corner():
    """Lines in x = b(s_1): A = −1 − x, B = d, C = x. A and C meet at x = −1/2, outside the
    simplex, so B's margin is at the corner x = 0, against C: δ_B = d (A is 1 below there). B is
    kept iff d > ε (a margin taken against A alone would be 1 + d)."""
    for d, kept in [(5e-10, False), (2e-9, True), (0.1, True)]:
        V = np.array([[-1.0, -2.0], [d, d], [0.0, 1.0]])
        assert (1 in prune(V, epsilon=1e-9).tolist()) is kept, d
        assert (1 in prune(V, epsilon=1e-9, final_check=True).tolist()) is kept, d


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 25), st.integers(0, 2**31 - 1))
def test_two_state_envelope_agrees_with_brute_force(n, seed):
    rng = np.random.default_rng(seed)
    V = np.round(rng.normal(size=(n + 1, 2)), 3)
    keep = prune(V, epsilon=1e-9)
    for i in range(len(V)):
        others = np.delete(V, i, axis=0)
        if i in keep.tolist():
            assert len(keep) == 1 or _delta_on_grid(V[i], V[np.setdiff1d(keep, [i])]) > 0
        else:
            # a dropped line never rises above the kept envelope
            assert _delta_on_grid(V[i], V[keep]) <= 1e-9
        b, margin = find_witness(V[i], others, -np.inf)
        assert margin == pytest.approx(_delta_on_grid(V[i], others), abs=1e-3)


@settings(max_examples=25, deadline=None)
@given(st.integers(3, 5), st.integers(2, 40), st.integers(0, 2**31 - 1))
def test_lp_margin_is_attained_and_not_beaten_by_sampling(S, n, seed):
    """The LP's δ is the margin at its own belief, and no sampled belief beats it."""
    rng = np.random.default_rng(seed)
    V = rng.normal(size=(n, S))
    B = rng.dirichlet(np.ones(S), size=3000)
    for i in range(min(n, 6)):
        others = np.delete(V, i, axis=0)
        b, margin = find_witness(V[i], others, -np.inf)
        assert b is not None and abs(b.sum() - 1) < 1e-9 and (b >= 0).all()
        assert margin == pytest.approx(float((V[i] - others).dot(b).min()), abs=1e-12)
        assert (B @ V[i] - (B @ others.T).max(axis=1)).max() <= margin + 1e-7


@pytest.mark.parametrize("batch", [1, lark.BATCH], ids=["highs", "batched"])
def test_certificate_discards_only_dominated_candidates(monkeypatch, batch):
    """Lark's filter with certificates keeps exactly what it keeps without them (negative
    control: with a certificate loosened by 0.1 it drops a useful vector), on both LP paths
    (one HiGHS LP at a time, and the batched simplex). V: tangents of the strictly convex ‖b‖²
    (all useful) and the same tangents lowered by 0.05 (all dominated)."""
    monkeypatch.setattr(lark, "POINTS_PER_VECTOR", 0)           # every candidate goes to an LP
    monkeypatch.setattr(lark, "BATCH", batch)
    rng = np.random.default_rng(3)
    C = rng.dirichlet(np.ones(4), size=40)
    T = 2 * C - (C ** 2).sum(axis=1, keepdims=True)
    V = np.vstack([T - 0.05, T])[rng.permutation(80)]
    with_cert = prune(V).tolist()
    orig, orig_batch = region_lp._RegionLP._answer, lark._batch_lp

    def no_cert(self, b, lam, w):
        out = orig(self, b, lam, w)
        return None if out is None else (out[0], out[1], None)

    def batch_shifted(d):
        def run(Q, A, mask=None, max_iter=None):
            done, b, w, mu, support = orig_batch(Q, A, mask, max_iter)
            return done, b, w, mu + d, support
        return run

    monkeypatch.setattr(region_lp._RegionLP, "_answer", no_cert)
    monkeypatch.setattr(lark, "_batch_lp", batch_shifted(-np.inf))  # no batched certificate holds
    without = prune(V).tolist()

    def loose(self, b, lam, w):
        out = orig(self, b, lam, w)
        return None if out is None or out[2] is None else (out[0], out[1], out[2] + 0.1)
    monkeypatch.setattr(region_lp._RegionLP, "_answer", loose)
    monkeypatch.setattr(lark, "_batch_lp", batch_shifted(0.1))
    broken = prune(V).tolist()
    assert with_cert == without and len(with_cert) == 40
    assert broken != with_cert


def test_a_failing_lp_falls_back_and_never_raises(monkeypatch):
    """HiGHS reporting a non-optimal status (as Status 15 on aloha's scaled rewards) is retried,
    then solved by scipy's interior point; the pruned set is the same."""
    rng = np.random.default_rng(5)
    V = rng.normal(size=(60, 5))
    expected = prune(V).tolist()

    class Status:
        kOptimal = object()
        kUnknown = object()

    import highspy   # imported by region_lp where a prune needs it, not at import

    real = highspy.HighsModelStatus
    monkeypatch.setattr(highspy, "HighsModelStatus", Status)   # every run looks failed
    st: dict = {}
    assert prune(V, stats=st).tolist() == expected
    monkeypatch.setattr(highspy, "HighsModelStatus", real)
    assert st["lps"] > 0


def test_kept_set_is_minimal_and_complete():
    rng = np.random.default_rng(7)
    V = np.round(rng.normal(size=(80, 4)), 2)
    keep = prune(V, final_check=True)
    assert dominated_by_lp(V[keep], 1e-9) == []
    for i in set(range(len(V))) - set(keep.tolist()):
        assert find_witness(V[i], V[keep])[0] is None


def test_batched_answers_that_do_not_certify_go_to_highs(monkeypatch):
    """A batched simplex that reports nothing done (or a witness that does not beat Q) sends each
    candidate to HiGHS: the pruned set is the same and every batched LP is counted as a
    fallback (negative control: a batch whose witnesses are taken on trust without the re-check
    would keep the lowered, dominated copies)."""
    rng = np.random.default_rng(11)
    C = rng.dirichlet(np.ones(4), size=30)
    T = 2 * C - (C ** 2).sum(axis=1, keepdims=True)
    V = np.vstack([T, T - 0.05])[rng.permutation(60)]
    monkeypatch.setattr(lark, "POINTS_PER_VECTOR", 0)
    expected = prune(V).tolist()
    assert len(expected) == 30
    orig = lark._batch_lp

    def undone(Q, A, mask=None, max_iter=None):
        done, b, w, mu, support = orig(Q, A, mask, max_iter)
        return np.zeros_like(done), b, w, mu, support

    def wrong_witness(Q, A, mask=None, max_iter=None):       # a corner: no margin there
        done, b, w, mu, support = orig(Q, A, mask, max_iter)
        b = np.zeros_like(b)
        b[:, 0] = 1.0
        return done, b, w, mu - 1.0, support                 # and no certificate either

    for fake in (undone, wrong_witness):
        monkeypatch.setattr(lark, "_batch_lp", fake)
        st: dict = {}
        assert prune(V, stats=st).tolist() == expected
        assert st["lp_fallbacks"] > 0


# An ε-tie from shuttle.95 at H = 18 (8 of the 2534 vectors it was compared with, nearest at its
# belief): δ(α, Q) = 8.54e-10 < ε = 1e-9, so α is dominated within ε. HiGHS's warm and cold
# answers and scipy's interior point at its default tolerances (1e-7) certified neither side.
_TIE_ALPHA = [16.82772115014462, 14.758756476073351, 17.588951749744115, 21.77860359942656, 16.82772115014462,
              19.23366808524044, 24.05945297414717, 16.82772115014462]
_TIE_Q = [
    [16.82772115014462, 14.758756476073351, 17.5889518170569, 21.77860359942656, 16.82772115014462, 19.23366807847026, 24.05945297414717, 16.82772115014462],
    [16.82772115014462, 14.75947448869516, 17.58958921962717, 21.77860359942656, 16.82772115014462, 19.23315536503004, 24.05887615286629, 16.82772115014462],
    [16.82772115014462, 14.758756299391285, 17.588950829184668, 21.77860359942656, 16.82772115014462, 19.233668219474154, 24.059453114137135, 16.82772115014462],
    [16.82772115014462, 14.75947448869516, 17.58958998313589, 21.77860359942656, 16.82772115014462, 19.233155355231847, 24.05887615286629, 16.82772115014462],
    [16.82772115014462, 14.758756299391285, 17.58895159269339, 21.77860359942656, 16.82772115014462, 19.23366820967596, 24.059453114137135, 16.82772115014462],
    [16.82772115014462, 14.758756476073351, 17.80097949034994, 16.854597614333574, 16.82772115014462, 19.23366808524044, 24.05945297414717, 16.82772115014462],
    [15.2526910677126, 14.758756476073351, 17.588950986235396, 21.77860359942656, 15.2526910677126, 21.333511638081113, 24.05945297414717, 15.2526910677126],
    [15.2526910677126, 14.758756476073351, 17.588951749744115, 21.77860359942656, 15.2526910677126, 21.333511628282917, 24.05945297414717, 15.2526910677126]]


def test_the_last_fallback_certifies_an_epsilon_tie_that_default_tolerances_leave_open():
    """scipy's interior point at feasibility tolerances 1e-10 returns a certificate μ ∈ conv(Q)
    with α ≤ μ + δ, δ ≤ ε: the vector is decided (dominated within ε), not kept as a failure."""
    from solvers.prune.region_lp import CERT_SLACK, _RegionLP

    alpha, Q, eps = np.array(_TIE_ALPHA), np.array(_TIE_Q), 1e-9
    shift, scale = 19.209566665215387, 6.958664395154879
    lp = _RegionLP.get(8, shift, scale)
    lp.add_many(Q)
    b, w, mu = lp._fallback((alpha - shift) / scale)
    assert mu is not None
    bound = float((alpha - mu).max())
    margin = float((alpha - Q).dot(b).min())
    assert bound <= eps + CERT_SLACK * scale            # certified: dominated within ε
    assert margin <= bound                               # the two sides bracket δ
    assert 5e-10 < bound < 1e-9 and margin > 5e-10       # δ ≈ 8.5e-10: a tie just under ε


# --------------------------------------------------------------------------------------------
# restricted-region pruning of a cross-sum against the definition


def _delta_by_scipy(x, others):
    """δ(x, others) = max_{b ∈ Δ} min_o b·(x − o), by scipy's HiGHS on the primal (b, t):
    independent of solvers.prune's LP code."""
    from scipy.optimize import linprog
    S = len(x)
    D = x[None, :] - others                          # t ≤ b·d for every row d
    res = linprog(np.r_[np.zeros(S), -1.0], A_ub=np.hstack([-D, np.ones((len(D), 1))]),
                  b_ub=np.zeros(len(D)), A_eq=np.r_[np.ones(S), 0.0][None], b_eq=[1.0],
                  bounds=[(0, None)] * S + [(None, None)], method="highs")
    assert res.status == 0
    return -res.fun


def _clean(V, eps):
    return V[prune(V, eps, final_check=True)]


@settings(max_examples=40, deadline=None)
@given(st.integers(3, 5), st.integers(1, 7), st.integers(1, 7), st.integers(0, 2**31 - 1), st.sampled_from([24, 1]))
def test_restricted_region_cross_sum_prune_is_the_definition(S, na, nb, seed, working):
    """prune_cross_sum(A, B) keeps exactly the pairs x of X = A ⊕ B with δ(x, X ∖ {x}) > ε, δ by
    an independent LP over all of X; every dropped pair is within ε of the kept set. (Random
    vectors: no pair's δ is within 1e-7 of ε, or the example is skipped as a tie.) With
    WORKING_COLUMNS = 1 the LPs start from a working set of one column of L per row and generate
    the rest (mutation caught: columns added without their mask, so an LP may use α_ℓ itself)."""
    old_w = simplex.WORKING_COLUMNS
    simplex.WORKING_COLUMNS = working
    try:
        _check_cross_sum_definition(S, na, nb, seed)
    finally:
        simplex.WORKING_COLUMNS = old_w


def _check_cross_sum_definition(S, na, nb, seed):
    from hypothesis import assume
    rng = np.random.default_rng(seed)
    eps = 1e-9
    A = _clean(np.round(rng.normal(size=(na, S)), 3), eps)
    B = _clean(np.round(rng.normal(size=(nb, S)), 3), eps)
    X = cross_sum(A, B)
    st_: dict = {}
    keep = set(rr.prune_cross_sum(A, B, eps, stats=st_).tolist())
    K = X[sorted(keep)]
    for i in range(len(X)):
        d = np.inf if len(X) == 1 else _delta_by_scipy(X[i], np.delete(X, i, axis=0))
        assume(not 0 < d < 1e-7)
        assert (i in keep) == (d > eps), (i, d)
        if i not in keep:
            assert _delta_by_scipy(X[i], K) <= eps + 1e-12
    # the restricted LPs decided every pair (none left to Lark's rule against the kept set)
    assert st_.get("rr_ties", 0) == 0 and st_.get("lp_fallbacks", 0) == 0


def test_restricted_region_cross_sum_on_ties_and_duplicates():
    """Degenerate inputs: duplicate rows fall back to Lark's filter on the cross-sum; a B whose
    vectors differ by a constant-free direction (many pairs with equal sums) and ε-ties: the kept
    set covers X within ε and contains every pair with δ > ε."""
    eps = 1e-6
    A = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [0.4, 0.4, 0.4]])
    B = A + 5e-7 * np.array([1.0, -1.0, 0.5])        # sums α_i + β_j ≈ α_j + β_i: near-duplicates
    for a, b in ((A, B), (A, A), (np.vstack([A, A[:1]]), B)):
        X = cross_sum(a, b)
        keep = rr.prune_cross_sum(a, b, eps)
        K = X[keep]
        for i in range(len(X)):
            others = np.delete(X, i, axis=0)
            if _delta_by_scipy(X[i], others) > eps:
                assert i in keep.tolist()
            assert _delta_by_scipy(X[i], K) <= eps + 1e-12 or i in keep.tolist()


def test_restricted_region_cross_sum_seeds_and_witnesses():
    """Pairs best at a given belief need no LP; every returned witness is a belief where its pair
    beats all other pairs of A ⊕ B by more than ε (for the pairs kept without a tie)."""
    rng = np.random.default_rng(2)
    eps = 1e-9
    A = _clean(rng.normal(size=(12, 4)), eps)
    B = _clean(rng.normal(size=(6, 4)), eps)
    X = cross_sum(A, B)
    pts = rng.dirichlet(np.ones(4), size=200)
    st0, st1, wit = {}, {}, []
    k0 = rr.prune_cross_sum(A, B, eps, stats=st0)
    k1 = rr.prune_cross_sum(A, B, eps, stats=st1, witnesses=wit, points=pts)
    assert k0.tolist() == k1.tolist()
    assert st1["rr_seeded"] > st0["rr_seeded"] and st1["lps"] < st0["lps"]
    assert len(wit) == len(k1)
    for i, b in zip(k1, wit):
        assert abs(b.sum() - 1) < 1e-9 and (b >= 0).all()
        assert float(((X[i] - np.delete(X, i, axis=0)) @ b).min()) > eps


# --------------------------------------------------------------------------------------------
# the batched simplex itself: shared columns, a shifted block, masks and given starts


def _region_value_by_scipy(a, cols):
    """min w s.t. Σ λ_j c_j + w ≥ a, λ ∈ Δ (the value δ of the region LP) by scipy's HiGHS on the
    explicit columns (independent of solvers.prune)."""
    from scipy.optimize import linprog
    n, S = cols.shape
    res = linprog(np.r_[np.zeros(n), 1.0], A_ub=-np.hstack([cols.T, np.ones((S, 1))]), b_ub=-a,
                  A_eq=np.r_[np.ones(n), 0.0][None], b_eq=[1.0], bounds=[(0, None)] * n + [(None, None)],
                  method="highs")
    assert res.status == 0
    return res.fun


@settings(max_examples=30, deadline=None)
@given(st.integers(3, 6), st.integers(1, 12), st.integers(0, 9), st.integers(1, 9), st.booleans(),
       st.booleans(), st.integers(0, 2**31 - 1))
def test_batch_lp_with_a_block_and_a_mask_is_the_lp_on_the_explicit_columns(S, n, nM, k, given_start, given_near,
                                                                            seed):
    """Every LP of a batch — shared columns Q, a block M + C_t of its own, a mask, the start
    given or computed, a working set of shared columns given (the others generated) — reaches
    the value of the same LP written out column by column and solved
    by scipy; its belief b ∈ Δ attains that value (min over its columns of b·(a − c) = w), and its
    certificate μ is the λ-mix of its own allowed columns with a ≤ μ + w. (Mutations caught: the
    block's prices without y·C_t or without the simplex row's dual; the start taken from a masked
    column.)"""
    rng = np.random.default_rng(seed)
    Q = rng.normal(size=(n, S))
    M = rng.normal(size=(nM, S))
    A = rng.normal(size=(k, S))
    C = 0.3 * rng.normal(size=(k, S))
    mask = rng.random((k, n + nM)) < 0.8
    mask[np.arange(k), rng.integers(0, n + nM, size=k)] = True     # at least one column each
    start = None
    if given_start:
        start = np.array([rng.choice(np.flatnonzero(row)) for row in mask])
    block = (M, C) if nM else None
    near = rng.choice(n, size=min(n, 2), replace=False) if given_near else None
    done, b, w, mu, support, lam = simplex._batch_lp(Q, A, mask if nM or n > 1 else None, weights=True,
                                                block=block, start=start, near=near)
    if not (nM or n > 1):
        mask = np.ones((k, n), bool)
    for t in range(k):
        cols = np.vstack([Q, M + C[t]])[mask[t]]
        assert done[t]
        ref = _region_value_by_scipy(A[t], cols)
        assert w[t] == pytest.approx(ref, abs=1e-8)
        bt = b[t]
        assert (bt >= -1e-9).all() and abs(bt.sum() - 1) < 1e-9
        assert float(((A[t] - cols) @ bt).min()) == pytest.approx(ref, abs=1e-8)
        sup = support[t][support[t] >= 0]
        assert mask[t][sup].all()
        full = np.vstack([Q, M + C[t]])
        assert np.allclose(mu[t], lam[t][support[t] >= 0] @ full[sup] / lam[t].sum())
        assert (A[t] - mu[t]).max() <= w[t] + 1e-9


def test_nearest_other_is_the_brute_force_minimum():
    """_nearest_other (the starts of prune_cross_sum's LPs, for all pairs at once, in chunks)
    equals min over k ≠ i of max_s (V_i − V_k)(s) by brute force, with k ≠ i (mutation caught:
    the diagonal left in, every row would start from itself at 0)."""
    rng = np.random.default_rng(4)
    V = rng.normal(size=(37, 5))
    val, arg = rr._nearest_other(V)
    G = (V[:, None, :] - V[None, :, :]).max(axis=2)
    np.fill_diagonal(G, np.inf)
    assert np.array_equal(val, G.min(axis=1)) and (arg != np.arange(37)).all()
    assert np.array_equal(G[np.arange(37), arg], val)
    assert rr._nearest_other(V[:1])[0][0] == np.inf


@pytest.mark.parametrize("seed", [0, 1])
def test_lark_order_and_batch_size_do_not_change_the_set(monkeypatch, seed):
    """Without ε-ties (random vectors) Lark's filter keeps the same set whatever the order of its
    candidates ("stride" or "index") and the batch size (1: HiGHS one LP at a time), and that set
    is the definition {δ(v, V ∖ v) > ε}. (Mutation caught: a stride order that leaves out the last
    offset, so some candidates are never tested.)"""
    rng = np.random.default_rng(seed)
    C = rng.dirichlet(np.ones(5), size=90)
    V = np.vstack([2 * C - (C ** 2).sum(axis=1, keepdims=True), rng.normal(size=(90, 5)) * 0.05])
    V = V[rng.permutation(len(V))]
    monkeypatch.setattr(lark, "POINTS_PER_VECTOR", 0)
    sets = []
    for order, batch in (("stride", lark.BATCH), ("index", lark.BATCH), ("stride", 16), ("index", 1)):
        monkeypatch.setattr(lark, "ORDER", order)
        monkeypatch.setattr(lark, "BATCH", batch)
        sets.append(prune(V).tolist())
    assert all(s == sets[0] for s in sets)
    keep = set(sets[0])
    for i in range(len(V)):
        d = _delta_by_scipy(V[i], np.delete(V, i, axis=0))
        assert (i in keep) == (d > 1e-9), (i, d)


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 5), st.integers(1, 30), st.integers(1, 40), st.integers(0, 2**31 - 1))
def test_best_at_points_is_best_one_point_at_a_time(S, n, k, seed):
    """_best_at_points (the seeding of Lark's filter, all points at once) picks at every point the
    vector _best picks there alone — ties within TIE_EPSILON to the lexicographic maximum — and
    its margin is best minus second-best value (mutation caught: the second-best taken with the
    best left in, every margin 0). Vectors on a coarse grid, with repeats, so that ties occur."""
    rng = np.random.default_rng(seed)
    V = rng.integers(-2, 3, size=(n, S)).astype(float)
    P = rng.dirichlet(np.ones(S), size=k)
    P[: k // 3] = np.eye(S)[rng.integers(0, S, size=k // 3)]      # corners: ties are common there
    arg, gap = lark._best_at_points(V, P, margins=True)
    cand = np.arange(n)
    for t in range(k):
        vals = V @ P[t]
        assert arg[t] == lark._best(vals, V, cand)
        srt = np.sort(vals)
        assert gap[t] == (np.inf if n == 1 else pytest.approx(srt[-1] - srt[-2], abs=1e-12))
