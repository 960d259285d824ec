"""Baseline policies (solvers/baselines.py)."""

import numpy as np
import pytest

from apverify import registry
from apverify.problems import ring_tracking
from apverify.results import AlphaVectorPolicy, SolveResult
from apverify.variants import budget_tracking, important_tracking, mall_tracking, multi_person, robot_tracking
from solvers.baselines import (CoveragePolicy, LookaheadPolicy, MyopicExhaustive, MyopicGreedy,
                               RandomPolicy, RotatePolicy, coverage_matrix, coverage_pomdp,
                               policy_from_result)


def _peaked(n, i, mass=0.6):
    b = np.full(n, (1 - mass) / (n - 1))
    b[i] = mass
    return b


def _expected_rho(model, b, action):
    """Σ_z Pr(z | b, a) ρ(b^{a,z}), with explicit loops."""
    T = np.asarray(model.transition(action), float)
    O = np.asarray(model.observation(action), float)
    pred = b @ T
    total = 0.0
    for z in range(O.shape[1]):
        u = pred * O[:, z]
        p = u.sum()
        if p > 0:
            total += p * float(model.belief_reward.value(u / p))
    return total


# coverage ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("cell", [0, 3, 5])
def test_coverage_picks_the_camera_of_the_max_belief_cell(cell):
    m = ring_tracking(cells=6, k=1)
    assert CoveragePolicy(m)(_peaked(6, cell)) == (cell,)


def test_coverage_picks_the_k_cameras_of_largest_predicted_mass():
    m = ring_tracking(cells=6, k=2, stay=0.9)
    b = np.array([0.05, 0.3, 0.05, 0.05, 0.5, 0.05])
    assert CoveragePolicy(m)(b) == (1, 4)


def test_coverage_rewards_only_important_cells():
    m = important_tracking(cells=6, important="2")
    assert CoveragePolicy(m)(_peaked(6, 4)) == (2,)
    assert CoveragePolicy(m, weights=np.ones(6))(_peaked(6, 4)) == (4,)


def test_coverage_on_budget_model_uses_its_coverage_table():
    m = budget_tracking(cells=4, uses=1)
    b = np.zeros(m.n_states)
    b[2 * 3 + 1] = 1.0  # cell 2, one use left
    assert CoveragePolicy(m)(b) == 3  # action 3 = camera 2
    b = np.zeros(m.n_states)
    b[2 * 3 + 0] = 1.0  # cell 2, no use left: every action observes nothing; ties → null
    assert CoveragePolicy(m)(b) == 0


def test_coverage_matrix_and_pomdp():
    m = ring_tracking(cells=4, k=1, p=0.8)
    C = coverage_matrix(m)
    acts = m.actions()
    assert C.shape == (4, len(acts))
    for j, a in enumerate(acts):
        np.testing.assert_allclose(C[:, j], [0.8 * (s in a) for s in range(4)])
    cp = coverage_pomdp(m)
    np.testing.assert_allclose(cp.R, np.stack([m.T[0] @ C[:, j] for j in range(len(acts))], axis=1))
    assert cp.belief_reward is None


# rotate ------------------------------------------------------------------------------------------
def test_rotate_cycles_through_cameras():
    m = ring_tracking(cells=5, k=1)
    pol = RotatePolicy(m)
    b = m.initial_belief
    assert [pol(b) for _ in range(7)] == [(0,), (1,), (2,), (3,), (4,), (0,), (1,)]
    pol.reset()
    assert pol(b) == (0,)


def test_rotate_blocks_of_k():
    pol = RotatePolicy(ring_tracking(cells=5, k=2))
    seq = [pol() for _ in range(6)]
    assert seq == [(0, 1), (2, 3), (0, 4), (1, 2), (3, 4), (0, 1)]


def test_rotate_robot_keeps_default_movement():
    m = robot_tracking(cells=3, k=1)
    pol = RotatePolicy(m)
    seq = [pol() for _ in range(5)]
    assert seq == [(0, 4), (1, 4), (2, 4), (3, 4), (0, 4)]
    assert all(m.is_feasible(a) for a in seq)


# myopic ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("model", [ring_tracking(cells=5, k=2), robot_tracking(cells=3, k=1),
                                   important_tracking(cells=5, important="1+3"),
                                   budget_tracking(cells=3, uses=2), mall_tracking(k=1)],
                         ids=["ring", "robot", "important", "budget", "mall"])
def test_myopic_exhaustive_maximises_expected_next_reward(model):
    pol = MyopicExhaustive(model)
    rng = np.random.default_rng(1)
    for _ in range(5):
        b = rng.dirichlet(np.ones(model.n_states))
        if hasattr(model, "level_of_state"):  # budget: level known
            b = b * (model.level_of_state == 1)
            b /= b.sum()
        values = [_expected_rho(model, b, a) for a in model.action_list()]
        chosen = pol(b)
        assert _expected_rho(model, b, chosen) == pytest.approx(max(values), abs=1e-10)
        assert chosen == model.action_list()[int(np.argmax(np.asarray(values) >= max(values) - 1e-12))]


def test_myopic_greedy_equals_exhaustive_for_k1_and_follows_algorithm1_for_k2():
    m1 = ring_tracking(cells=5, k=1)
    m2 = ring_tracking(cells=5, k=2)
    rng = np.random.default_rng(2)
    for _ in range(5):
        b = rng.dirichlet(np.ones(5))
        assert MyopicGreedy(m1)(b) == MyopicExhaustive(m1)(b)
        # Algorithm 1 by hand
        G = ()
        for _ in range(2):
            gains = [_expected_rho(m2, b, tuple(sorted(G + (e,)))) if e not in G else -np.inf for e in range(5)]
            G = tuple(sorted(G + (int(np.argmax(gains)),)))
        assert MyopicGreedy(m2)(b) == G


def test_myopic_greedy_on_robot_returns_feasible_actions():
    m = robot_tracking(cells=4, k=2)
    pol = MyopicGreedy(m)
    rng = np.random.default_rng(3)
    B = rng.dirichlet(np.ones(m.n_states), size=6)
    acts = pol.batch(B)
    assert all(m.is_feasible(a) for a in acts)
    assert acts == [pol(b) for b in B]


def test_factored_belief_sums_person_scores():
    m = ring_tracking(cells=5, k=1)
    rng = np.random.default_rng(4)
    F = rng.dirichlet(np.ones(5), size=3)
    pol = MyopicExhaustive(m)
    total = [sum(_expected_rho(m, b, a) for b in F) for a in m.actions()]
    assert pol(F) == m.actions()[int(np.argmax(total))]
    cov = CoveragePolicy(m)
    mass = (F @ m.T[0]).sum(axis=0)
    assert cov(F) == (int(np.argmax(mass)),)


def test_lookahead_on_alpha_vectors():
    m = ring_tracking(cells=3, k=1)
    V = AlphaVectorPolicy(np.eye(3), [(), (), ()])
    pol = LookaheadPolicy(m, value=V)
    b = np.array([0.2, 0.5, 0.3])
    expected = []
    for a in m.actions():
        O = m.observation(a)
        pred = b @ m.T[0]
        expected.append(sum((pred * O[:, z]).max() for z in range(O.shape[1])))
    assert pol(b) == m.actions()[int(np.argmax(expected))]


# random ------------------------------------------------------------------------------------------
def test_random_is_seeded_and_feasible():
    m = ring_tracking(cells=4, k=2)
    p1, p2 = RandomPolicy(m, seed=7), RandomPolicy(m, seed=7)
    s1, s2 = [p1() for _ in range(30)], [p2() for _ in range(30)]
    assert s1 == s2
    assert set(s1) <= set(m.actions()) and len(set(s1)) > 3
    p1.reset(np.random.default_rng(7))
    assert [p1() for _ in range(30)] == s1


# results and registry ----------------------------------------------------------------------------
def test_policy_from_result():
    m = ring_tracking(cells=3, k=1)
    pols = [AlphaVectorPolicy(np.eye(3), [(0,), (1,), (2,)], horizon=t) for t in range(3)]
    res = SolveResult("fake", {"horizon": 2}, policies=pols)
    assert policy_from_result(m, res) is pols[2]
    multi = policy_from_result(multi_person(m, 2), res)
    assert isinstance(multi, LookaheadPolicy) and multi.value is pols[1]
    with pytest.raises(ValueError):
        policy_from_result(m, SolveResult("fake", {"horizon": 1}))


@pytest.mark.parametrize("name,cls", [("myopic", MyopicExhaustive), ("myopic-greedy", MyopicGreedy),
                                      ("rotate", RotatePolicy), ("coverage", CoveragePolicy),
                                      ("random", RandomPolicy)])
def test_baselines_are_registered(name, cls):
    assert registry.get("policy", name) is cls


def test_ties_break_toward_lowest_index():
    m = ring_tracking(cells=4, k=1)
    b = np.full(4, 0.25)
    assert MyopicExhaustive(m)(b) == (0,)
    assert MyopicGreedy(m)(b) == (0,)
    assert CoveragePolicy(m)(b) == (0,)
    assert RotatePolicy(m)(b) == (0,)


def test_baselines_are_policies_the_exact_tree_evaluates():
    """A baseline is an apverify.policy.Policy: the engine evaluates it (V^π ≤ V*), and its value
    equals the naive oracle's on the same policy."""
    from apverify.frameworks import RhoPOMDP
    from apverify.policy import Policy
    from apverify.problems import ring_tracking
    from solvers.baselines import MyopicExhaustive
    from solvers.tree import optimal_value, policy_value
    from tests import naive_tree

    m = ring_tracking(cells=4, k=1)
    pol = MyopicExhaustive(m)
    assert isinstance(pol, Policy) and not pol.uses_history
    v = policy_value(m, pol, t=2)
    assert v <= optimal_value(m, t=2) + 1e-12
    assert abs(v - naive_tree.policy_values(RhoPOMDP(m), pol, [2])[2][0]) < 1e-12
