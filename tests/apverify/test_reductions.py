"""ρPOMDP ↔ POMDP-IR: reductions, policy translation, exact evaluation, decomposed maximisation.

The core tests are differential: the value of a ρPOMDP and of its reduced POMDP-IR are computed
on the belief tree through different reward paths (ρ(b) = max_α b·α on one side, the policy's own
prediction action or the joint maximisation over A_n × A_p on the other) and must be *equal* in
Fraction arithmetic.
"""

from __future__ import annotations

import json
import math
from fractions import Fraction as F

import numpy as np
import pytest

from apverify.cli import main
from apverify.policy import belief_history_policy, random_belief_policy, random_history_policy, table_policy
from apverify.frameworks import POMDPIR, RhoPOMDP, approximation_error, tangent_points, tangent_set_from_spec
from apverify.io import load_model
from apverify.problems import ring_tracking
from apverify.reductions import (reduce_ir_to_rho, reduce_policy_ir_to_rho, reduce_policy_rho_to_ir,
                                 reduce_rho_to_ir)
from apverify.rewards import NegativeEntropy, PWLCReward
from solvers.tree import optimal_values, policy_values
from tests.apverify._framework_cases import exact_ring, fr, optimal_value, rational_tangents, tiger_like, unit_vectors


# -- cases -----------------------------------------------------------------------------------------------

HORIZONS = [1, 2, 3, 4]
#: (cells, K, tangents per state, max horizon) — within the fast budget; bigger ones are slow.
RING_CASES = [(3, 1, 1, 4), (3, 2, 4, 4), (4, 1, 2, 4), (4, 2, 3, 3), (5, 1, 3, 4), (5, 2, 1, 2), (5, 2, 2, 3)]
RING_SLOW = [(4, 2, 2, 4), (5, 2, 4, 4)]


def ring_case(cells, k, per_state):
    return RhoPOMDP(exact_ring(cells, k), rational_tangents(cells, per_state))


# -- Theorem 1: ρPOMDP → POMDP-IR, exact -------------------------------------------------------------

def assert_theorem1_exact(rp: RhoPOMDP, horizons, n_policies=2, seed=0):
    assert rp.exact
    ir = reduce_rho_to_ir(rp)
    assert ir.n_predictions == rp.gamma_rho.shape[0]
    v_rho = optimal_values(rp, horizons)
    v_ir_joint = optimal_values(ir, horizons, method="naive")
    v_ir_dec = optimal_values(ir, horizons, method="decomposed")
    for t in horizons:
        assert isinstance(v_rho[t][0], F)
        assert v_rho[t][0] == v_ir_joint[t][0] == v_ir_dec[t][0]
    for i in range(n_policies):
        pi = random_history_policy(rp.action_list(), seed + i)
        a = policy_values(rp, pi, horizons)
        b = policy_values(ir, reduce_policy_rho_to_ir(pi, ir), horizons)
        for t in horizons:
            assert a[t][0] == b[t][0], (t, pi)
    pi = random_belief_policy(rp.action_list(), rp.n_states, seed)
    a = policy_values(rp, pi, horizons)
    b = policy_values(ir, reduce_policy_rho_to_ir(pi, ir), horizons)
    assert all(a[t][0] == b[t][0] for t in horizons)


@pytest.mark.parametrize("cells,k,per_state,h", RING_CASES)
def test_theorem1_exact_on_the_ring(cells, k, per_state, h):
    assert_theorem1_exact(ring_case(cells, k, per_state), list(range(1, h + 1)))


@pytest.mark.slow
@pytest.mark.parametrize("cells,k,per_state,h", RING_SLOW)
def test_theorem1_exact_on_the_ring_slow(cells, k, per_state, h):
    assert_theorem1_exact(ring_case(cells, k, per_state), list(range(1, h + 1)))


@pytest.mark.parametrize("hybrid", [False, True])
@pytest.mark.parametrize("gamma", ["tangents-1", "tangents-4", "units"])
def test_theorem1_exact_on_tiger_like_models(hybrid, gamma):
    rho = unit_vectors(2) if gamma == "units" else rational_tangents(2, int(gamma[-1]))
    assert_theorem1_exact(RhoPOMDP(tiger_like(hybrid), rho), HORIZONS, n_policies=3)


def test_theorem1_from_sampled_roots_and_a_table_policy():
    rp = RhoPOMDP(tiger_like(), rational_tangents(2, 2))
    ir = reduce_rho_to_ir(rp)
    roots = fr([[F(1, 2), F(1, 2)], [F(1, 10), F(9, 10)], [1, 0]])
    listen, peek, reset = 0, 1, 2  # a POMDP's action labels are indices (names are accepted too)
    table = {(): "listen", ((listen, 0),): reset, ((listen, 1),): "peek"}
    pi = table_policy(table, default=listen)
    a = policy_values(rp, pi, [1, 2, 3], beliefs=roots)
    b = policy_values(ir, reduce_policy_rho_to_ir(pi, ir), [1, 2, 3], beliefs=roots)
    for t in (1, 2, 3):
        assert list(a[t]) == list(b[t])


# -- Theorem 2: POMDP-IR → ρPOMDP, exact ---------------------------------------------------------------

def random_ir(model, n_predictions, seed):
    rng = np.random.default_rng(seed)
    Rp = fr([[F(int(x), 10) for x in row] for row in rng.integers(-10, 11, size=(model.n_states, n_predictions))])
    return POMDPIR(model, Rp)


def myopic_ir_policy(ir, seed):
    normal = random_history_policy(ir.action_list(), seed)
    return belief_history_policy(lambda b, h: (normal(b, h), int(ir.best_prediction(b))))


@pytest.mark.parametrize("cells,k,h", [(3, 1, 4), (4, 2, 3), (5, 1, 3), (5, 2, 2)])
@pytest.mark.parametrize("predictions", ["states", "random"])
def test_theorem2_exact_on_the_ring(cells, k, h, predictions):
    m = exact_ring(cells, k)
    ir = POMDPIR(m, fr(np.eye(cells, dtype=int).tolist())) if predictions == "states" else random_ir(m, 3, cells)
    rp = reduce_ir_to_rho(ir)
    hs = list(range(1, h + 1))
    assert all(a == b for t in hs for a, b in zip(optimal_values(rp, hs)[t], optimal_values(ir, hs, method="naive")[t]))
    for seed in range(2):
        pi_ir = myopic_ir_policy(ir, seed)
        a = policy_values(ir, pi_ir, hs)
        b = policy_values(rp, reduce_policy_ir_to_rho(pi_ir), hs)
        assert all(a[t][0] == b[t][0] for t in hs)


def test_theorem2_needs_myopic_predictions():
    """The condition on a_p matters: a fixed non-myopic prediction loses value (negative control)."""
    ir = POMDPIR(tiger_like(), fr([[1, 0], [0, 1]]))
    rp = reduce_ir_to_rho(ir)
    pi_ir = belief_history_policy(lambda b, h: ("listen", 0))  # always predicts state 0, b0 = (2/5, 3/5)
    a = policy_values(ir, pi_ir, [1, 2])
    b = policy_values(rp, reduce_policy_ir_to_rho(pi_ir), [1, 2])
    assert b[1][0] - a[1][0] == F(1, 5)  # max(2/5, 3/5) − 2/5 at the root
    assert b[2][0] > a[2][0]


# -- float mode and the paper's example -----------------------------------------------------------

def test_float_mode_with_true_tangents_matches_and_gap_within_eta_bound():
    m = ring_tracking(4, 1)
    ent = RhoPOMDP(m)
    gamma = tangent_set_from_spec("per-state:3", 4)
    assert np.allclose(gamma.vectors, np.log(tangent_points(4, 3)))
    rt = ent.with_reward(gamma)
    ir = reduce_rho_to_ir(rt)
    hs = [1, 2, 3]
    a, b = optimal_values(rt, hs), optimal_values(ir, hs, method="naive")
    assert all(abs(a[t][0] - b[t][0]) <= 1e-9 for t in hs)
    eta, source = approximation_error(ent.rho, gamma)
    assert eta > 0 and source
    e = optimal_values(ent, hs)
    for t in hs:
        gap = abs(e[t][0] - b[t][0])
        assert 0 < gap <= eta * sum(0.99 ** k for k in range(t + 1)) + 1e-12


def test_paper_example_tangents_at_03_and_07():
    """Eq. (ex): the paper prints −0.35 / −1.21; ln 0.7 = −0.3567 and ln 0.3 = −1.2040."""
    pts = np.array([[0.3, 0.7], [0.7, 0.3]])
    ir = reduce_rho_to_ir(RhoPOMDP(tiger_like().to_float(), PWLCReward(np.log(pts), pts)))
    R = ir.prediction_rewards
    assert R.shape == (2, 2)
    assert math.isclose(R[0, 1], math.log(0.7)) and math.isclose(R[1, 0], math.log(0.7))
    assert math.isclose(R[0, 0], math.log(0.3)) and math.isclose(R[1, 1], math.log(0.3))
    assert round(R[0, 1], 2) == -0.36 and round(R[0, 0], 2) == -1.20  # not the printed −0.35 / −1.21


# -- policies and translation ----------------------------------------------------------------------

def test_policy_translation_breaks_ties_to_the_lowest_index():
    ir = POMDPIR(tiger_like(), fr([[1, 0, 1], [0, 1, 0]]))
    pi = reduce_policy_rho_to_ir(lambda b: "peek", ir)
    assert pi(fr([F(1, 2), F(1, 2)])) == ("peek", 0)
    assert pi(fr([F(1, 3), F(2, 3)])) == ("peek", 1)
    assert pi(fr([F(2, 3), F(1, 3)])) == ("peek", 0)
    assert reduce_policy_ir_to_rho(pi)(fr([F(1, 3), F(2, 3)])) == "peek"


# -- guards ----------------------------------------------------------------------------------------

def test_rho_to_ir_needs_pwlc_rho():
    with pytest.raises(ValueError, match="not PWLC"):
        reduce_rho_to_ir(RhoPOMDP(ring_tracking(3, 1)))
    assert isinstance(RhoPOMDP(ring_tracking(3, 1)).rho, NegativeEntropy)


# -- apverify reduce -------------------------------------------------------------------------------

def test_reduce_command(tmp_path, capsys):
    out = tmp_path / "ir.pomdp"
    assert main(["reduce", "ring:cells=3,k=1", "--to", "ir", str(out)]) == 2
    assert "--tangents per-state" in capsys.readouterr().err
    assert main(["reduce", "ring:cells=3,k=1", "--to", "ir", str(out), "--tangents", "per-state:2", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["joint_actions"] == 24 and info["prediction_actions"] == 6
    assert load_model(out).n_actions == 24
    back = tmp_path / "rho.json"
    assert main(["reduce", str(out), "--to", "rho", str(back)]) == 0
    rho_model = load_model(back)
    assert rho_model.belief_reward.n_vectors == 6 and rho_model.n_actions == 4
    assert main(["reduce", str(out), "--to", "rho", str(tmp_path / "rho.pomdp")]) == 2
    assert "no belief rewards" in capsys.readouterr().err
    # the rhoPOMDP read back has the entropy model's tangent values
    ent = RhoPOMDP(ring_tracking(3, 1)).with_reward(tangent_set_from_spec("per-state:2", 3))
    assert abs(optimal_value(rho_model, 2) - optimal_value(ent, 2)) <= 1e-12


def _joint_summing_above_one():
    """A joint reading table whose rows sum, in float, to 1.0000000000000002 (seed 0's first draw)."""
    from apverify.model import ActivePerceptionPOMDP

    J = np.random.default_rng(0).dirichlet(np.ones(8), size=2).reshape(2, 2, 2, 2)
    assert J.sum(axis=(1, 2, 3)).max() > 1           # the premise: an ulp above 1
    return ActivePerceptionPOMDP(np.eye(2), joint_observation=J, budget=2, discount=0.9, name="xorish")


def test_a_marginal_of_a_joint_table_is_a_probability_at_most_1():
    m = _joint_summing_above_one()
    for a in m.action_list():
        assert np.asarray(m.observation_matrix(a)).max() <= 1.0
    assert m.observation_matrix(()).tolist() == [[1.0], [1.0]]


@pytest.mark.parametrize("suffix", [".pomdp", ".json", ".pomdpx"])
def test_reduce_writes_a_file_its_own_reader_reads_back_exactly(tmp_path, suffix):
    """issue 24: the reduction of a joint-table model wrote O rows of 1.0000000000000002, which
    every reader (pomdp-solve's too) refuses; T and O now read back bit for bit."""
    from apverify.io import save_model

    src = tmp_path / "xorish.json"
    save_model(_joint_summing_above_one(), src)
    out = tmp_path / f"ir{suffix}"
    assert main(["reduce", str(src), "--to", "ir", "--tangents", "per-state:2", str(out)]) == 0
    assert "1.0000000000000002" not in out.read_text()
    back = load_model(out)
    naive = reduce_rho_to_ir(RhoPOMDP(load_model(src)).with_reward(tangent_set_from_spec("per-state:2", 2))).naive_pomdp()
    np.testing.assert_array_equal(np.asarray(back.T, float), np.asarray(naive.T, float))
    np.testing.assert_array_equal(np.asarray(back.O, float), np.asarray(naive.O, float))


@pytest.mark.parametrize("spec", ["xor:states=4,k=1,noise=0.1,stay=0.5", "xor:states=4,k=3,noise=0.3,stay=1.0",
                                  "xor:states=3,k=3,noise=0.1,stay=0.9"])
def test_the_pomdp_of_a_reduction_reads_back_r_bit_for_bit(tmp_path, spec):
    """R(s, a) is written as an expectation (R: a : s : * : * v); where no v reads back exactly (the
    rows' mass is not 1 in floats), one later entry on a next state (or one observation) carries the
    last ulps. Negative control: the constant alone misses on these models."""
    from apverify.formats.cassandra import _expectation, _written_constants
    from apverify.io import save_model

    m = load_model(spec)
    naive = reduce_rho_to_ir(RhoPOMDP(m).with_reward(tangent_set_from_spec("per-state:2", m.n_states))).naive_pomdp()
    missed = 0
    for a in range(naive.n_actions):
        T, O, R = np.asarray(naive.T[a], float), np.asarray(naive.O[a], float), np.asarray(naive.R[:, a], float)
        v = _written_constants(T, O, R)
        S, Z = T.shape[0], O.shape[1]
        missed += int(np.count_nonzero(_expectation(T, O, np.broadcast_to(v[:, None, None], (S, S, Z)), 0.0) != R))
    assert missed > 0
    save_model(naive, tmp_path / "ir.pomdp")
    back = load_model(tmp_path / "ir.pomdp")
    np.testing.assert_array_equal(np.asarray(back.R, float), np.asarray(naive.R, float))
