"""Seeded trajectories (solvers/simulate.py) and the ``apverify simulate`` command."""

import json

import numpy as np
import pytest

from apverify.cli import main
from apverify.problems import ring_tracking
from apverify.results import AlphaVectorPolicy, SolveResult
from apverify.variants import budget_tracking, important_tracking, mall_tracking, multi_person, robot_tracking
from solvers.baselines import CoveragePolicy, MyopicExhaustive, RandomPolicy, RotatePolicy
from solvers.simulate import SimulationResult, simulate, simulate_multi, summary_stats


def _bayes_filter(model, b0, actions, observations):
    """An independent filter: loops over states, no batching."""
    S = model.n_states
    b = np.array(b0, float)
    out = [b]
    for a, z in zip(actions, observations):
        T = np.asarray(model.transition(a), float)
        O = np.asarray(model.observation(a), float)
        nb = np.zeros(S)
        for s2 in range(S):
            nb[s2] = O[s2, z] * sum(b[s] * T[s, s2] for s in range(S))
        b = nb / nb.sum()
        out.append(b)
    return np.array(out)


def test_result_type_and_shapes():
    m = ring_tracking(cells=4, k=1)
    r = simulate(m, MyopicExhaustive(m), episodes=7, steps=5, seed=3, record_beliefs=True)
    assert isinstance(r, SimulationResult) and r.seed == 3 and r.policy == "myopic-exhaustive"
    assert r.states.shape == (7, 6) and r.action_index.shape == (7, 5) and r.observations.shape == (7, 5)
    assert r.belief_reward.shape == (7, 5) and r.correct.shape == (7, 5) and r.belief_max.shape == (7, 6)
    assert r.beliefs.shape == (7, 6, 4) and r.cumulative_reward.shape == (7,)
    s = r.summary()
    assert set(s) >= {"cumulative_reward", "correct_predictions", "prediction_reward"}
    assert s["correct_predictions"]["n"] == 7
    d = r.to_json()
    json.dumps(d)
    assert d["seed"] == 3 and len(d["per_episode"]["cumulative_reward"]) == 7


def test_same_seed_reproduces_and_different_seeds_differ():
    m = ring_tracking(cells=5, k=1)
    for make in (MyopicExhaustive, RandomPolicy):
        a = simulate(m, make(m), episodes=20, steps=15, seed=11)
        b = simulate(m, make(m), episodes=20, steps=15, seed=11)
        c = simulate(m, make(m), episodes=20, steps=15, seed=12)
        np.testing.assert_array_equal(a.states, b.states)
        np.testing.assert_array_equal(a.action_index, b.action_index)
        np.testing.assert_array_equal(a.belief_reward, b.belief_reward)
        assert not np.array_equal(a.states, c.states)


def test_first_step_by_hand():
    # two cells, stay 0.8, camera 0 detects with 0.9 and false-alarms with 0.1
    m = ring_tracking(cells=2, k=1, p=0.9, stay=0.8, false_positive=0.1, mode="exactly")
    pol = RotatePolicy(m, order=[(0,)])
    r = simulate(m, pol, episodes=30, steps=1, seed=0, record_beliefs=True)
    for e in range(30):
        detected = r.observations[e, 0] == 0
        # prediction of (0.5, 0.5) is (0.5, 0.5); posterior ∝ (0.9, 0.1) or (0.1, 0.9)
        expected = [0.9, 0.1] if detected else [0.1, 0.9]
        np.testing.assert_allclose(r.beliefs[e, 1], expected)
        assert r.belief_reward[e, 0] == pytest.approx(0.9 * np.log(0.9) + 0.1 * np.log(0.1))
        assert r.correct[e, 0] == (r.states[e, 1] == (0 if detected else 1))


@pytest.mark.parametrize("model", [ring_tracking(cells=4, k=2, false_positive=0.1), robot_tracking(cells=3),
                                   budget_tracking(cells=3, uses=2), mall_tracking(k=2)],
                         ids=["ring", "robot", "budget", "mall"])
def test_simulated_belief_equals_independent_bayes_filter(model):
    r = simulate(model, MyopicExhaustive(model), episodes=3, steps=6, seed=5, record_beliefs=True)
    for e in range(3):
        ref = _bayes_filter(model, model.initial_belief, r.actions(e), r.observations[e])
        np.testing.assert_allclose(r.beliefs[e], ref, atol=1e-12)
        np.testing.assert_allclose(r.belief_reward[e], model.belief_reward.value(ref[1:]), atol=1e-12)


def test_sampled_states_follow_the_transition():
    # with stay = 1 and a perfect camera everything is determined by s_0
    m = ring_tracking(cells=4, k=4, p=1.0, stay=1.0, mode="exactly")
    r = simulate(m, MyopicExhaustive(m), episodes=50, steps=3, seed=1)
    assert np.all(r.states == r.states[:, :1])
    counts = np.bincount(r.states[:, 0], minlength=4)
    assert counts.min() > 0


def test_perfect_sensors_predict_correctly_every_step():
    m = ring_tracking(cells=5, k=5, p=1.0, mode="exactly")
    r = simulate(m, RotatePolicy(m), episodes=20, steps=30, seed=2)
    assert r.correct.all()
    np.testing.assert_allclose(r.belief_max[:, 1:], 1.0)
    np.testing.assert_allclose(r.belief_reward, 0.0, atol=1e-12)
    assert r.covered.all()


def test_myopic_beats_random_in_correct_predictions():
    m = ring_tracking(cells=8, k=1, p=0.8, stay=0.7)
    myopic = simulate(m, MyopicExhaustive(m), episodes=200, steps=50, seed=0)
    rand = simulate(m, RandomPolicy(m), episodes=200, steps=50, seed=0)
    diff = myopic.correct_predictions.mean() - rand.correct_predictions.mean()
    se = np.hypot(myopic.summary()["correct_predictions"]["stderr"], rand.summary()["correct_predictions"]["stderr"])
    assert diff > 3 * se
    assert myopic.cumulative_reward.mean() > rand.cumulative_reward.mean()


def test_common_random_numbers_lockstep_equals_one_at_a_time():
    m = ring_tracking(cells=5, k=1)

    class Stateful(MyopicExhaustive):
        def reset(self, rng=None):
            pass

    a = simulate(m, MyopicExhaustive(m), episodes=10, steps=10, seed=4)
    b = simulate(m, Stateful(m), episodes=10, steps=10, seed=4)
    assert a.stats["lockstep"] and not b.stats["lockstep"]
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.observations, b.observations)


def test_important_cells_prediction_reward():
    m = important_tracking(cells=5, important="0+2")
    r = simulate(m, CoveragePolicy(m), episodes=10, steps=20, seed=3, record_beliefs=True)
    V = m.belief_reward.vectors
    for e in range(10):
        best = (r.beliefs[e, 1:] @ V.T).argmax(axis=1)
        expected = V[best, r.states[e, 1:]]
        np.testing.assert_array_equal(r.prediction_reward[e], expected)
    # a prediction reward is only earned in an important cell
    assert np.all(r.prediction_reward[~np.isin(r.states[:, 1:], [0, 2])] == 0)


def test_budget_counter_in_trajectories():
    m = budget_tracking(cells=4, uses=3)
    r = simulate(m, RandomPolicy(m), episodes=30, steps=12, seed=8)
    uses = m.uses_of_state[r.states]
    camera = r.action_index > 0
    drop = uses[:, :-1] - uses[:, 1:]
    np.testing.assert_array_equal(drop, (camera & (uses[:, :-1] > 0)).astype(int))
    null = m.n_observations - 1
    np.testing.assert_array_equal(r.observations[drop == 0], null)


def test_multi_person_simulation():
    base = ring_tracking(cells=5, k=2)
    m = multi_person(base, 3)
    r = simulate(m, MyopicExhaustive(m), episodes=8, steps=10, seed=1, record_beliefs=True)
    assert r.people == 3 and r.states.shape == (8, 11, 3) and r.beliefs.shape == (8, 11, 3, 5)
    assert r.correct.shape == (8, 10, 3) and r.correct_predictions.max() <= 30
    for e in range(2):
        for j in range(3):
            ref = _bayes_filter(base, base.initial_belief, r.actions(e), r.observations[e, :, j])
            np.testing.assert_allclose(r.beliefs[e, :, j], ref, atol=1e-12)
    total = base.belief_reward.value(r.beliefs[:, 1:]).sum(axis=-1)
    np.testing.assert_allclose(r.belief_reward, total)
    r2 = simulate_multi(base, MyopicExhaustive(base), people=3, episodes=8, steps=10, seed=1)
    np.testing.assert_array_equal(r2.states, r.states)


def test_solve_result_and_alpha_policy_are_accepted():
    m = ring_tracking(cells=3, k=1)
    pols = [AlphaVectorPolicy(np.eye(3), [(0,), (1,), (2,)], horizon=t) for t in range(2)]
    res = SolveResult("fake", {"horizon": 1}, policies=pols)
    r = simulate(m, res, episodes=5, steps=4, seed=0, record_beliefs=True)
    chosen = np.array([[np.argmax(b) for b in r.beliefs[e, :-1]] for e in range(5)])
    np.testing.assert_array_equal(r.action_index, chosen + 1)  # actions: (), (0,), (1,), (2,)
    simulate(multi_person(m, 2), res, episodes=2, steps=3, seed=0)


def test_bad_policy_action_is_reported():
    m = ring_tracking(cells=3, k=1)
    with pytest.raises(ValueError, match="not an action"):
        simulate(m, lambda b: (0, 1), episodes=1, steps=1)


def test_summary_stats():
    s = summary_stats([1.0, 2.0, 3.0])
    assert s["mean"] == 2.0 and s["std"] == pytest.approx(1.0) and s["stderr"] == pytest.approx(1 / np.sqrt(3))


@pytest.mark.skipif(not __import__("importlib").util.find_spec("solvers.pbvi"), reason="solvers/pbvi.py not landed")
def test_pbvi_policy_simulates():
    from solvers.pbvi import PBVISolver

    m = ring_tracking(cells=5, k=1)
    res = PBVISolver(4, tangents="per-state:3", n_beliefs=40).solve(m)
    r = simulate(m, res, episodes=100, steps=50, seed=0)
    rot = simulate(m, RotatePolicy(m), episodes=100, steps=50, seed=0)
    assert r.correct_predictions.shape == (100,)
    assert r.correct_predictions.mean() > rot.correct_predictions.mean()
    multi = simulate(multi_person(m, 2), res, episodes=5, steps=10, seed=0)
    assert multi.correct.shape == (5, 10, 2)


# command -----------------------------------------------------------------------------------------
def test_cli_simulate_json(capsys):
    code = main(["simulate", "ring:cells=4,k=1", "--policy", "rotate", "--episodes", "5", "--steps", "6",
                 "--seed", "9", "--json"])
    assert code == 0
    d = json.loads(capsys.readouterr().out)
    assert d["seed"] == 9 and d["episodes"] == 5 and d["policy"] == "rotate"
    assert len(d["per_episode"]["correct_predictions"]) == 5


def test_cli_simulate_multi_text(capsys):
    assert main(["simulate", "multi:people=2,cells=4", "--policy", "coverage", "--episodes", "3", "--steps", "4"]) == 0
    out = capsys.readouterr().out
    assert "people" in out and "correct" in out


@pytest.mark.parametrize("argv", [["--policy", "nope"], ["--policy", "myopic", "--episodes", "0"],
                                  ["--policy", "myopic", "--steps", "-1"]])
def test_cli_simulate_bad_input(argv, capsys):
    assert main(["simulate", "ring:cells=3", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("apverify: error:") and err.count("\n") == 1


def test_myopic_spends_the_budget_first():
    # the paper: "myopic planning greedily consumes the budget as quickly as possible"
    m = budget_tracking(cells=10, uses=15)
    r = simulate(m, MyopicExhaustive(m), episodes=4, steps=50, seed=0)
    uses = m.uses_of_state[r.states]
    np.testing.assert_array_equal(uses[:, 15], 0)
    np.testing.assert_array_equal(uses[:, :16], np.tile(np.arange(15, -1, -1), (4, 1)))


def test_zero_steps():
    m = ring_tracking(cells=3, k=1)
    r = simulate(m, MyopicExhaustive(m), episodes=3, steps=0, seed=0)
    assert r.cumulative_reward.tolist() == [0.0, 0.0, 0.0] and r.states.shape == (3, 1)
    assert r.summary()["mean_belief_max"]["mean"] == pytest.approx(1 / 3)


def test_cli_simulate_solver_policy(capsys):
    from apverify import registry

    class FakeSolver:
        def __init__(self, horizon, seed=0, fail=False):
            self.horizon, self.fail = horizon, fail

        def solve(self, model):
            if self.fail:
                raise ValueError("this model is not supported")
            n = model.n_states
            pols = [AlphaVectorPolicy(np.eye(n), [(i,) for i in range(n)], horizon=t)
                    for t in range(self.horizon + 1)]
            return SolveResult("fake", {"horizon": self.horizon}, policies=pols)

    registry.register("solver", "fake-test-solver", FakeSolver)
    try:
        assert main(["simulate", "ring:cells=3,k=1", "--policy", "fake-test-solver", "--solver-horizon", "2",
                     "--episodes", "4", "--steps", "3", "--json"]) == 0
        d = json.loads(capsys.readouterr().out)
        assert d["solver"]["params"] == {"horizon": 2, "seed": 0}
        assert main(["simulate", "ring:cells=3,k=1", "--policy", "fake-test-solver",
                     "--solver-option", "fail=true"]) == 2
        assert "not supported" in capsys.readouterr().err
        assert main(["simulate", "ring:cells=3", "--policy", "fake-test-solver", "--solver-option", "x"]) == 2
    finally:
        registry._extra["solver"].pop("fake-test-solver", None)
