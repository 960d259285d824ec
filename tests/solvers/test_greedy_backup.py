"""solvers.greedy_backup: the low-rank evaluation of camera readings, the set names, the full-grid
first step, the belief terms kept across backups and the distinct rows of a belief set."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import solvers.backup_model as backup_model
from apverify.problems import random_active_perception, ring_tracking, xor_sensors
from apverify.tangents import per_state_points
from apverify.variants import mall_tracking
from solvers.backup import BackupModel, pbvi_backup
from solvers.backup_kernels import first_distinct_rows
from solvers.belief_sets import reachable_beliefs
from solvers.greedy_backup import FactoredPosteriors, set_names, state_tangent_form
from solvers.pbvi import q_values
from tests.solvers.test_backup_model import moving_model


def tangents(S):
    return np.log(per_state_points(S, 3, q=(0.5, 0.8, 0.95)))


@pytest.mark.parametrize("fp", [0.0, 0.05])
@pytest.mark.parametrize("maximizer", ["greedy", "lazy"])
def test_low_rank_readings_give_the_dense_products_values(fp, maximizer, monkeypatch):
    """Ring cameras' reading columns are constant but for their own cell: c·(Γu) + u(s)δ(s)Γ[:, s]
    must equal max over the explicit products, backup for backup (same sets, same vectors)."""
    m = ring_tracking(128, 2, false_positive=fp)
    G = tangents(128)
    B = reachable_beliefs(m, 12, 3, seed=5)
    low = BackupModel(m, G)
    assert low.reading_low_rank is not None and low.all_readings_low_rank is not None
    c, states, vals = low.reading_low_rank
    assert np.all(states[:128, 0, 0] == np.arange(128)) or np.all(states[:128, :, 0] == np.arange(128)[:, None])
    monkeypatch.setattr(backup_model, "_LOW_RANK_MIN_STATES", 10 ** 9)
    dense = BackupModel(m, G)
    assert dense.reading_low_rank is None and dense.all_readings_low_rank is None
    Gamma = G
    for _ in range(2):
        a = pbvi_backup(low, B, Gamma, maximizer=maximizer)
        b = pbvi_backup(dense, B, Gamma, maximizer=maximizer)
        assert a.actions == b.actions
        np.testing.assert_allclose(a.vectors, b.vectors, rtol=0, atol=1e-12)
        assert a.stats.get("low_rank_ops", 0) > 0 and "low_rank_ops" not in b.stats
        Gamma = a.vectors


@given(S=st.integers(3, 9), masses=st.lists(st.sampled_from([0.4, 0.5, 0.8, 0.95, 0.99]), min_size=1,
       max_size=3, unique=True), seed=st.integers(0, 2 ** 16))
@settings(max_examples=40, deadline=None)
def test_state_tangent_form_is_found_exactly_where_gamma_has_it(S, masses, seed):
    """Per-state tangents and the unit vectors (any row order) have the form a_q·1 + d_q e_s, and
    max_q (a_q Σu + d_q max u) is then max_α u·α; one changed entry, a missing or repeated row, or
    a negative d_q is not the form (negative controls)."""
    rng = np.random.default_rng(seed)
    G = np.log(per_state_points(S, len(masses), q=tuple(masses)))
    for Gamma in (G, np.eye(S), np.vstack([G, np.eye(S)])):
        Gamma = Gamma[rng.permutation(len(Gamma))]
        form = state_tangent_form(Gamma)
        assert form is not None
        a, d = form
        U = rng.random((20, S)) * (rng.random((20, S)) < 0.7)
        np.testing.assert_allclose((a * U.sum(1)[:, None] + d * U.max(1)[:, None]).max(1),
                                   (U @ Gamma.T).max(1), rtol=1e-13, atol=1e-13)
        bad = Gamma.copy()
        bad[rng.integers(len(bad)), rng.integers(S)] += 0.25
        assert state_tangent_form(bad) is None                             # one entry changed
        assert state_tangent_form(Gamma[1:]) is None                       # a row missing
        assert state_tangent_form(np.vstack([Gamma[1:], Gamma[:1]])) is not None   # order only
        if len(Gamma) >= 2 * S:
            rep = Gamma.copy()
            i, j = rng.choice(len(Gamma), 2, replace=False)
            if not np.array_equal(rep[i], rep[j]):
                rep[j] = rep[i]                                            # a state twice, one missing
                assert state_tangent_form(rep) is None
    assert state_tangent_form(-np.eye(S)) is None                          # d < 0


@pytest.mark.parametrize("fp", [0.0, 0.05])
@pytest.mark.parametrize("eye", [False, True])
def test_tangent_form_evaluation_is_the_low_rank_and_dense_one(fp, eye, monkeypatch):
    """With Γ in the form a_q·1 + d_q e_s (the first backup from Γρ), each pair's value from the
    posteriors' sums and largest entries equals the generic low-rank evaluation and the explicit
    products, every sensor added to every belief's set, before and after commits."""
    S = 130
    m = ring_tracking(S, 3, false_positive=fp)
    G = np.eye(S) if eye else tangents(S)
    B = reachable_beliefs(m, 15, 3, seed=7)
    bm = BackupModel(m, G)
    M = G.max(axis=0)
    assert state_tangent_form(G) is not None and bm.all_readings_low_rank is not None
    b, e = np.repeat(np.arange(len(B)), S), np.tile(np.arange(S), len(B))
    post = FactoredPosteriors(bm, bm.belief_terms(B)[0])
    ref = FactoredPosteriors(bm, bm.belief_terms(B)[0])
    ref._tangent_form = lambda Gamma: None                      # the generic rank-r path
    for step in range(2):
        got = post.future(b, e, G, M, _stats())
        want = ref.future(b, e, G, M, _stats())
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
        U = post.U if not post._compact else None
        if U is not None:      # explicit products u_z ∘ O_e[:, y] · α for a sample of pairs
            for bi, ei in [(0, 0), (3, 17), (14, S - 1)]:
                rows = (post.U[bi][:, None, :] * bm.OST[ei].T[None, :, :].transpose(0, 2, 1)).reshape(-1, S)
                np.testing.assert_allclose(got[bi * S + ei], (rows @ G.T).max(1).sum(), rtol=1e-12)
        choice = (np.arange(len(B)) * 7 + step) % S
        post.commit(choice)
        ref.commit(choice)


@pytest.mark.parametrize("fp", [0.0, 0.05])
def test_closed_form_part_in_rank_r_form_is_the_products(fp):
    """The single-state part of F(b, 𝔞 ∪ e) (X·osum + Y·osing over sensor slots) in the
    c·1 + δ form equals the two dense products; without that form (random sensors) the
    products themselves are used."""
    rng = np.random.default_rng(3)
    m = ring_tracking(130, 2, false_positive=fp)
    bm = BackupModel(m, tangents(130))
    post = FactoredPosteriors(bm, bm.belief_terms(reachable_beliefs(m, 8, 2, seed=1))[0])
    X, Y = rng.random((8, 130)), rng.random((8, 130))
    osing, osum = bm.sensor_split[:2]
    np.testing.assert_allclose(post._closed_form(X, Y), X @ osum.T + Y @ osing.T, rtol=1e-12, atol=1e-12)
    assert bm.column_sums_low_rank is not None
    r = random_active_perception(states=130, sensors=3, k=2, readings=2, seed=2)
    bm2 = BackupModel(r, tangents(130))
    post2 = FactoredPosteriors(bm2, bm2.belief_terms(reachable_beliefs(r, 8, 2, seed=1))[0])
    osing2, osum2 = bm2.sensor_split[:2]
    assert bm2.column_sums_low_rank is None
    np.testing.assert_array_equal(post2._closed_form(X, Y), X @ osum2.T + Y @ osing2.T)


def test_reading_columns_without_the_structure_are_evaluated_densely():
    m = random_active_perception(states=70, sensors=4, k=2, seed=1)
    assert BackupModel(m, tangents(70)).reading_low_rank is None


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 70), st.integers(1, 30), st.integers(0, 2 ** 32 - 1))
def test_set_names_spell_each_row_with_or_without_the_cache(n, rows, seed):
    chosen = np.random.default_rng(seed).random((rows, n)) < 0.4
    expected = [tuple(int(i) for i in np.flatnonzero(r)) for r in chosen]
    cache: dict = {}
    assert set_names(chosen) == expected
    assert set_names(chosen, cache) == expected
    assert set_names(chosen[::-1], cache) == expected[::-1]      # from the cache the second time
    if n < 63:
        assert len(cache) == len(set(expected))


GRID_MODELS = {
    "ring": lambda: ring_tracking(7, 3),                                  # single-state rows: the split
    "ring-fp": lambda: ring_tracking(6, 2, false_positive=0.05),
    "random": lambda: random_active_perception(states=5, sensors=4, k=2, readings=3, seed=4),
    "xor": lambda: xor_sensors(4, 2),
    "mall": lambda: mall_tracking(cameras=6, k=2),
    "moving": lambda: moving_model(seed=1),                               # movements: the pairwise path
}


def _backed_up(m, sparse=True, n=30, seed=2):
    G = tangents(m.n_states)
    B = reachable_beliefs(m, n, 3, seed=seed)
    bm = BackupModel(m, G, sparse)
    Gamma = pbvi_backup(bm, B, G, maximizer="lazy").vectors          # a Γ of real backed-up vectors
    return bm, B, Gamma


def _stats():
    return {"candidate_evaluations": 0, "branches": 0, "dense_branches": 0, "single_branches": 0,
            "flops": 0.0}


@pytest.mark.parametrize("sparse", [True, False])
@pytest.mark.parametrize("name", sorted(GRID_MODELS))
def test_full_grid_evaluation_is_the_pairwise_one_bit_for_bit(name, sparse):
    """``future_all`` (every belief × every element at once: lazy's first step) must give what
    ``future`` gives on the same pairs, bit for bit and with the same counters, before and after
    sensors are committed."""
    bm, B, Gamma = _backed_up(GRID_MODELS[name](), sparse)
    M = Gamma.max(axis=0)
    post = FactoredPosteriors(bm, bm.belief_terms(B)[0])
    nB, n_el = len(B), bm.n_elements
    b, e = np.repeat(np.arange(nB), n_el), np.tile(np.arange(n_el), nB)
    for step in range(bm.K):
        s_grid, s_pairs = _stats(), _stats()
        grid = post.future_all(Gamma, M, s_grid)
        pairs = post.future(b, e, Gamma, M, s_pairs).reshape(nB, n_el)
        np.testing.assert_array_equal(grid, pairs)
        assert s_grid == s_pairs
        post.commit((np.arange(nB) + step) % bm.N)            # a different sensor per belief


@pytest.mark.parametrize("sparse", [True, False])
@pytest.mark.parametrize("maximizer", ["greedy", "lazy"])
@pytest.mark.parametrize("name", sorted(GRID_MODELS))
def test_each_vector_is_the_backup_of_its_chosen_set(name, maximizer, sparse):
    """α_b · b = Q(b, 𝔞_b) for the set 𝔞_b the maximizer chose, Q from the direct reference
    ``q_values`` (one observation matrix per set, no reuse): the posteriors and likelihoods the
    back-projection reads, built step by step, are those of the chosen set."""
    m = GRID_MODELS[name]()
    bm, B, Gamma = _backed_up(m, sparse)
    res = pbvi_backup(bm, B, Gamma, maximizer=maximizer)
    Q = q_values(m, B, Gamma, sorted(set(res.actions)), tangents=bm.rho)
    col = {a: j for j, a in enumerate(sorted(set(res.actions)))}
    ref = Q[np.arange(len(B)), [col[a] for a in res.actions]]
    np.testing.assert_allclose(res.q, ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.einsum("bs,bs->b", B, res.vectors), ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("maximizer", ["greedy", "lazy"])
@pytest.mark.parametrize("name", sorted(GRID_MODELS))
def test_backups_with_and_without_the_full_grid_step_are_identical(name, maximizer, monkeypatch):
    bm, B, Gamma = _backed_up(GRID_MODELS[name]())
    grid = pbvi_backup(bm, B, Gamma, maximizer=maximizer)
    monkeypatch.delattr(FactoredPosteriors, "future_all")       # greedy_select then evaluates pairs
    pairs = pbvi_backup(bm, B, Gamma, maximizer=maximizer)
    assert grid.actions == pairs.actions
    np.testing.assert_array_equal(grid.vectors, pairs.vectors)
    np.testing.assert_array_equal(grid.q, pairs.q)
    drop = ("time_s", "rounds")
    assert {k: v for k, v in grid.stats.items() if k not in drop} == \
        {k: v for k, v in pairs.stats.items() if k not in drop}


def test_belief_terms_follow_the_beliefs_not_the_array_object():
    """b T and b·Γρ are kept across backups of the same beliefs; an array changed in place (the
    same object, other beliefs) must be recomputed, and the kept arrays are read-only."""
    m = ring_tracking(6, 2, false_positive=0.05)
    G = tangents(6)
    bm = BackupModel(m, G)
    B = reachable_beliefs(m, 20, 3, seed=1)
    pbvi_backup(bm, B, G, maximizer="lazy")
    B[3] = B[5]
    B[7] = m.initial_belief
    again = pbvi_backup(bm, B, G, maximizer="lazy")
    fresh = pbvi_backup(BackupModel(m, G), B, G, maximizer="lazy")
    assert again.actions == fresh.actions
    np.testing.assert_array_equal(again.vectors, fresh.vectors)
    Bp, Rb, r, R_state = bm.belief_terms(B)
    np.testing.assert_array_equal(Bp, np.stack([B @ T for T in bm.T]))
    np.testing.assert_array_equal(Rb, B @ bm.rho.T)
    np.testing.assert_array_equal(r, (B @ bm.rho.T).max(axis=1))
    assert R_state is None and not Bp.flags.writeable and not Rb.flags.writeable


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 40), st.integers(1, 5), st.integers(0, 2 ** 32 - 1))
def test_first_distinct_rows_are_numpys_unique_rows(n, S, seed):
    """The byte-row dedupe of belief sets and Γ equals ``np.unique(axis=0)`` (value comparison):
    first occurrences, in order — with −0.0 and 0.0 in the same positions counted equal."""
    rng = np.random.default_rng(seed)
    V = rng.integers(-1, 2, size=(n, S)).astype(float) * 0.5     # three values: many repeated rows
    zeros = V == 0
    V[zeros] = rng.choice([0.0, -0.0], size=int(zeros.sum()))
    _, first = np.unique(V, axis=0, return_index=True)
    assert first_distinct_rows(V).tolist() == sorted(first.tolist())
