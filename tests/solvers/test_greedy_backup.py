"""solvers.greedy_backup: the low-rank evaluation of camera readings and the set names."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import solvers.backup_model as backup_model
from apverify.problems import random_active_perception, ring_tracking
from apverify.tangents import per_state_points
from solvers.backup import BackupModel, pbvi_backup
from solvers.belief_sets import reachable_beliefs
from solvers.greedy_backup import set_names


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
