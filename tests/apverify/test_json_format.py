"""The apverify/model@1 JSON format: schema, exact round trips, errors."""

import json

import numpy as np
import pytest
from hypothesis import given

from apverify.errors import FormatError
from apverify.formats.json_model import model_from_json, model_to_json, read_json_model, schema
from apverify.model import ActivePerceptionPOMDP, POMDP
from apverify.problems import ring_tracking, xor_sensors
from apverify.rewards import PWLCReward
from apverify.strategies import active_perception_pomdps, pomdps


def same_model(a, b):
    assert type(a) is type(b)
    assert a.discount == b.discount and a.states == b.states and a.name == b.name
    assert np.array_equal(a.initial_belief, b.initial_belief)
    assert a.belief_reward == b.belief_reward
    if isinstance(a, POMDP):
        for f in ("T", "O", "R"):
            x, y = getattr(a, f), getattr(b, f)
            assert x.dtype == y.dtype and np.array_equal(x, y), f
        assert a.actions == b.actions and a.observations == b.observations
    else:
        assert np.array_equal(a.T, b.T) and a.budget == b.budget and a.budget_mode == b.budget_mode
        assert all(np.array_equal(x, y) for x, y in zip(a.sensors, b.sensors))
        assert a.sensor_names == b.sensor_names and a.movement_names == b.movement_names
        assert (a.joint_observation is None) == (b.joint_observation is None)


def roundtrip(model):
    text = json.dumps(model_to_json(model))
    return model_from_json(json.loads(text))


@given(pomdps())
def test_any_pomdp_survives_the_json_round_trip(model):
    same_model(model, roundtrip(model))


@given(active_perception_pomdps())
def test_any_active_model_survives_the_json_round_trip(model):
    same_model(model, roundtrip(model))


@given(active_perception_pomdps(exact=True, max_states=3))
def test_exact_models_round_trip_as_fractions(model):
    back = roundtrip(model)
    assert back.exact
    same_model(model, back)


def test_correlated_and_mobile_models_round_trip(tmp_path):
    x = xor_sensors(states=2)
    same_model(x, roundtrip(x))
    assert np.array_equal(roundtrip(x).joint_observation, x.joint_observation)
    T = np.stack([np.eye(2), np.eye(2)[::-1]])
    robot = ActivePerceptionPOMDP(T, [np.array([[0.9, 0.1], [0.1, 0.9]])], budget=1,
                                  movement_names=["stay", "swap"], default_movement=1,
                                  belief_reward=PWLCReward(np.eye(2)))
    back = roundtrip(robot)
    same_model(robot, back)
    assert back.default_movement == 1
    path = tmp_path / "ring.json"
    from apverify.formats.json_model import write_json_model
    write_json_model(ring_tracking(cells=4, k=2), path)
    same_model(ring_tracking(cells=4, k=2), read_json_model(path))


def test_schema_rejects_with_the_location():
    d = model_to_json(ring_tracking(cells=3, k=1))
    d["budget"] = -1
    with pytest.raises(FormatError, match="budget"):
        model_from_json(d, source="x.json")
    d = model_to_json(ring_tracking(cells=3, k=1))
    del d["sensors"]
    with pytest.raises(FormatError, match="sensors"):
        model_from_json(d)
    with pytest.raises(FormatError, match="apverify/model@1"):
        model_from_json({"format": "other"})


def test_schema_is_a_valid_draft_2020_12_schema():
    import jsonschema
    jsonschema.Draft202012Validator.check_schema(schema())
