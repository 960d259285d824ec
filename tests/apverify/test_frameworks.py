"""RhoPOMDP and POMDP-IR: exact evaluation against hand computation and a brute-force recursion,
policies, decomposed against naive maximisation, the .pomdp file, numeric-mode guards.

The reductions between the two frameworks are tested in test_reductions.py, the numeric-mode
dynamics base in test_dynamics_view.py.
"""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
import pytest

from apverify.errors import TreeTooLarge
from apverify.policy import Decision, belief_policy
from apverify.frameworks import POMDPIR, RhoPOMDP, tangent_set_from_spec
from apverify.io import load_model, save_model
from apverify.model import POMDP
from apverify.problems import ring_tracking
from apverify.reductions import reduce_rho_to_ir
from solvers.tree import optimal_values, policy_values
from tests.apverify._framework_cases import (evaluate_policy, exact_ring, fr, optimal_value, rational_tangents,
                                            tiger_like, unit_vectors)



# -- evaluation against hand computation and a brute-force recursion ---------------------------------

def brute_force_optimal(rp: RhoPOMDP, b, t):
    """V*_t(b) by plain recursion (no merging of beliefs), for a RhoPOMDP."""
    if t == 0:
        return rp.rho_values(b[None])[0]
    best = None
    for a in rp.action_list():
        q = rp.reward(b[None], a)[0]
        P = b @ rp.transition(a)
        for z in range(rp.observation(a).shape[1]):
            u = P * rp.observation(a)[:, z]
            pz = u.sum()
            if pz > 0:
                q += rp.discount * pz * brute_force_optimal(rp, u / pz, t - 1)
        best = q if best is None or q > best else best
    return best


@pytest.mark.parametrize("model", [tiger_like(True), exact_ring(3, 1)], ids=["tiger", "ring3"])
def test_optimal_values_match_a_brute_force_recursion(model):
    rp = RhoPOMDP(model, rational_tangents(model.n_states, 2))
    got = optimal_values(rp, [0, 1, 2, 3])
    for t in (0, 1, 2, 3):
        assert got[t][0] == brute_force_optimal(rp, rp.initial_belief, t)


def test_one_step_value_by_hand():
    # listen at b = (2/5, 3/5), rho = unit vectors: rho(b) = 3/5; z=0 w.p. 2/5·17/20 + 3/5·3/20 = 43/100
    rp = RhoPOMDP(tiger_like(), unit_vectors(2))
    pi = belief_policy(lambda b: "listen")
    b0 = rp.initial_belief
    post0 = np.array([F(34, 43), F(9, 43)], dtype=object)
    post1 = np.array([F(6, 57), F(51, 57)], dtype=object)
    expected = F(3, 5) + F(19, 20) * (F(43, 100) * max(post0) + F(57, 100) * max(post1))
    assert evaluate_policy(rp, pi, 1) == expected
    assert evaluate_policy(rp, pi, 1, terminal="zero") == F(3, 5)
    assert evaluate_policy(rp, pi, 0) == F(3, 5) and evaluate_policy(rp, pi, 0, terminal="zero") == 0
    assert optimal_value(rp, 1, belief=b0) >= expected


def test_terminal_conventions_differ_by_the_discounted_terminal_reward():
    rp = RhoPOMDP(tiger_like(), unit_vectors(2))
    pi = belief_policy(lambda b: "reset")  # reset: next belief uniform whatever happens
    v_rho, v_zero = evaluate_policy(rp, pi, 2), evaluate_policy(rp, pi, 2, terminal="zero")
    assert v_rho - v_zero == F(19, 20) ** 2 * F(1, 2)


# -- policies ----------------------------------------------------------------------------------------

def test_record_lists_every_decision_node():
    rp = RhoPOMDP(tiger_like(), unit_vectors(2))
    rec = []
    policy_values(rp, belief_policy(lambda b: "listen"), [2], record=rec)
    assert all(isinstance(d, Decision) for d in rec)
    assert [d.depth for d in rec] == [0, 1, 1]
    assert {d.history for d in rec} == {(), ((0, 0),), ((0, 1),)}


# -- decomposed vs naive, the .pomdp file --------------------------------------------------------------

@pytest.mark.parametrize("model,per_state,h", [(tiger_like(True), 3, 4), (exact_ring(3, 1), 2, 3),
                                               (exact_ring(4, 2), 1, 2)], ids=["tiger", "ring3", "ring4"])
def test_decomposed_equals_naive_exactly(model, per_state, h):
    ir = reduce_rho_to_ir(RhoPOMDP(model, rational_tangents(model.n_states, per_state)))
    naive = ir.naive_pomdp()
    assert naive.n_actions == len(ir.action_list()) * ir.n_predictions
    hs = list(range(1, h + 1))
    dec = optimal_values(ir, hs, terminal="zero", method="decomposed")
    nav = optimal_values(naive, hs, terminal="zero")
    dec_rho = optimal_values(ir, hs, method="decomposed")
    nav_rho = optimal_values(naive, hs, terminal=ir.prediction_value)
    for t in hs:
        assert dec[t][0] == nav[t][0] and dec_rho[t][0] == nav_rho[t][0]
        assert dec_rho[t][0] != dec[t][0]


def test_naive_model_written_as_pomdp_reads_back_with_the_same_values(tmp_path):
    m = ring_tracking(3, 1)
    ir = reduce_rho_to_ir(RhoPOMDP(m).with_reward(tangent_set_from_spec("per-state:2", 3)))
    path = tmp_path / "ir.pomdp"
    save_model(ir.naive_pomdp(), path)
    back = load_model(path)
    assert back.n_actions == 4 * 6
    hs = [1, 2, 3]
    a = optimal_values(back, hs, terminal="zero")
    b = optimal_values(ir, hs, terminal="zero", method="decomposed")
    assert all(abs(a[t][0] - b[t][0]) <= 1e-12 for t in hs)
    again = POMDPIR.from_naive(back)
    assert again.n_predictions == 6 and len(again.action_list()) == 4
    c = optimal_values(again, hs, terminal="zero")
    assert all(abs(a[t][0] - c[t][0]) <= 1e-12 for t in hs)


def test_from_naive_rejects_a_non_ir_pomdp():
    naive = POMDPIR(tiger_like(), fr([[1, 0], [0, 1]])).naive_pomdp()
    R = naive.R.copy()
    R[0, 1] += 1  # interaction between a_n = listen and a_p = 1 in state 0
    broken = POMDP(naive.T, naive.O, R, discount=naive.discount, initial_belief=naive.initial_belief)
    with pytest.raises(ValueError, match="separable"):
        POMDPIR.from_naive(broken, 2)
    with pytest.raises(ValueError, match="divisor"):
        POMDPIR.from_naive(naive, 4)


# -- numeric guards ------------------------------------------------------------------------------

def test_exact_mode_reads_float_beliefs_as_decimals_and_tree_guard():
    rp = RhoPOMDP(tiger_like(), unit_vectors(2))
    got = optimal_values(rp, [1], beliefs=np.array([0.3, 0.7]), exact=True)[1][0]
    want = optimal_values(rp, [1], beliefs=np.array([F(3, 10), F(7, 10)], dtype=object), exact=True)[1][0]
    assert isinstance(got, F) and got == want
    assert isinstance(optimal_value(rp, 1, exact=False), float)
    with pytest.raises(TreeTooLarge) as info:
        optimal_values(rp, [3], max_nodes=5)
    assert info.value.depth == 1 and info.value.max_nodes == 5   # horizons <= 1 fit
