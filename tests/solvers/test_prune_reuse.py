"""The cross-sum's certificate reuse tested a batch at a time (``cross_sum.RR_REUSE = "batch"``)
against one certificate at a time ("each", session 9's path) and against the plain LP prune
(Lark's filter with the final check on the whole cross-sum), on random vector sets large enough
that the LPs run in several batches and most pairs are dropped by a reused certificate. A
negative control loosens the reuse's inequality (an unsound restriction) and must be caught."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solvers.exact_vi import cross_sum
from solvers.prune import cross_sum as rr
from solvers.prune import prune


def _sets(S, na, nb, seed, eps):
    """Two pruned sets shaped like a backup's: tangents of two strictly convex functions of the
    belief (Σ_s w_s b_s² and Σ_s b_s log b_s) at random beliefs, rounded to 1e-6 (every tangent
    useful, so A ⊕ B has na·nb pairs of which most are dominated)."""
    rng = np.random.default_rng(seed)
    w = rng.uniform(0.5, 2.0, S)
    P = rng.dirichlet(np.ones(S), size=na)
    A = 2 * w * P - (w * P * P).sum(axis=1, keepdims=True)          # tangent of Σ w b² at p
    Pb = rng.dirichlet(np.ones(S), size=nb)
    B = np.log(Pb) + 1 - 1.0                                         # tangent of Σ b log b at p
    A, B = np.round(A, 6), np.round(B, 6)
    return A[prune(A, eps, final_check=True)], B[prune(B, eps, final_check=True)]


def _run(A, B, eps, mode, monkeypatch):
    monkeypatch.setattr(rr, "RR_REUSE", mode)
    st_: dict = {}
    keep = rr.prune_cross_sum(A, B, eps, stats=st_)
    return keep, st_


@settings(max_examples=12, deadline=None)
@given(st.integers(4, 6), st.integers(0, 2**31 - 1))
def test_batched_reuse_drops_the_same_pairs_as_one_at_a_time_and_as_the_plain_prune(S, seed):
    eps = 1e-9
    A, B = _sets(S, 200, 25, seed, eps)
    with pytest.MonkeyPatch.context() as mp:
        k_batch, st_b = _run(A, B, eps, "batch", mp)
        k_each, st_e = _run(A, B, eps, "each", mp)
    assert k_batch.tolist() == k_each.tolist()
    assert st_b["lps"] == st_e["lps"]                # the same pairs went to LPs
    assert st_b["certificate_skips"] > 0
    X = cross_sum(A, B)
    plain = prune(X, eps, final_check=True)
    assert k_batch.tolist() == plain.tolist()


def test_an_unsound_reuse_is_caught(monkeypatch):
    """Negative control: a reuse whose column and row inequalities are loosened by 5 % of the
    set's range drops pairs that are useful; the comparison with the plain prune fails."""
    eps = 1e-9
    A, B = _sets(5, 200, 25, 3, eps)
    X = cross_sum(A, B)
    plain = prune(X, eps, final_check=True).tolist()
    sound = rr._RegionPairs._certificate
    slack = 0.05 * float(X.max() - X.min())

    def loose(self, ell, m, c, lam):
        e, m_, tw, rc, rr_, cL, ql = sound(self, ell, m, c, lam)
        return e, m_, tw, rc + slack, rr_ + slack, cL, ql

    monkeypatch.setattr(rr, "RR_REUSE", "batch")
    assert rr.prune_cross_sum(A, B, eps).tolist() == plain
    monkeypatch.setattr(rr._RegionPairs, "_certificate", loose)
    bad = rr.prune_cross_sum(A, B, eps).tolist()
    assert bad != plain and set(bad) < set(plain)
