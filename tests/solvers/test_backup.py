"""solvers.backup: maximizers as objects behind one select protocol, the tie rule, refusal.

The references are independent: Q(b, 𝔞) from :func:`solvers.pbvi.q_values` (one observation
matrix per action from the model, no reuse, no sparsity) and a plain Algorithm 1 written here.
"""

from __future__ import annotations

import numpy as np
import pytest

from apverify.conventions import tie_tolerance
from apverify.errors import ResourceLimitExceeded
from apverify.model import ActivePerceptionPOMDP
from apverify.problems import ring_tracking
from apverify.rewards import PWLCReward
from apverify.tangents import per_state_points
from solvers.backup import (MAXIMIZERS, BackupModel, Exhaustive, Greedy, LazyGreedy, as_maximizer,
                            pbvi_backup)
from solvers.backup_context import Maximizer
from solvers.pbvi import PBVISolver, q_values


def tangents(S):
    return np.log(per_state_points(S, 3, q=(0.5, 0.8, 0.95)))


def reference_greedy(m, b, Gamma, G):
    """Algorithm 1 on Q(b, ·) from q_values: add the element of largest Q, ties to the lowest."""
    chosen = ()
    for _ in range(m.budget):
        cands = [e for e in range(m.n_sensors) if e not in chosen]
        q = q_values(m, b[None], Gamma, [tuple(sorted(chosen + (e,))) for e in cands], tangents=G)[0]
        top = q.max()
        chosen = tuple(sorted(chosen + (cands[int(np.flatnonzero(q >= top - tie_tolerance(top))[0])],)))
    return chosen


@pytest.mark.parametrize("N, K", [(7, 3), (8, 2)])
def test_symmetric_ring_at_the_uniform_belief_breaks_ties_to_the_lowest_index(N, K):
    """Every camera of a symmetric ring ties at the uniform belief, and so do the rotations of
    every set: exhaustive, greedy and lazy each take the lowest index among values within the one
    relative tie tolerance (apverify.conventions), as the references computed from q_values do."""
    m = ring_tracking(N, K)
    G = tangents(N)
    bm = BackupModel(m, G)
    b0 = m.initial_belief
    Gamma = G                                       # V_0 = ρ̃: information has value
    acts = m.action_list()
    Q = q_values(m, b0[None], Gamma, acts, tangents=G)[0]
    top = Q.max()
    ties = np.flatnonzero(Q >= top - tie_tolerance(top))
    assert N <= len(ties) < len(acts), "the rotations should tie, not everything: the test would be vacuous"
    ex = pbvi_backup(bm, b0[None], Gamma, maximizer="exhaustive")
    assert ex.actions[0] == acts[ties[0]] and ex.actions[0][0] == 0
    gr = pbvi_backup(bm, b0[None], Gamma, maximizer="greedy")
    assert gr.actions[0] == reference_greedy(m, b0, Gamma, G) and gr.actions[0][0] == 0
    assert pbvi_backup(bm, b0[None], Gamma, maximizer="lazy").actions == gr.actions


def test_names_map_to_maximizer_objects_and_objects_pass_through():
    assert {k: type(as_maximizer(k)) for k in MAXIMIZERS} == {
        "exhaustive": Exhaustive, "greedy": Greedy, "lazy": LazyGreedy}
    for cls in (Exhaustive, Greedy, LazyGreedy):
        assert isinstance(cls(), Maximizer) and as_maximizer(k := cls()) is k
    with pytest.raises(ValueError, match="maximizer"):
        as_maximizer("simulated-annealing")
    with pytest.raises(ValueError, match="select"):
        as_maximizer(object())


def test_a_user_maximizer_object_is_used_by_the_backup_and_the_solver():
    """A maximizer defined outside solvers (here: greedy that counts its calls) plugs into
    pbvi_backup and PBVISolver, and the result records its name."""

    class Counting(Greedy):
        name = "counting-greedy"
        calls = 0

        def select(self, ctx):
            type(self).calls += 1
            return super().select(ctx)

    m = ring_tracking(5, 2, false_positive=0.05)
    G = tangents(5)
    B = np.vstack([m.initial_belief, np.eye(5)[:3] * 0.6 + 0.08])
    mx = Counting()
    by_obj = pbvi_backup(BackupModel(m, G), B, G, maximizer=mx)
    by_name = pbvi_backup(BackupModel(m, G), B, G, maximizer="greedy")
    assert Counting.calls == 1 and by_obj.actions == by_name.actions
    res = PBVISolver(2, maximizer=mx, beliefs=B, tangents=G).solve(m)
    assert res.params["maximizer"] == "counting-greedy" and Counting.calls == 3


def test_exhaustive_and_greedy_objects_give_the_named_backups():
    m = ring_tracking(6, 2, false_positive=0.05)
    G = tangents(6)
    bm = BackupModel(m, G)
    B = np.random.default_rng(1).dirichlet(np.ones(6), size=12)
    for name, obj in (("exhaustive", Exhaustive()), ("greedy", Greedy()), ("lazy", LazyGreedy())):
        a, b = pbvi_backup(bm, B, G, maximizer=name), pbvi_backup(bm, B, G, maximizer=obj)
        assert a.actions == b.actions
        np.testing.assert_array_equal(a.vectors, b.vectors)


def _many_sensor_model(N=3000, K=5):
    """3 states and N noisy sensors of the state: C(N, ≤K) ≈ 2·10^15 sets would never fit."""
    rng = np.random.default_rng(0)
    sensors = [rng.dirichlet(np.ones(2), size=3) for _ in range(N)]
    T = np.array([[0.8, 0.1, 0.1], [0.1, 0.8, 0.1], [0.1, 0.1, 0.8]])
    return ActivePerceptionPOMDP(T, sensors, budget=K, belief_reward=PWLCReward(np.log(per_state_points(3, 2))))


def test_greedy_never_lists_the_feasible_sets_and_exhaustive_is_refused(monkeypatch):
    """A greedy (and lazy) solve over C(3000, ≤5) ≈ 2e15 sets completes — the list of feasible
    sets is never built (the listing methods are made to fail) — while an exhaustive solve is
    refused up front with ResourceLimitExceeded, as is the `apverify solve` command (exit 2)."""
    m = _many_sensor_model()
    assert m.n_actions > 10 ** 15

    def no_listing(self, *a, **k):
        raise AssertionError("the feasible sets were listed")

    for meth in ("sensor_sets", "actions", "action_list"):
        monkeypatch.setattr(ActivePerceptionPOMDP, meth, no_listing)
    for mx in ("greedy", "lazy"):
        res = PBVISolver(1, maximizer=mx, beliefs=6, seed=0).solve(m)
        acts = res.policies[1].actions
        assert all(len(a) == 5 and m.is_feasible(a) for a in acts)
    with pytest.raises(ResourceLimitExceeded, match="exhaustive"):
        PBVISolver(1, maximizer="exhaustive", beliefs=6).solve(m)
    with pytest.raises(ResourceLimitExceeded):
        pbvi_backup(BackupModel(m), m.initial_belief[None], np.zeros((1, 3)), maximizer="exhaustive")


def test_exhaustive_limit_is_a_parameter():
    m = ring_tracking(6, 2)
    G = tangents(6)
    bm = BackupModel(m, G)
    B = np.tile(m.initial_belief, (3, 1))
    with pytest.raises(ResourceLimitExceeded, match="22 feasible actions x 3 beliefs"):
        pbvi_backup(bm, B, G, maximizer=Exhaustive(max_floats=65))
    assert len(pbvi_backup(bm, B, G, maximizer=Exhaustive(max_floats=66)).actions) == 3


def test_the_solve_command_refuses_an_exhaustive_solve_that_would_not_fit(capsys):
    from apverify.cli import main

    argv = ["solve", "ring:cells=640,k=3", "--solver", "pbvi", "--beliefs", "200", "--horizon", "4",
            "--tangents", "per-state:3", "--maximizer"]
    assert main(argv + ["exhaustive"]) == 2
    # refused up front by the resource model (apverify/resources.py), which states the C(640, <=3) count
    assert "enumerating its 43,691,201 sensor sets" in capsys.readouterr().err


def test_prediction_is_the_first_best_reward_vector_of_each_belief_whatever_b_came_before():
    """The prediction a_p kept for a belief set is recomputed when the beliefs change (back to
    the first set as well): each backup's is argmax_p b·α^ρ_p (first within the tie tolerance)."""
    m = ring_tracking(6, 2, false_positive=0.05)
    G = tangents(6)
    bm = BackupModel(m, G)
    rng = np.random.default_rng(4)
    B1, B2 = rng.dirichlet(np.ones(6), size=9), rng.dirichlet(np.ones(6) * 0.3, size=7)
    Gamma = G.copy()
    for B in (B1, B2, B1, B1):
        res = pbvi_backup(bm, B, Gamma, maximizer="lazy")
        P = B @ G.T
        top = P.max(axis=1, keepdims=True)
        np.testing.assert_array_equal(res.prediction, (P >= top - tie_tolerance(top)).argmax(axis=1))
        Gamma = res.vectors
