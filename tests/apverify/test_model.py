"""Validation and structure of POMDP and ActivePerceptionPOMDP."""

import itertools
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, strategies as st

from apverify.model import ActivePerceptionPOMDP, ModelError, POMDP
from apverify.problems import ring_tracking, xor_sensors
from apverify.strategies import active_perception_pomdps, pomdps


def tiger(**kw):
    T = np.array([np.eye(2), np.full((2, 2), 0.5), np.full((2, 2), 0.5)])
    O = np.array([[[0.85, 0.15], [0.15, 0.85]], np.full((2, 2), 0.5), np.full((2, 2), 0.5)])
    R = np.array([[-1.0, -100.0, 10.0], [-1.0, 10.0, -100.0]])
    return POMDP(T, O, R, discount=0.95, **kw)


def test_tiger_sizes_and_defaults():
    m = tiger()
    assert (m.n_states, m.n_actions, m.n_observations) == (2, 3, 2)
    np.testing.assert_array_equal(m.initial_belief, [0.5, 0.5])
    assert m.states == ["0", "1"] and not m.exact


@pytest.mark.parametrize("field,mutate,index", [
    ("T", lambda T, O, R: (T.__setitem__((1, 0, 0), 0.7), (T, O, R))[1], (1, 0, None)),
    ("O", lambda T, O, R: (O.__setitem__((0, 1, 1), 0.5), (T, O, R))[1], (0, 1, None)),
    ("T", lambda T, O, R: (T.__setitem__((2, 1, 0), np.nan), (T, O, R))[1], (2, 1, 0)),
    ("O", lambda T, O, R: (O.__setitem__((2, 0, 0), -0.5), O.__setitem__((2, 0, 1), 1.5), (T, O, R))[2], (2, 0, 0)),
    ("R", lambda T, O, R: (R.__setitem__((1, 2), np.inf), (T, O, R))[1], (1, 2)),
])
def test_corruption_names_field_and_index(field, mutate, index):
    m = tiger()
    T, O, R = mutate(m.T.copy(), m.O.copy(), m.R.copy())
    with pytest.raises(ModelError) as err:
        POMDP(T, O, R, discount=0.95)
    assert err.value.field == field and err.value.index == index
    assert field in str(err.value) and "expected" in str(err.value) and "found" in str(err.value)


@pytest.mark.parametrize("kwargs,field", [
    (dict(discount=0.0), "discount"), (dict(discount=1.5), "discount"), (dict(discount="x"), "discount"),
    (dict(discount=0.9, initial_belief=[0.2, 0.2]), "initial_belief"),
    (dict(discount=0.9, initial_belief=[0.5, 0.5, 0.1]), "initial_belief"),
    (dict(discount=0.9, states=["a", "a"]), "states"), (dict(discount=0.9, actions=["x"]), "actions"),
])
def test_bad_scalars_and_names(kwargs, field):
    m = tiger()
    with pytest.raises(ModelError) as err:
        POMDP(m.T, m.O, m.R, **kwargs)
    assert err.value.field == field


def test_row_sum_tolerance_is_a_parameter():
    m = tiger()
    T = m.T.copy()
    T[0, 0] = [1.0 + 1e-4, 0.0]
    with pytest.raises(ModelError):
        POMDP(T, m.O, m.R, discount=0.95)
    assert POMDP(T, m.O, m.R, discount=0.95, atol=1e-3).T[0, 0, 0] == 1.0 + 1e-4


def test_exact_model_keeps_fractions_and_demands_exact_sums():
    h = Fraction(1, 2)
    T = [[[h, h], [Fraction(1, 3), Fraction(2, 3)]]]
    O = [[[Fraction(1)], [Fraction(1)]]]
    m = POMDP(T, O, discount=Fraction(9, 10))
    assert m.exact and m.T.dtype == object and m.R[0, 0] == 0
    bad = [[[h, Fraction(1, 3)], [Fraction(1, 3), Fraction(2, 3)]]]
    with pytest.raises(ModelError) as err:
        POMDP(bad, O, discount=Fraction(9, 10))
    assert err.value.index == (0, 0, None) and "5/6" in str(err.value)


def test_ring_actions_counts_and_order():
    at_most = ring_tracking(cells=5, k=2, p=0.7)
    exactly = ring_tracking(cells=5, k=2, p=0.7, mode="exactly")
    # the paper's A = {a : |a| <= K} includes the empty set: 1 + 5 + 10
    assert at_most.n_actions == 16 and exactly.n_actions == 10
    assert at_most.actions()[:7] == [(), (0,), (1,), (2,), (3,), (4,), (0, 1)]
    assert all(len(a) == 2 for a in exactly.actions())
    assert all(list(a) == sorted(a) for a in at_most.actions())


def test_joint_observation_of_factored_sensors_is_the_product():
    m = ring_tracking(cells=4, k=2, p=0.8, false_positive=0.1)
    O = m.observation_matrix((1, 3))
    for (i, z1), (j, z2) in itertools.product(enumerate([0, 1]), repeat=2):
        col = 2 * z1 + z2
        np.testing.assert_allclose(O[:, col], m.sensors[1][:, z1] * m.sensors[3][:, z2])
    assert m.observation_labels((1, 3)) == [(0, 0), (0, 1), (1, 0), (1, 1)]
    np.testing.assert_array_equal(m.observation_matrix(()), np.ones((4, 1)))


def test_flattened_pomdp_pads_observations():
    m = ring_tracking(cells=3, k=2)
    flat = m.to_pomdp()
    assert flat.n_actions == m.n_actions == 7 and flat.n_observations == 4
    k = m.actions().index((0,))
    np.testing.assert_allclose(flat.O[k, :, :2], m.sensors[0])
    assert np.all(flat.O[k, :, 2:] == 0) and flat.actions[k] == "cam0"


def test_xor_sensors_fail_conditional_independence():
    ok, reason = xor_sensors().is_conditionally_independent()
    assert not ok and "differs" in reason
    assert ring_tracking(cells=3, k=1).is_conditionally_independent()[0]


def test_joint_table_equal_to_product_is_recognised():
    m = ring_tracking(cells=3, k=2, p=0.6)
    J = m.observation_matrix((0, 1, 2)).reshape(3, 2, 2, 2)
    j = ActivePerceptionPOMDP(m.T[0], joint_observation=J, budget=2)
    assert j.is_conditionally_independent()[0]
    for a in m.actions():
        np.testing.assert_allclose(j.observation_matrix(a), m.observation_matrix(a))


def test_movement_actions_form_a_partition_matroid():
    T = np.stack([np.eye(2), np.eye(2)[::-1]])
    sensors = [np.array([[0.9, 0.1], [0.2, 0.8]])] * 2
    m = ActivePerceptionPOMDP(T, sensors, budget=1, movement_names=["stay", "swap"])
    assert m.n_elements == 4 and m.n_actions == 2 * 3
    assert all(sum(e >= 2 for e in a) == 1 for a in m.actions())
    np.testing.assert_array_equal(m.transition((0, 3)), np.eye(2)[::-1])
    np.testing.assert_array_equal(m.transition((0,)), np.eye(2))  # default movement
    assert not m.is_feasible((0, 1, 2)) and not m.is_feasible((0, 2, 3)) and m.is_feasible((1, 2))
    with pytest.raises(ModelError):
        m.split((2, 3))


@pytest.mark.parametrize("kwargs,field", [
    (dict(budget=4), "budget"), (dict(budget=-1), "budget"), (dict(budget=1.5), "budget"),
    (dict(budget=1, budget_mode="some"), "budget_mode"),
    (dict(budget=1, sensor_names=["a"]), "sensor_names"),
])
def test_active_perception_validation(kwargs, field):
    m = ring_tracking(cells=3, k=1)
    with pytest.raises(ModelError) as err:
        ActivePerceptionPOMDP(m.T[0], m.sensors, **kwargs)
    assert err.value.field == field


def test_bad_sensor_row_is_named():
    m = ring_tracking(cells=3, k=1)
    sensors = [s.copy() for s in m.sensors]
    sensors[2][1] = [0.3, 0.3]
    with pytest.raises(ModelError) as err:
        ActivePerceptionPOMDP(m.T[0], sensors, budget=1)
    assert err.value.field == "sensors[2]" and err.value.index == (1, None)


@given(pomdps(), st.data())
def test_corrupting_any_row_of_a_valid_model_is_reported(model, data):
    field = data.draw(st.sampled_from(["T", "O"]))
    arr = getattr(model, field).copy()
    idx = tuple(data.draw(st.integers(0, n - 1)) for n in arr.shape[:2])
    arr[idx] = arr[idx] * 0.5 if arr[idx].sum() else arr[idx] + 1.0
    arr[idx + (0,)] += 0.25
    kw = dict(T=model.T, O=model.O)
    kw[field] = arr
    with pytest.raises(ModelError) as err:
        POMDP(kw["T"], kw["O"], model.R, discount=model.discount)
    assert err.value.field == field and err.value.index[:2] == idx


@given(active_perception_pomdps())
def test_generated_active_models_flatten_to_valid_pomdps(model):
    flat = model.to_pomdp()
    assert flat.n_actions == len(model.actions())
    np.testing.assert_allclose(flat.O.sum(axis=2), 1.0)


def test_exact_models_default_to_an_exact_uniform_belief():
    h = Fraction(1, 2)
    m = ActivePerceptionPOMDP([[h, h], [h, h]], [[[Fraction(1), Fraction(0)], [Fraction(0), Fraction(1)]]], budget=1)
    assert list(m.initial_belief) == [h, h] and m.initial_belief.dtype == object
    p = POMDP([[[h, h], [h, h]]], [[[Fraction(1)], [Fraction(1)]]], discount=h)
    assert all(isinstance(x, Fraction) for x in p.initial_belief)
