"""SensorSets: the implicit sequence of feasible sensor sets against itertools' explicit list."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from apverify.model import ActivePerceptionPOMDP
from apverify.problems import ring_tracking
from apverify.sensor_sets import SensorSets, _unrank_one


def explicit(n, sizes):
    return [c for k in sorted(sizes) for c in itertools.combinations(range(n), k)]


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 11).flatmap(lambda n: st.tuples(st.just(n), st.sets(st.integers(0, n), min_size=1))),
       st.integers(1, 9))
def test_length_order_rank_unrank_and_blocks_match_the_explicit_list(case, block):
    n, sizes = case
    ss, ref = SensorSets(n, sizes), explicit(n, sizes)
    assert len(ss) == len(ref) and list(ss) == ref
    sets, k = ss.unrank(np.arange(len(ss)))
    assert [tuple(r[:kk]) for r, kk in zip(sets.tolist(), k.tolist())] == ref
    assert np.all(sets[np.arange(sets.shape[1])[None, :] >= k[:, None]] == n)   # padded with n
    assert [ss.rank(c) for c in ref] == list(range(len(ref)))
    assert [ss[i] for i in range(len(ss))] == ref
    walked = [(start, tuple(r)) for start, kk, b in ss.blocks(block) for r in b.tolist()]
    assert [c for _, c in walked] == ref
    for c in ref:
        assert c in ss
    assert all(len(b) <= block for _, _, b in ss.blocks(block))


def test_huge_spaces_are_counted_and_unranked_without_listing():
    ss = SensorSets(3000, range(6))
    assert len(ss) == sum(math.comb(3000, k) for k in range(6))          # ~2e15 sets
    last = len(ss) - 1
    assert ss[last] == tuple(range(2995, 3000))
    idx = np.array([0, 1, 3000, last - 1, 123456789012345])
    sets, k = ss.unrank(idx)
    for i, row, kk in zip(idx.tolist(), sets.tolist(), k.tolist()):
        assert ss.rank(row[:kk]) == i
    # the exact-integer fallback (counts beyond int64) agrees with the table path
    assert _unrank_one(3000, 5, 123456789) == list(ss[ss.offsets[5] + 123456789])


def test_membership_rejects_unsorted_repeated_and_out_of_range_sets():
    ss = SensorSets(5, [2])
    assert (0, 3) in ss and (3, 0) not in ss and (1, 1) not in ss and (0, 5) not in ss and (1,) not in ss
    with pytest.raises(ValueError):
        ss.rank((3, 0))
    with pytest.raises(IndexError):
        ss[len(ss)]


def test_model_actions_by_index_equal_the_action_list():
    for m in (ring_tracking(6, 3), ring_tracking(5, 2, mode="exactly")):
        acts = m.action_list()
        assert m.n_actions == len(acts)
        assert [m.action_at(i) for i in range(m.n_actions)] == acts
    T = np.stack([np.eye(3), np.roll(np.eye(3), 1, axis=1)])
    mob = ActivePerceptionPOMDP(T, [np.array([[0.9, 0.1], [0.2, 0.8], [0.5, 0.5]])] * 3, budget=2)
    assert [mob.action_at(i) for i in range(mob.n_actions)] == mob.action_list()
    with pytest.raises(IndexError):
        mob.action_at(mob.n_actions)
