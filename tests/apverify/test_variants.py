"""Generators of the experiment variants (apverify/variants.py)."""

from math import comb

import numpy as np
import pytest

from apverify.errors import UsageError
from apverify.model import ActivePerceptionPOMDP, POMDP
from apverify.problems import GENERATORS, from_spec
from apverify.rewards import NegativeEntropy, PWLCReward, reward_from_json
from apverify.variants import (MarginalNegativeEntropy, MultiPersonModel, budget_tracking,
                               important_tracking, mall_tracking, multi_person, parse_cells,
                               robot_tracking)

SPECS = ["budget:cells=4,uses=3", "budget:cells=5,uses=2,k=2", "important:cells=6,important=0+3",
         "robot:cells=4", "robot:cells=3,k=2", "mall", "mall:k=2,seed=3", "multi:people=3,cells=4",
         "multi:people=2,cells=5,important=1+2"]


def _matrices(model):
    """Every (transition, observation) pair of the model, as floats."""
    return [(np.asarray(model.transition(a), float), np.asarray(model.observation(a), float))
            for a in model.action_list()]


@pytest.mark.parametrize("spec", SPECS)
def test_generator_builds_valid_model(spec):
    model = from_spec(spec)
    assert spec.split(":")[0] in GENERATORS
    for T, O in _matrices(model):
        assert T.shape == (model.n_states, model.n_states)
        np.testing.assert_allclose(T.sum(axis=1), 1.0, atol=1e-12)
        np.testing.assert_allclose(O.sum(axis=1), 1.0, atol=1e-12)
        assert (T >= 0).all() and (O >= 0).all()
    np.testing.assert_allclose(np.sum(model.initial_belief), 1.0)
    if isinstance(model, ActivePerceptionPOMDP):
        for o in model.sensors:
            np.testing.assert_allclose(np.asarray(o).sum(axis=1), 1.0, atol=1e-12)
        model.to_pomdp()  # the flat model validates too
    assert np.isfinite(model.belief_reward.value(np.asarray(model.initial_belief, float)))


# budget ------------------------------------------------------------------------------------------
def test_budget_sizes():
    m = budget_tracking(cells=10, uses=15)
    assert isinstance(m, POMDP)
    # cells · (uses + 2): levels 0..uses plus "denied" (see the docstring: an observation depends
    # on s' only, so a refused use must land in a level of its own)
    assert m.n_states == 10 * 17
    assert m.n_actions == 1 + 10 and m.actions[0] == "null"
    assert m.n_observations == 3
    m2 = budget_tracking(cells=5, uses=2, k=2)
    assert m2.n_states == 5 * 4 and m2.n_actions == 1 + comb(5, 2) and m2.n_observations == 5


def test_budget_counter_decreases_only_when_cameras_are_used():
    m = budget_tracking(cells=4, uses=3)
    uses, level = m.uses_of_state, m.level_of_state
    denied = 3 + 1
    for a in range(m.n_actions):
        src, dst = np.nonzero(m.T[a])
        for s, t in zip(src, dst):
            if a == 0:  # null: uses never change
                assert uses[t] == uses[s]
            elif uses[s] > 0 and level[s] != denied:
                assert uses[t] == uses[s] - 1 and level[t] != denied
            else:
                assert uses[t] == 0 and level[t] == denied


def test_budget_observations_null_unless_a_camera_is_used_with_budget_left():
    m = budget_tracking(cells=4, uses=2, p=1.0)
    null = m.n_observations - 1
    np.testing.assert_array_equal(m.O[0, :, null], 1.0)
    denied = m.level_of_state == 3
    for a in range(1, m.n_actions):
        np.testing.assert_array_equal(m.O[a, denied, null], 1.0)
        np.testing.assert_array_equal(m.O[a, ~denied, null], 0.0)
        cam = a - 1  # action a watches cell a-1
        detect = m.O[a, ~denied, 0]
        np.testing.assert_array_equal(detect, (m.feature_of_state[~denied] == cam).astype(float))


def test_budget_exhausts_after_exactly_uses_camera_steps():
    m = budget_tracking(cells=3, uses=2, p=1.0, stay=1.0)
    b = m.initial_belief.copy()
    informative = []
    for _ in range(4):  # four camera steps with camera 0
        b = b @ m.T[1]
        obs_prob = b @ m.O[1]
        informative.append(obs_prob[-1] < 1.0)
    assert informative == [True, True, False, False]


def test_marginal_negative_entropy_is_cell_entropy_and_convex():
    m = budget_tracking(cells=3, uses=1)
    rho = m.belief_reward
    assert isinstance(rho, MarginalNegativeEntropy)
    rng = np.random.default_rng(0)
    B = rng.dirichlet(np.ones(m.n_states), size=50)
    marg = B.reshape(50, 3, -1).sum(axis=2)
    np.testing.assert_allclose(rho.value(B), NegativeEntropy().value(marg))
    C = rng.dirichlet(np.ones(m.n_states), size=50)
    lam = rng.random((50, 1))
    assert np.all(rho.value(lam * B + (1 - lam) * C) <= lam[:, 0] * rho.value(B) + (1 - lam[:, 0]) * rho.value(C) + 1e-12)
    # lifted tangent ln m_c(cell(s)) supports ρ: below everywhere, equal at c
    c = B[0]
    alpha = rho.lift(np.log(rho.marginal(c))[None])[0]
    assert np.all(C @ alpha <= rho.value(C) + 1e-12)
    assert c @ alpha == pytest.approx(rho.value(c))
    assert reward_from_json(rho.to_json()) == rho


def test_marginal_negative_entropy_gradient_matches_finite_differences():
    rho = MarginalNegativeEntropy([0, 0, 1, 2, 2])
    b = np.array([0.1, 0.2, 0.3, 0.15, 0.25])
    g = rho.gradient(b)
    eps = 1e-6
    fd = [(rho.value(b + eps * e) - rho.value(b - eps * e)) / (2 * eps) for e in np.eye(5)]
    np.testing.assert_allclose(g, fd, rtol=1e-6)


# important cells ---------------------------------------------------------------------------------
def test_important_reward_has_unit_vectors_for_important_cells_and_zero():
    m = important_tracking(cells=5, important="3+1")
    assert m.important_cells == (1, 3)
    assert isinstance(m.belief_reward, PWLCReward)
    np.testing.assert_array_equal(m.belief_reward.vectors, [[0, 1, 0, 0, 0], [0, 0, 0, 1, 0], [0, 0, 0, 0, 0]])
    b = np.array([0.5, 0.2, 0.1, 0.15, 0.05])
    assert m.belief_reward.value(b) == pytest.approx(0.2)
    np.testing.assert_array_equal(m.coverage_weights, [0, 1, 0, 1, 0])
    assert from_spec("important:cells=5,important=1;3").important_cells == (1, 3)


@pytest.mark.parametrize("text", ["", "x", "0+7"])
def test_important_cells_are_validated(text):
    with pytest.raises(UsageError):
        parse_cells(text, 5)


# robot -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("cells", [3, 5])
def test_robot_sizes_and_dynamics(cells):
    m = robot_tracking(cells=cells)
    assert m.n_states == cells ** 2 and m.n_movements == 3 and m.T.shape == (3, cells ** 2, cells ** 2)
    assert m.n_sensors == cells + 1 and m.sensor_names[-1] == "robot"
    person, robot = m.feature_of_state, m.robot_of_state
    for mi, d in enumerate((0, 1, -1)):
        src, dst = np.nonzero(m.T[mi])
        np.testing.assert_array_equal(robot[dst], (robot[src] + d) % cells)
    for s in range(m.n_states):  # the person follows the ring whatever the robot does
        np.testing.assert_allclose(m.T[0][s].reshape(cells, cells).sum(1), m.T[1][s].reshape(cells, cells).sum(1))
    cam2 = np.asarray(m.sensors[2])
    np.testing.assert_allclose(cam2[:, 0], np.where(person == 2, 0.75, 0.0))
    rob = np.asarray(m.sensors[-1])
    np.testing.assert_allclose(rob[:, 0], np.where(person == robot, 0.9, 0.0))
    b0 = m.initial_belief
    assert np.all(b0[robot != 0] == 0) and b0.sum() == pytest.approx(1.0)
    assert all(m.is_feasible(a) for a in m.actions())


# mall --------------------------------------------------------------------------------------------
def test_mall_sizes_coverage_and_overlap():
    m = mall_tracking()
    assert m.n_states == 21 and m.n_sensors == 13 and m.states[-1] == "left"
    covered = np.zeros(20, int)
    for i, cells in enumerate(m.camera_cells):
        o = np.asarray(m.sensors[i])
        assert o.shape == (21, len(cells) + 1)
        assert np.all(o[20, :-1] == 0)  # nobody is seen once they left
        outside = np.setdiff1d(np.arange(21), cells)
        np.testing.assert_array_equal(o[outside, -1], 1.0)
        np.testing.assert_allclose(o[list(cells), -1], 0.1)
        covered[list(cells)] += 1
    assert covered.min() >= 1 and covered.max() >= 2
    T = m.T[0]
    assert T[20, 20] < 1 and T[list(m.entrance_cells), 20].min() > 0
    assert m.initial_belief[20] == 0


def test_mall_noise_concentrates_on_the_true_cell():
    m = mall_tracking(noise=0.2)
    for i, cells in enumerate(m.camera_cells):
        o = np.asarray(m.sensors[i])
        for j, c in enumerate(cells):
            assert np.argmax(o[c, :-1]) == j


def test_mall_is_seeded():
    a, b, c = mall_tracking(seed=1), mall_tracking(seed=1), mall_tracking(seed=2)
    np.testing.assert_array_equal(a.T, b.T)
    assert a.camera_cells == b.camera_cells
    assert not np.array_equal(a.T, c.T)


# multi -------------------------------------------------------------------------------------------
def test_multi_person_model_is_the_single_person_model_plus_people():
    m = from_spec("multi:people=3,cells=4")
    assert isinstance(m, MultiPersonModel) and isinstance(m, ActivePerceptionPOMDP)
    assert m.people == 3 and m.n_states == 4 and m.base.n_states == 4
    B = m.factored_initial_belief()
    assert B.shape == (3, 4)
    rng = np.random.default_rng(0)
    beliefs = rng.dirichlet(np.ones(4), size=3)
    J = m.joint_belief(beliefs)
    assert J.shape == (64,) and J.sum() == pytest.approx(1.0)
    assert J[m.joint_state_index((1, 2, 3))] == pytest.approx(beliefs[0, 1] * beliefs[1, 2] * beliefs[2, 3])
    assert m.factored_reward(beliefs) == pytest.approx(NegativeEntropy().value(beliefs).sum())
    s = m.sample_initial_state(seed=5)
    assert len(s) == 3 and s == m.sample_initial_state(seed=5)
    with pytest.raises(UsageError):
        multi_person(budget_tracking(cells=3, uses=1), 2)
    with pytest.raises(UsageError):
        multi_person(m.base, 0)


def test_multi_important_uses_important_reward():
    m = from_spec("multi:people=2,cells=5,important=0+4")
    assert m.important_cells == (0, 4) and isinstance(m.belief_reward, PWLCReward)


def test_a_multi_person_model_is_a_model_that_unwraps_to_itself():
    from apverify.model import Model
    from apverify.variants import multi_tracking

    m = multi_tracking(people=2, cells=4, k=1)
    assert isinstance(m, Model) and m.unwrap() is m
    np.testing.assert_array_equal(m.transition(m.action_list()[0]), m.base.transition(m.base.action_list()[0]))
    assert m.base.unwrap() is m.base and m.base is not m
