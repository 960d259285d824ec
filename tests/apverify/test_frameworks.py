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
from apverify.dynamics_view import to_fraction_array
from apverify.evaluation import (Decision, TreeTooLarge, as_policy, belief_policy, evaluate_policy,
                                 history_policy, optimal_value, optimal_values, policy_values,
                                 random_belief_policy, random_history_policy, table_policy)
from apverify.frameworks import POMDPIR, RhoPOMDP, approximation_error, tangent_points, tangent_set_from_spec
from apverify.io import load_model, save_model
from apverify.model import POMDP, ActivePerceptionPOMDP
from apverify.problems import ring_tracking
from apverify.reductions import (reduce_ir_to_rho, reduce_policy_ir_to_rho, reduce_policy_rho_to_ir,
                                 reduce_rho_to_ir)
from apverify.rewards import NegativeEntropy, PWLCReward


# -- exact instances ------------------------------------------------------------------------------

def fr(rows):
    """An object array of Fractions from nested lists of ints/Fractions/strings."""
    return np.vectorize(F, otypes=[object])(np.array(rows, dtype=object))


def exact_ring(cells: int, k: int, p=F(7, 10), stay=F(7, 10), discount=F(9, 10)) -> ActivePerceptionPOMDP:
    """The ring tracking problem of the paper's Section 7 with Fraction T and O (p = 7/10)."""
    n = cells
    T = fr([[0] * n for _ in range(n)])
    for i in range(n):
        T[i, i] += stay
        T[i, (i + 1) % n] += (1 - stay) / 2
        T[i, (i - 1) % n] += (1 - stay) / 2
    sensors = [fr([[p, 1 - p] if s == i else [0, 1] for s in range(n)]) for i in range(n)]
    return ActivePerceptionPOMDP(T, sensors, budget=k, discount=discount, initial_belief=fr([F(1, n)] * n),
                                 name=f"exact-ring:cells={n},k={k}")


def tiger_like(hybrid: bool = False, discount=F(19, 20)) -> POMDP:
    """Two states; listen (accurate 17/20), peek (7/10, state may flip 1/10), reset (uniform)."""
    T = fr([[[1, 0], [0, 1]], [[F(9, 10), F(1, 10)], [F(1, 10), F(9, 10)]], [[F(1, 2), F(1, 2)]] * 2])
    O = fr([[[F(17, 20), F(3, 20)], [F(3, 20), F(17, 20)]], [[F(7, 10), F(3, 10)], [F(3, 10), F(7, 10)]],
            [[F(1, 2), F(1, 2)]] * 2])
    R = fr([[F(-1, 10), 0, F(1, 5)], [F(-1, 10), 0, F(-3, 10)]]) if hybrid else None
    return POMDP(T, O, R, discount=discount, initial_belief=fr([F(2, 5), F(3, 5)]),
                 actions=["listen", "peek", "reset"], name="tiger-like" + ("-hybrid" if hybrid else ""))


def rational_tangents(n_states: int, per_state: int) -> PWLCReward:
    """Rational approximations of the tangents ln c(s) at K points per state (any PWLC ρ will do)."""
    return tangent_set_from_spec(f"per-state:{per_state}", n_states, exact=True)


def unit_vectors(n_states: int) -> PWLCReward:
    """The paper's Γρ of unit vectors α_i(s) = [s = i] (the POMDP-IR of eq. example)."""
    return PWLCReward(fr(np.eye(n_states, dtype=int).tolist()))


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
    return as_policy(lambda b, h: (normal(b, h), int(ir.best_prediction(b))))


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
    pi_ir = as_policy(lambda b, h: ("listen", 0))  # always predicts state 0, b0 = (2/5, 3/5)
    a = policy_values(ir, pi_ir, [1, 2])
    b = policy_values(rp, reduce_policy_ir_to_rho(pi_ir), [1, 2])
    assert b[1][0] - a[1][0] == F(1, 5)  # max(2/5, 3/5) − 2/5 at the root
    assert b[2][0] > a[2][0]


# -- evaluation against hand computation and a brute-force recursion ---------------------------------

def brute_force_optimal(rp: RhoPOMDP, b, t):
    """V*_t(b) by plain recursion (no merging of beliefs), for a RhoPOMDP."""
    if t == 0:
        return rp.belief_reward(b[None])[0]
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


def test_policy_kinds():
    b = np.array([0.5, 0.5])
    assert as_policy(lambda b: 1)(b, ()) == 1
    assert as_policy(lambda b, h: len(h))(b, ((0, 1),)) == 1
    assert history_policy(lambda h: len(h))(b, ((0, 1), (0, 0))) == 2
    t = as_policy({(): 0, ((0, 1),): 2})
    assert t(b, ((0, 1),)) == 2
    with pytest.raises(KeyError, match="no action for history"):
        t(b, ((0, 0),))
    with pytest.raises(TypeError):
        as_policy(3)


def test_random_history_policy_is_a_fixed_function_of_the_history():
    acts = [(), (0,), (1,), (2,)]
    p, q = random_history_policy(acts, 5), random_history_policy(acts, 5)
    hs = [(), (((0,), 1),), (((1,), 0), ((2,), 1))]
    assert [p(None, h) for h in hs] == [q(None, h) for h in reversed(hs)][::-1]
    other = random_history_policy(acts, 6)
    many = [(((i % 4,) if i % 4 < 3 else (), i % 2),) for i in range(40)]
    assert [p(None, h) for h in many] != [other(None, h) for h in many]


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


# -- numeric modes and guards ----------------------------------------------------------------------

def test_exact_view_reads_floats_as_decimals_and_checks_rows():
    view = RhoPOMDP(ring_tracking(4, 1, p=0.5, stay=0.5), unit_vectors(4)).as_exact()
    assert view.exact and view.transition(())[0, 1] == F(1, 4) and view.initial_belief[0] == F(1, 4)
    assert optimal_value(view, 2) == optimal_value(view, 2, exact=True)
    with pytest.raises(ValueError, match="summing to 1 exactly"):  # (1 - 0.7)/2 = 0.15000000000000002
        RhoPOMDP(ring_tracking(3, 1), unit_vectors(3)).as_exact()
    with pytest.raises(ValueError, match="PWLC"):
        RhoPOMDP(ring_tracking(3, 1)).as_exact()
    assert to_fraction_array(np.array([0.1, 2]))[0] == F(1, 10)


def test_exact_mode_needs_rational_beliefs_and_tree_guard():
    rp = RhoPOMDP(tiger_like(), unit_vectors(2))
    with pytest.raises(ValueError, match="Fraction"):
        optimal_values(rp, [1], beliefs=np.array([0.5, 0.5]), exact=True)
    assert isinstance(optimal_value(rp, 1, exact=False), float)
    with pytest.raises(TreeTooLarge):
        optimal_values(rp, [3], max_nodes=5)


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
