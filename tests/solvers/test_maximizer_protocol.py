"""PBVI's batched maximizers are implementations of the one maximizer protocol (apverify.maximize):
they choose the sets that the protocol's greedy loop (greedy_chain) / the enumeration choose on the
same Q(b, ·), ties included, and pass apverify.testing.check_maximizer."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from apverify import maximize
from apverify.conventions import admissible_elements, greedy_rank
from apverify.problems import random_active_perception, ring_tracking
from apverify.testing import check_maximizer
from solvers.backup import BackupModel, Exhaustive, pbvi_backup
from solvers.belief_sets import reachable_beliefs
from solvers.greedy_backup import Greedy, LazyGreedy
from solvers.pbvi import PBVISolver, q_values
from tests.solvers.test_pbvi import with_tangents


def protocol_sets(model, B, Gamma):
    """greedy_chain over an explicit Q(b, ·) table of every set of <= K sensors (q_values, the
    direct reference evaluation), the scale of each step its best value (the PBVI kernel's)."""
    N, K = model.n_sensors, model.budget
    sets = [c for k in range(K + 1) for c in itertools.combinations(range(N), k)]
    Q = q_values(model, B, Gamma, sets)
    col = {sum(1 << e for e in s): j for j, s in enumerate(sets)}

    def value(rr, ee, st):
        masks = st.masks[rr] | (np.int64(1) << ee.astype(np.int64))
        return Q[rr, [col[int(m)] for m in masks]]

    st = maximize.greedy_chain(value, len(B), N, greedy_rank(K, False),
                               admissible=lambda st: admissible_elements(st.chosen, N, K))
    return st.sets(), Q, sets


CASES = [lambda: ring_tracking(4, 2), lambda: ring_tracking(6, 2), lambda: ring_tracking(5, 3),
         lambda: random_active_perception(4, 5, 2, seed=3)]


@pytest.mark.parametrize("make", CASES)
@pytest.mark.parametrize("kernel", [Greedy, LazyGreedy])
def test_pbvi_greedy_kernels_choose_the_protocols_sets(make, kernel):
    m = with_tangents(make())
    B = reachable_beliefs(m, 25, 2, seed=2)
    B = np.vstack([np.full(m.n_states, 1 / m.n_states), B])      # the uniform belief: exact ties on a ring
    bm = BackupModel(m, None, True)
    Gamma = bm.rho.copy()
    compared = 0
    for _ in range(3):
        res = pbvi_backup(bm, B, Gamma, maximizer=kernel())
        want, Q, sets = protocol_sets(m, B, Gamma)
        # lazy greedy equals greedy only where Q(b, ·) is submodular: compare those rows
        rows = _submodular_rows(Q, sets) if kernel is LazyGreedy else np.ones(len(B), bool)
        got = [tuple(a) for a in res.actions]
        assert [got[i] for i in np.flatnonzero(rows)] == [want[i] for i in np.flatnonzero(rows)]
        compared += int(rows.sum())
        Gamma = res.vectors
    assert compared >= 1                                        # the comparison happened


def _submodular_rows(Q, sets) -> np.ndarray:
    """Per belief: Q(b, ·) submodular on the sets listed (up to 1e-9)."""
    idx = {s: j for j, s in enumerate(sets)}
    n = max(e for s in sets for e in s) + 1
    ok = np.ones(len(Q), bool)
    for s in sets:
        for e, f in itertools.combinations([x for x in range(n) if x not in s], 2):
            se, sf, sef = tuple(sorted(s + (e,))), tuple(sorted(s + (f,))), tuple(sorted(s + (e, f)))
            if sef in idx:
                ok &= Q[:, idx[se]] + Q[:, idx[sf]] >= Q[:, idx[sef]] + Q[:, idx[s]] - 1e-9
    return ok


def test_uniform_ring_ties_go_to_the_lowest_sensors():
    """On a symmetric ring at the uniform belief every camera ties: both implementations pick 0, 1."""
    m = with_tangents(ring_tracking(6, 2))
    b = np.full((1, 6), 1 / 6)
    bm = BackupModel(m, None, True)
    for kernel in (Greedy, LazyGreedy):
        assert pbvi_backup(bm, b, bm.rho, maximizer=kernel()).actions == [(0, 1)]
    assert protocol_sets(m, b, bm.rho)[0] == [(0, 1)]


def test_exhaustive_kernel_matches_the_enumeration():
    m = with_tangents(ring_tracking(5, 2))
    B = reachable_beliefs(m, 20, 2, seed=4)
    bm = BackupModel(m, None, True)
    res = pbvi_backup(bm, B, bm.rho, maximizer=Exhaustive())
    acts = m.action_list()
    Q = q_values(m, B, bm.rho, acts)
    assert [tuple(a) for a in res.actions] == [acts[int(maximize.TIE_RULE.first(q))] for q in Q]


@pytest.mark.parametrize("mx", [Greedy(), LazyGreedy(), Exhaustive()], ids=repr)
def test_pbvi_maximizers_pass_check_maximizer(mx):
    assert check_maximizer(mx)["passed"]
    assert mx.ties is maximize.TIE_RULE


def test_pbvi_builds_its_maximizer_once(monkeypatch):
    import solvers.pbvi as pbvi

    calls = []
    real = pbvi.as_maximizer
    monkeypatch.setattr(pbvi, "as_maximizer", lambda x: calls.append(x) or real(x))
    m = with_tangents(ring_tracking(4, 1))
    PBVISolver(2, "greedy", n_beliefs=5).solve(m)
    assert calls == ["greedy"]


def test_estimates_are_the_maximizers_own():
    from apverify.resources import maximizer_sets

    for mx in (Greedy(), LazyGreedy(), Exhaustive(), "greedy", "lazy", "exhaustive"):
        obj = maximize.as_set_maximizer(mx)
        assert maximizer_sets(10, 3, "at_most", mx, 0) == obj.set_evaluations(10, 3, "at_most", 0)
    assert maximizer_sets(10, 3, "at_most", "greedy") == 30 and maximizer_sets(10, 3, "at_most", "exhaustive") == 176
    assert maximizer_sets(10, 3, "at_most", "greedy", movements=2) == 4 * 12

