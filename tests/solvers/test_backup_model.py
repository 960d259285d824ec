"""solvers.backup_model: the float view a backup compiles, checked against the model it views.

The references are the model's own accessors — ``action_list()``, ``transition(a)``,
``observation(a)`` — and the views' documented rewards; nothing here is taken from
:class:`BackupModel` itself.
"""

from __future__ import annotations

import numpy as np
import pytest

from apverify.frameworks import POMDPIR, RhoPOMDP
from apverify.model import POMDP, ActivePerceptionPOMDP
from apverify.rewards import PWLCReward
from apverify.problems import random_active_perception, ring_tracking
from apverify.tangents import per_state_points
from tests._protocol_objects import ForeignModel
from solvers.backup_model import BackupModel, _low_rank, padded_sensors


def moving_model(seed=0, S=4, N=3, M=2, budget=2):
    """A random active-perception model with M movements and N binary sensors."""
    rng = np.random.default_rng(seed)
    T = rng.dirichlet(np.ones(S), size=(M, S))
    sensors = [rng.dirichlet(np.ones(2), size=S) for _ in range(N)]
    return ActivePerceptionPOMDP(T, sensors, budget=budget, discount=0.9)


MODELS = {
    "ring-5-2": lambda: ring_tracking(cells=5, k=2),
    "ring-fp": lambda: ring_tracking(cells=6, k=3, false_positive=0.05),
    "random": lambda: random_active_perception(states=4, sensors=3, k=2, readings=3, seed=3),
    "moving": moving_model,
    "one-movement": lambda: moving_model(seed=2, M=1),
}


@pytest.mark.parametrize("name", sorted(MODELS))
def test_candidates_are_the_models_actions_in_order(name):
    m = MODELS[name]()
    bm = BackupModel(m, tangents="per-state:2")
    acts = list(m.action_list())
    assert bm.n_candidates == len(acts)
    assert [bm.action(i) for i in range(bm.n_candidates)] == acts
    order = np.random.default_rng(0).permutation(bm.n_candidates)      # unsorted, repeated
    order = np.concatenate([order, order[:3]])
    names = bm.actions(order)
    assert names == [acts[i] for i in order] and all(type(e) is int for a in names for e in a)
    mv, slots, k = bm.unrank(np.arange(bm.n_candidates))
    for i, a in enumerate(acts):
        sensors = tuple(int(e) for e in slots[i, : k[i]])
        assert sensors == tuple(e for e in a if e < m.n_sensors)
        assert np.all(slots[i, k[i]:] == m.n_sensors)          # padded with the identity slot
        if m.has_movements:
            assert m.n_sensors + int(mv[i]) == a[-1]


@pytest.mark.parametrize("name", sorted(MODELS))
@pytest.mark.parametrize("sparse", [True, False])
def test_compiled_blocks_hold_every_joint_observation_column(name, sparse):
    """Dense columns of a candidate, as a multiset, are the model's columns with >= 2 non-zero
    entries (every column when not sparse); single-state columns are summed per state;
    ``branches`` counts the real joint readings."""
    m = MODELS[name]()
    bm = BackupModel(m, tangents="per-state:2", sparse=sparse)
    seen = 0
    for blk in bm.blocks():
        bounds = list(blk.dstarts) + [blk.D.shape[1]]
        dense_of = {int(c): blk.D[:, bounds[j]: bounds[j + 1]] for j, c in enumerate(blk.with_dense)}
        for c in range(blk.n):
            a = m.action_list()[blk.start + c]
            O = np.asarray(m.observation(a), float)
            nnz = np.count_nonzero(O, axis=0)
            want_dense = O[:, nnz >= 2] if sparse else O     # not sparse: every real reading, impossible ones too
            got = dense_of.get(c, np.zeros((m.n_states, 0)))
            key = lambda X: X[:, np.lexsort(X[::-1])] if X.shape[1] else X  # noqa: E731
            np.testing.assert_allclose(key(got), key(want_dense), rtol=0, atol=1e-15)
            want_single = O[:, nnz == 1].sum(axis=1) if sparse else np.zeros(m.n_states)
            np.testing.assert_allclose(blk.single[:, c], want_single, rtol=0, atol=1e-15)
            assert blk.branches[c] == O.shape[1]
            assert blk.group == (a[-1] - m.n_sensors if m.has_movements else 0)
            np.testing.assert_array_equal(bm.T[blk.group], np.asarray(m.transition(a), float))
            seen += 1
    assert seen == bm.n_candidates


def test_a_pomdp_view_gives_its_state_rewards_and_blocks_per_action():
    rng = np.random.default_rng(1)
    S, A, Z = 3, 2, 2
    m = POMDP(rng.dirichlet(np.ones(S), size=(A, S)), rng.dirichlet(np.ones(Z), size=(A, S)),
              rng.normal(size=(S, A)), discount=0.95)
    bm = BackupModel(m)
    assert not bm.active and bm.rho is None and bm.n_candidates == A
    np.testing.assert_array_equal(bm.R, m.R)
    assert [blk.group for blk in bm.blocks()] == list(range(A))


def test_views_are_told_apart_by_type_and_unwrapped_by_the_protocol():
    m = ring_tracking(cells=4, k=1)
    G = np.log(per_state_points(4, 2))
    rho = RhoPOMDP(m, PWLCReward(G))
    ir = POMDPIR(m, prediction_rewards=np.eye(4) * 2.0 - 1.0)
    bm = BackupModel(ir)
    assert bm.model is m
    np.testing.assert_array_equal(bm.rho, (np.eye(4) * 2.0 - 1.0).T)      # Γρ = {R(·, a_p)}
    assert bm.R is None                                                  # no normal rewards: zeros dropped
    bm_rho = BackupModel(rho)
    assert bm_rho.model is m and bm_rho.R is None
    np.testing.assert_array_equal(bm_rho.rho, G)                          # the view's ρ, not the model's entropy
    # an explicit tangent set overrides the view's reward vectors
    np.testing.assert_array_equal(BackupModel(ir, tangents=G).rho, G)


def test_refuses_what_is_not_a_model_and_compiles_a_protocol_only_model():
    with pytest.raises(TypeError, match="Model protocol"):
        BackupModel(np.eye(3))
    # a protocol-only object (no apverify type) is compiled from its accessors, not refused
    f = ForeignModel()
    bm = BackupModel(f)
    assert not bm.active and bm.n_candidates == 1 and bm.rho is None and bm.R is None
    np.testing.assert_array_equal(bm.T[0], f.transition(0))
    np.testing.assert_array_equal(bm.O[0], f.observation(0))


def test_entropy_without_tangents_is_refused_with_the_remedy():
    with pytest.raises(ValueError, match="tangents="):
        BackupModel(ring_tracking(cells=4, k=1))


def test_padded_sensors_keep_each_sensor_and_add_the_certain_identity_slot():
    m = random_active_perception(states=3, sensors=2, k=1, readings=3, seed=0)
    OS = padded_sensors(m)
    assert OS.shape == (3, 3, 3)
    for i, o in enumerate(m.sensors):
        np.testing.assert_array_equal(OS[i, :, : o.shape[1]], o)
        assert not OS[i, :, o.shape[1]:].any()
    identity = np.zeros((3, 3))
    identity[:, 0] = 1.0                  # one reading, certain in every state
    np.testing.assert_array_equal(OS[2], identity)


def test_low_rank_reconstructs_the_columns_and_rejects_dense_ones():
    rng = np.random.default_rng(4)
    n, k, S = 5, 2, 16
    c = rng.uniform(0.1, 0.9, size=(n, k))
    cols = np.repeat(c[:, :, None], S, axis=2)
    for e in range(n):
        for y in range(k):
            idx = rng.choice(S, size=2, replace=False)
            cols[e, y, idx] += rng.uniform(0.01, 0.1, size=2)
    c2, states, delta = _low_rank(cols, S)
    rebuilt = np.repeat(c2[:, :, None], S, axis=2)
    np.put_along_axis(rebuilt, states, np.take_along_axis(rebuilt, states, axis=2) + delta, axis=2)
    np.testing.assert_allclose(rebuilt, cols, rtol=0, atol=1e-15)
    # the rank-r form applied to a posterior u equals the dense product
    u, alpha = rng.random(S), rng.random(S)
    lhs = (u * cols[1, 0]) @ alpha
    rhs = c2[1, 0] * (u @ alpha) + np.sum(u[states[1, 0]] * delta[1, 0] * alpha[states[1, 0]])
    assert lhs == pytest.approx(rhs, rel=1e-12)
    # negative control: three non-constant states in one column exceed _LOW_RANK_MAX = 2
    bad = cols.copy()
    bad[0, 0, :3] += 0.2
    bad[0, 0, :3] += [0.0, 0.01, 0.02]
    assert _low_rank(bad, S) is None
