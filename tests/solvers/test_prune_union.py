"""Tests of solvers.prune.union: the union over actions seeded by each vector's own witness keeps
exactly what the definition keeps (every kept vector has δ > ε against the other kept ones by an
independent LP, every dropped one δ ≤ ε against the kept set), gives the same upper envelope as
Lark's filter on the concatenation, and a seeding that trusted a beaten witness is caught."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from solvers.prune import prune
from solvers.prune import union as un
from solvers.prune.union import prune_union


def _delta(x, others):
    """δ(x, others) = max_{b ∈ Δ} min_o b·(x − o) by scipy's HiGHS (independent of solvers.prune)."""
    from scipy.optimize import linprog
    if not len(others):
        return np.inf
    S = len(x)
    D = x[None, :] - others
    res = linprog(np.r_[np.zeros(S), -1.0], A_ub=np.hstack([-D, np.ones((len(D), 1))]), b_ub=np.zeros(len(D)),
                  A_eq=np.r_[np.ones(S), 0.0][None], b_eq=[1.0], bounds=[(0, None)] * S + [(None, None)],
                  method="highs")
    assert res.status == 0
    return -res.fun


def _action_sets(rng, S, sizes, eps):
    """Per action a set pruned within itself, with a witness (a belief where it is best) per vector."""
    sets, own = [], []
    for n in sizes:
        V = np.round(rng.normal(size=(n, S)), 2)
        w: list = []
        keep = prune(V, eps, final_check=True, witnesses=w)
        sets.append(V[keep])
        own.append(np.asarray(w).reshape(-1, S) if len(w) == len(keep) else None)
    return sets, own


@settings(max_examples=40, deadline=None)
@given(st.integers(3, 5), st.lists(st.integers(1, 12), min_size=1, max_size=4), st.integers(0, 2**31 - 1),
       st.booleans())
def test_union_keeps_exactly_the_useful_vectors(S, sizes, seed, with_points):
    eps = 1e-9
    rng = np.random.default_rng(seed)
    sets, own = _action_sets(rng, S, sizes, eps)
    U = np.concatenate(sets)
    pts = rng.dirichlet(np.ones(S), size=5) if with_points else None
    keep = prune_union(sets, eps, own=own, points=pts)
    assert (np.diff(keep) > 0).all()
    K = U[keep]
    for i in range(len(U)):                      # no vector within 1e-7 of the threshold (a tie)
        d = _delta(U[i], np.delete(U, i, axis=0))
        assume(not -1e-7 < d < 1e-7 or (U[i] == np.delete(U, i, axis=0)).all(axis=1).any())
    for q, i in enumerate(keep):                 # every kept vector has a witness against the others
        assert _delta(U[i], np.delete(K, q, axis=0)) > eps
    for i in sorted(set(range(len(U))) - set(keep.tolist())):
        assert _delta(U[i], K) <= eps            # every dropped one is covered by the kept set
    B = np.vstack([np.eye(S), rng.dirichlet(np.ones(S), size=400)])
    ref = prune(U, eps, final_check=True)
    assert np.allclose((B @ K.T).max(axis=1), (B @ U[ref].T).max(axis=1), rtol=0, atol=1e-9)
    assert np.allclose((B @ K.T).max(axis=1), (B @ U.T).max(axis=1), rtol=0, atol=1e-9)


def test_union_seeds_from_own_witnesses_and_skips_the_beaten_ones():
    """Three actions of tangents to a strictly convex function (every vector useful): the own
    witnesses seed vectors without an LP, only those no strong vector beats are evaluated against
    the whole union, and the result is the set Lark's filter on the concatenation keeps."""
    rng = np.random.default_rng(4)
    S = 4
    C = rng.dirichlet(np.ones(S), size=90)
    T = 2 * C - (C ** 2).sum(axis=1, keepdims=True)             # tangents of ‖b‖² at C: all useful
    sets = [T[:30], T[30:60] - 0.01, T[60:]]                      # the middle action never best by much
    own = [C[:30], C[30:60], C[60:]]
    st_: dict = {}
    keep = prune_union(sets, 1e-9, own=own, stats=st_, points=C[::10])
    U = np.concatenate(sets)
    assert keep.tolist() == prune(U, 1e-9, final_check=True).tolist()
    assert 0 < st_["union_own_seeds"] < len(U)                   # the strong set ruled some witnesses out
    assert st_["union_seeded"] > len(C[::10])


def test_a_seed_that_is_not_best_at_its_witness_is_caught(monkeypatch):
    """Negative control: a seeding that trusts every own witness (each vector kept at its witness in
    its own action, without asking whether another action beats it there), with the final check
    disabled, keeps dominated vectors — which the definition's check flags; the shipped seeding
    does not."""
    rng = np.random.default_rng(5)
    S = 3
    C = rng.dirichlet(np.ones(S), size=20)
    T = 2 * C - (C ** 2).sum(axis=1, keepdims=True)
    sets = [T, T[:5] - 0.5]                                      # action 2: dominated copies
    own = [C, C[:5]]
    assert prune_union(sets, 1e-9, own=own).tolist() == list(range(20))

    def trusting(U, Wu, rows, known):
        for t, r in enumerate(rows):
            known.setdefault(int(r), Wu[t])
        return len(rows)
    monkeypatch.setattr(un, "_own_witness_seeds", trusting)
    monkeypatch.setattr(un, "_final_check", lambda V, order, found, eps, stats: order)
    bad = prune_union(sets, 1e-9, own=own)
    U = np.concatenate(sets)
    extra = sorted(set(bad.tolist()) - set(range(20)))
    assert extra and all(_delta(U[i], U[:20]) <= 1e-9 for i in extra)   # kept, yet dominated: flagged


@pytest.mark.parametrize("name,H,eps", [("shuttle.95.POMDP", 9, None), ("4x3.95.POMDP", 8, None),
                                        ("aloha-10max.POMDP", 3, 1e-6)])
def test_exact_vi_union_modes_give_the_same_value_function(peer_models_dir, monkeypatch, name, H, eps):
    """Exact VI with the own-witness union and with Lark's filter seeded at every witness: the
    value functions agree to 1e-9 (relative) on 5,000 beliefs and the corners."""
    import warnings

    import solvers.exact_vi as ev
    from apverify.io import load_model

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = load_model(peer_models_dir / name)
    out = {}
    for mode in ("own-witness", "lark"):
        monkeypatch.setattr(ev, "UNION_PRUNING", mode)
        out[mode] = ev.ExactVISolver(H, terminal="zero", epsilon=eps).solve(model).policies[-1].vectors
    S = out["lark"].shape[1]
    B = np.vstack([np.eye(S), np.random.default_rng(0).dirichlet(np.ones(S), size=5000)])
    a, b = (B @ out["own-witness"].T).max(axis=1), (B @ out["lark"].T).max(axis=1)
    assert np.abs(a - b).max() <= 1e-9 * max(1.0, np.abs(b).max())
