"""Tests of solvers.state_lumping: twin states are found exactly (aloha's 30 states are 10 classes;
states that differ in a reward or a row are not twins), and exact VI on the classes gives the value
function of exact VI on all the states (a model with a state split into two twins that observe
differently)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import solvers.exact_vi as ev
from apverify.io import load_model
from apverify.kernel import compile_model
from apverify.model import POMDP
from solvers.state_lumping import twin_classes


def _load(peer_models_dir, name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_model(peer_models_dir / name)


def test_aloha_has_ten_classes_of_three_twins(peer_models_dir):
    T, O, R, _, _ = compile_model(_load(peer_models_dir, "aloha-10max.POMDP")).flat_arrays()
    labels, reps = twin_classes(T, R)
    assert len(reps) == 10 and np.bincount(labels).tolist() == [3] * 10
    for c in range(10):
        s = np.flatnonzero(labels == c)
        assert all(np.array_equal(T[:, s[0]], T[:, t]) and np.array_equal(R[s[0]], R[t]) for t in s)
        assert not all(np.array_equal(O[:, s[0]], O[:, t]) for t in s)   # they observe differently


def _split(model, s0=0, p=0.3, seed=0):
    """The model with state s0 split into two twins: the same outgoing rows and rewards, arrivals
    into s0 shared p : 1 − p, and a different observation row for the second twin."""
    T, O, R = (np.asarray(x, float) for x in (model.T, model.O, model.R))
    A, S, Z = O.shape
    idx = np.r_[np.arange(S), s0]                          # the new state S is a copy of s0
    T2 = T[:, idx][:, :, idx].copy()
    T2[:, :, s0] *= p
    T2[:, :, S] *= (1 - p) / 1.0
    O2 = O[:, idx].copy()
    rng = np.random.default_rng(seed)
    O2[:, S] = rng.dirichlet(np.ones(Z), size=A)           # the twin sees something else on arrival
    R2 = R[idx]
    b0 = np.r_[np.asarray(model.initial_belief, float), 0.0]
    return POMDP(T2, O2, R2, discount=model.discount, initial_belief=b0)


@pytest.mark.parametrize("name,H", [("4x3.95.POMDP", 6), ("cheese.95.POMDP", 8), ("shuttle.95.POMDP", 6)])
def test_exact_vi_on_twin_classes_is_exact_vi_on_all_states(peer_models_dir, monkeypatch, name, H):
    model = _split(_load(peer_models_dir, name))
    T, O, R, _, _ = compile_model(model).flat_arrays()
    labels, reps = twin_classes(T, R)
    assert labels[-1] == labels[0] and len(reps) < T.shape[1]   # the split state and its twin
    out = {}
    for lump in (True, False):
        monkeypatch.setattr(ev, "LUMP_TWINS", lump)
        out[lump] = ev.ExactVISolver(H, terminal="zero").solve(model).policies
    B = np.vstack([np.eye(T.shape[1]), np.random.default_rng(1).dirichlet(np.ones(T.shape[1]), size=3000)])
    for a, b in zip(out[True], out[False]):
        assert a.vectors.shape[1] == b.vectors.shape[1] == T.shape[1]
        va, vb = (B @ a.vectors.T).max(axis=1), (B @ b.vectors.T).max(axis=1)
        assert np.abs(va - vb).max() <= 1e-9 * max(1.0, np.abs(vb).max())
        assert len(a.vectors) == len(b.vectors)


def test_states_that_differ_in_a_reward_or_a_row_are_not_twins(peer_models_dir):
    """Negative control: the split model's twin with one reward changed, or one entry of its row
    moved, is its own class."""
    model = _split(_load(peer_models_dir, "4x3.95.POMDP"))
    T, O, R, _, _ = compile_model(model).flat_arrays()
    R2 = R.copy()
    R2[-1, 0] += 1e-12
    assert twin_classes(T, R2)[0][-1] != twin_classes(T, R2)[0][0]
    T2 = T.copy()
    j = int(np.flatnonzero(T2[0, -1] > 0)[0])
    k = (j + 1) % T2.shape[2]
    T2[0, -1, j] -= 1e-12
    T2[0, -1, k] += 1e-12
    assert twin_classes(T2, R)[0][-1] != twin_classes(T2, R)[0][0]
    assert twin_classes(T, R)[0][-1] == twin_classes(T, R)[0][0]
