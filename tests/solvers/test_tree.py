"""Tests of solvers.tree: hand-derived values, a naive reference recursion, greedy vs optimal,
Q tables, policies, exact arithmetic, memoisation and speed."""

from __future__ import annotations

import itertools
import math
import time
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from apverify.model import ActivePerceptionPOMDP
from apverify.problems import random_active_perception, ring_tracking
from apverify.results import QTable, SolveResult, mask_of, subset_of
from apverify.rewards import BeliefReward, NegativeEntropy, PWLCReward
from apverify.strategies import active_perception_pomdps, pomdps
from apverify.testing import mobile_line, tiger
from solvers.tree import (TreeSolver, TreeTooLarge, greedy_value, optimal_value, policy_value,
                          q_table, values)

F = Fraction


# --------------------------------------------------------------------------------------------
# a naive reference: plain recursion, one observation at a time, no memoisation, no batching


def _naive(model, b, t, kind="optimal", terminal=None, policy=None):
    """V_t(b) by the textbook recursion (works with floats and Fractions)."""
    rho = model.belief_reward
    is_ap = isinstance(model, ActivePerceptionPOMDP)
    terminal = terminal or ("rho" if rho is not None else "zero")
    gamma = model.discount

    def rho_of(b):
        if rho is None:
            return 0
        if isinstance(rho, PWLCReward):
            return max(sum(x * y for x, y in zip(b, v)) for v in rho.vectors)
        return float(rho.value(np.asarray(b, float)))

    def kernel(a):
        if is_ap:
            return model.transition(a), model.observation_matrix(a), None
        return model.T[a], model.O[a], model.R[:, a]

    def Q(b, a, t):
        T, O, R = kernel(a)
        S = len(b)
        total = rho_of(b) + (0 if R is None else sum(b[s] * R[s] for s in range(S)))
        pred = [sum(b[s] * T[s][s2] for s in range(S)) for s2 in range(S)]
        for z in range(O.shape[1]):
            u = [pred[s2] * O[s2][z] for s2 in range(S)]
            p = sum(u)
            if p > 0:
                total += gamma * p * V([x / p for x in u], t - 1)
        return total

    def V(b, t):
        if t == 0:
            return rho_of(b) if terminal == "rho" else 0
        if kind == "policy":
            a = policy(np.array(b), t)
            return Q(b, tuple(a) if is_ap else a, t)
        if kind == "greedy" and is_ap:
            Y, n_sens, moved = (), 0, False
            for _ in range(model.budget + (1 if model.has_movements else 0)):
                best, arg = None, None
                for e in range(model.n_elements):
                    if e in Y or (e < model.n_sensors and n_sens >= model.budget) or (e >= model.n_sensors and moved):
                        continue
                    g = Q(b, tuple(sorted(Y + (e,))), t) - Q(b, Y, t)
                    if best is None or g > best + 1e-12 * max(1, abs(best)):
                        best, arg = g, e
                Y = tuple(sorted(Y + (arg,)))
                n_sens += arg < model.n_sensors
                moved |= arg >= model.n_sensors
            return Q(b, Y, t)
        return max(Q(b, a, t) for a in model.action_list())

    return V(list(b), t)


# --------------------------------------------------------------------------------------------
# hand-derived values


def test_ring_n3_k1_h1_by_hand():
    r"""Ring, N = 3 cells, K = 1 camera, p = 0.7, stay = 0.7, γ = 0.99, uniform belief, h = 1.

    ρ(b) = Σ_s (1/3) ln(1/3) = −ln 3 = −1.0986122887.
    Prediction: T is doubly stochastic, so b' = bT = (1/3, 1/3, 1/3).

    Camera i on:
      Pr(detect)    = p · 1/3 = 0.2333333; posterior = e_i (the person is in cell i), ρ = 0.
      Pr(no-detect) = 1 − p/3 = 0.7666667; posterior ∝ (1 − p, 1, 1) = (0.3, 1, 1) / 2.3
                    = (0.1304348, 0.4347826, 0.4347826),
      ρ = 0.1304348 ln 0.1304348 + 2 · 0.4347826 ln 0.4347826
        = −0.2656803 − 2 · 0.3621344 = −0.9899491.
      Q_1(b, {i}) = −1.0986123 + 0.99 · (0.2333333 · 0 + 0.7666667 · (−0.9899491))
                  = −1.0986123 − 0.7513713 = −1.8499836   (the same for i = 0, 1, 2).
    No camera (∅ is an action, |∅| ≤ K):
      Q_1(b, ∅) = −ln 3 + 0.99 · ρ(b') = −1.99 ln 3 = −2.1862385.
    So V*_1(b) = −1.8499836, attained by each camera; greedy takes cam0 (lowest index).
    """
    m = ring_tracking(cells=3, k=1, p=0.7, stay=0.7, discount=0.99)
    ln3 = math.log(3)
    rho_nd = 0.3 / 2.3 * math.log(0.3 / 2.3) + 2 * (1 / 2.3) * math.log(1 / 2.3)
    assert rho_nd == pytest.approx(-0.9899490539, abs=1e-9)
    camera = -ln3 + 0.99 * (0.7 / 3 * 0.0 + (1 - 0.7 / 3) * rho_nd)
    empty = -1.99 * ln3
    assert camera == pytest.approx(-1.8499836206, abs=1e-9)
    assert optimal_value(m, t=1) == pytest.approx(camera, abs=1e-12)
    assert greedy_value(m, t=1) == pytest.approx(camera, abs=1e-12)
    q = q_table(m, t=1)
    for i in range(3):
        assert q.q(0, (i,)) == pytest.approx(camera, abs=1e-12)
    assert q.q(0, ()) == pytest.approx(empty, abs=1e-12)
    assert q.best_feasible(0)[0] == (0,)
    assert not q.feasible[mask_of((0, 1))]
    # V_0 = ρ under the paper's convention
    assert optimal_value(m, t=0) == pytest.approx(-ln3, abs=1e-12)


def test_tiger_one_step_listen():
    """tiger.95 from the uniform belief, V_0 = 0 (pomdp-solve): listening (−1) beats opening
    (½·10 + ½·(−100) = −45)."""
    m = tiger()
    assert optimal_value(m, t=1) == pytest.approx(-1.0, abs=1e-12)
    q = q_table(m, t=1)
    assert q.best_feasible(0) == ((0,), -1.0)
    assert q.q(0, (1,)) == pytest.approx(-45.0)
    res = TreeSolver(1).solve(m)
    assert res.params["terminal"] == "zero"
    assert res.value(m.initial_belief) == pytest.approx(-1.0)


def test_terminal_conventions():
    m = ring_tracking(cells=3, k=1)
    b = m.initial_belief
    rho = float(NegativeEntropy().value(b))
    assert optimal_value(m, t=0, terminal="zero") == 0
    assert optimal_value(m, t=1, terminal="zero") == pytest.approx(rho)   # one reward only
    v_rho = optimal_value(m, t=2, terminal="rho")
    v_zero = optimal_value(m, t=2, terminal="zero")
    assert v_rho < v_zero       # the extra terminal reward ρ ≤ 0
    with pytest.raises(ValueError, match="terminal"):
        optimal_value(m, t=1, terminal="one")


# --------------------------------------------------------------------------------------------
# the differential core: against the naive recursion


@settings(max_examples=25, deadline=None)
@given(active_perception_pomdps(max_states=3, max_sensors=3, max_readings=2), st.integers(1, 2),
       st.sampled_from(["rho", "zero"]))
def test_optimal_and_greedy_match_naive_recursion(model, t, terminal):
    for kind in ("optimal", "greedy"):
        fast = values(model, None, t, kind, terminal=terminal)[0]
        slow = _naive(model, model.initial_belief, t, kind, terminal)
        assert fast == pytest.approx(slow, abs=1e-9), kind


@settings(max_examples=25, deadline=None)
@given(pomdps(max_states=3, max_actions=3, max_observations=3), st.integers(1, 3))
def test_state_reward_pomdps_match_naive_recursion(model, t):
    assert optimal_value(model, t=t) == pytest.approx(_naive(model, model.initial_belief, t), abs=1e-9)


@settings(max_examples=15, deadline=None)
@given(pomdps(max_states=3, max_actions=2, max_observations=2, exact=True), st.integers(1, 2))
def test_exact_pomdps_are_exact(model, t):
    v = optimal_value(model, t=t)
    assert isinstance(v, Fraction)
    assert v == _naive(model, model.initial_belief, t)
    assert float(v) == pytest.approx(optimal_value(model, t=t, exact=False), abs=1e-9)


def test_mobile_robot_matches_naive_recursion():
    m = mobile_line()
    m.belief_reward = NegativeEntropy()
    for t in (1, 2, 3):
        for kind in ("optimal", "greedy"):
            assert values(m, None, t, kind)[0] == pytest.approx(_naive(m, m.initial_belief, t, kind), abs=1e-9)


def test_flat_pomdp_equals_factored_model():
    m = random_active_perception(states=3, sensors=3, k=2, seed=4)
    flat = m.to_pomdp()
    for t in (1, 2, 3):
        assert optimal_value(flat, t=t, terminal="rho") == pytest.approx(optimal_value(m, t=t), abs=1e-12)


# --------------------------------------------------------------------------------------------
# greedy vs optimal


@pytest.mark.parametrize("model", [
    ring_tracking(cells=4, k=2), ring_tracking(cells=5, k=2, stay=0.5),
    ring_tracking(cells=4, k=2, mode="exactly"), random_active_perception(states=3, sensors=4, k=2, seed=2),
    random_active_perception(states=4, sensors=4, k=3, seed=5),
], ids=lambda m: m.name)
def test_greedy_never_beats_optimal(model):
    rng = np.random.default_rng(0)
    B = np.vstack([model.initial_belief, rng.dirichlet(np.ones(model.n_states), size=5)])
    for t in (1, 2, 3):
        vg, vs = values(model, B, t, "greedy"), values(model, B, t, "optimal")
        assert np.all(vg <= vs + 1e-12)


def _greedy_trap() -> ActivePerceptionPOMDP:
    """Four static states (x1, x2) ∈ {0,1}². Sensor 0 reads both bits, each flipped with
    probability 0.1 (2·(1 − H(0.1)) = 1.06 bits); sensor 1 reads x1, sensor 2 reads x2 (1 bit
    each). Greedy (K = 2) takes sensor 0 first and ends with 1.53 bits; {1, 2} gives 2 bits."""
    q = 0.1
    bits = [(0, 0), (0, 1), (1, 0), (1, 1)]
    flip = lambda x, z: 1 - q if x == z else q  # noqa: E731
    both = np.array([[flip(x1, z1) * flip(x2, z2) for (z1, z2) in bits] for (x1, x2) in bits])
    first = np.array([[1.0 - x1, float(x1)] for (x1, _) in bits])
    second = np.array([[1.0 - x2, float(x2)] for (_, x2) in bits])
    return ActivePerceptionPOMDP(np.eye(4), [both, first, second], budget=2, discount=0.9, name="greedy-trap")


def test_greedy_strictly_below_optimal_on_a_trap():
    """Not vacuous: greedy's first pick excludes the best pair."""
    m = _greedy_trap()
    q = q_table(m, t=1)
    assert q.best_feasible(0)[0] == (1, 2)
    assert max(range(3), key=lambda e: q.q(0, (e,))) == 0
    # V(𝔞) = −ln 4 + 0.9 · (−H(posterior)); {1, 2} leaves no entropy, {0, 1} leaves H2(0.1) bits
    h2 = -(0.1 * math.log2(0.1) + 0.9 * math.log2(0.9))
    gap = optimal_value(m, t=1) - greedy_value(m, t=1)
    assert gap == pytest.approx(0.9 * h2 * math.log(2), abs=1e-12)
    assert greedy_value(m, t=1) == pytest.approx(q.q(0, (0, 1)), abs=1e-12)


@pytest.mark.parametrize("model", [ring_tracking(cells=4, k=1), ring_tracking(cells=5, k=1, stay=0.9),
                                   random_active_perception(states=4, sensors=3, k=1, seed=3)],
                         ids=lambda m: m.name)
def test_greedy_equals_optimal_for_k1(model):
    """With K = 1 greedy picks the best singleton. Under at_most, ∅ is also an action, which
    greedy never returns; with ρ = −H (convex) observing never hurts, so ∅ is never strictly
    better and V^G = V*."""
    for t in (1, 2, 3):
        assert greedy_value(model, t=t) == pytest.approx(optimal_value(model, t=t), abs=1e-12)


class _Entropy(BeliefReward):
    """ρ = +H (concave): observing lowers the expected reward, so ∅ is the best action."""

    kind = "test-entropy"

    def value(self, B):
        return -NegativeEntropy().value(B)

    def to_json(self):
        return {"kind": self.kind}


def test_greedy_k1_misses_the_empty_set_when_it_is_best():
    m = ring_tracking(cells=3, k=1)
    m.belief_reward = _Entropy()
    q = q_table(m, t=1)
    assert q.best_feasible(0)[0] == ()
    assert greedy_value(m, t=1) < optimal_value(m, t=1) - 1e-3
    assert optimal_value(m, t=1) == pytest.approx(q.q(0, ()), abs=1e-12)


# --------------------------------------------------------------------------------------------
# Q tables


@pytest.mark.parametrize("model", [ring_tracking(cells=4, k=2), ring_tracking(cells=4, k=2, mode="exactly"),
                                   mobile_line(), random_active_perception(states=3, sensors=3, k=2, seed=1), tiger()],
                         ids=lambda m: m.name)
def test_q_star_maximised_over_feasible_is_v_star(model):
    for t in (1, 2, 3):
        q = q_table(model, t=t)
        assert isinstance(q, QTable) and q.horizon == t
        assert q.best_feasible(0)[1] == pytest.approx(optimal_value(model, t=t), abs=1e-12)


def test_q_table_covers_every_subset():
    m = ring_tracking(cells=4, k=2)
    q = q_table(m, t=2)
    assert q.values.shape == (1, 16) and q.n_elements == 4
    assert np.all(np.isfinite(q.values))
    assert [bool(q.feasible[s]) for s in range(16)] == [bin(s).count("1") <= 2 for s in range(16)]
    # a set beyond the budget still has its one-step lookahead value, and more sensors help
    assert q.q(0, (0, 1, 2, 3)) > q.q(0, (0, 1))


def test_q_table_of_mobile_robot_has_every_set_with_one_movement():
    m = mobile_line()                      # elements: sensors 0, 1; movements 2 (stay), 3 (push)
    q = q_table(m, t=1)
    for mask in range(16):
        two_moves = (mask >> 2) & 1 and (mask >> 3) & 1
        assert np.isnan(q.values[0, mask]) == bool(two_moves)
        assert q.feasible[mask] == (bin(mask & 3).count("1") <= 1 and bin(mask >> 2).count("1") == 1)
    # a set without a movement uses the default movement (stay)
    assert q.q(0, (0,)) == pytest.approx(q.q(0, (0, 2)))


def test_q_greedy_table_reproduces_greedy_value():
    m = random_active_perception(states=3, sensors=4, k=2, seed=7)
    for t in (1, 2):
        q = q_table(m, t=t, kind="greedy")
        Y = 0
        for _ in range(m.budget):
            gains = [(q.values[0, Y | 1 << e] - q.values[0, Y], -e) for e in range(4) if not Y >> e & 1]
            Y |= 1 << -max(gains)[1]
        assert q.values[0, Y] == pytest.approx(greedy_value(m, t=t), abs=1e-12)


def test_q_table_of_policy():
    m = ring_tracking(cells=4, k=2)
    pol = lambda b, t: (int(np.argmax(b)),)  # noqa: E731 - watch the most likely cell
    q = q_table(m, t=3, kind="policy", policy=pol)
    a = pol(m.initial_belief, 3)
    assert q.q(0, a) == pytest.approx(policy_value(m, pol, t=3), abs=1e-12)
    assert np.all(q.values <= q_table(m, t=3).values + 1e-12)


# --------------------------------------------------------------------------------------------
# policies


def test_policy_protocols_and_optimal_policy():
    m = ring_tracking(cells=4, k=2)

    def optimal(b, t):
        return q_table(m, b, t).best_feasible(0)[0]

    v_opt = policy_value(m, optimal, t=3)
    assert v_opt == pytest.approx(optimal_value(m, t=3), abs=1e-12)
    fixed = policy_value(m, lambda b: (0, 1), t=3)           # a callable of the belief only
    assert fixed == pytest.approx(_naive(m, m.initial_belief, 3, "policy", policy=lambda b, t: (0, 1)), abs=1e-12)
    assert fixed < v_opt


def test_policy_from_alpha_vectors_is_optimal():
    from solvers.exact_vi import ExactVISolver

    m = tiger()
    res = ExactVISolver(4).solve(m)
    for pol in (res, res.policies):
        assert policy_value(m, pol, t=4) == pytest.approx(optimal_value(m, t=4), abs=1e-9)


def test_infeasible_policy_action_is_an_error():
    m = ring_tracking(cells=4, k=1)
    with pytest.raises(ValueError, match="not a feasible action"):
        policy_value(m, lambda b, t: (0, 1), t=1)


# --------------------------------------------------------------------------------------------
# exact arithmetic


def _exact_ring(n=3, k=2):
    """The rational ring with the unit-vector Γρ (``ring:reward=max,exact=1``)."""
    return ring_tracking(n, k, discount=0.9, reward="max", exact=True)


def test_exact_mode_on_fraction_models():
    m = _exact_ring()
    for t in (0, 1, 2, 3):
        v, g = optimal_value(m, t=t), greedy_value(m, t=t)
        assert isinstance(v, Fraction) and isinstance(g, Fraction)
        assert v == _naive(m, list(m.initial_belief), t)
        assert g <= v
        assert float(v) == pytest.approx(optimal_value(m, t=t, exact=False), abs=1e-12)
    assert optimal_value(m, t=1) == F(79, 75)   # 1/3 + 9/10 · (7/30 · 1 + 23/30 · 10/23)
    q = q_table(m, t=2)
    assert q.values.dtype == object
    assert max(q.values[0, s] for s in range(8) if q.feasible[s]) == optimal_value(m, t=2)
    assert optimal_value(m.to_pomdp(), t=3, terminal="rho") == optimal_value(m, t=3)


def test_exact_mode_refused_for_entropy():
    m = _exact_ring()
    m.belief_reward = NegativeEntropy()
    with pytest.raises(ValueError, match="exact=True"):
        optimal_value(m, t=1, exact=True)
    assert isinstance(optimal_value(m, t=1), float)


# --------------------------------------------------------------------------------------------
# the solver object, memoisation, limits, speed


def test_tree_solver_result():
    m = ring_tracking(cells=4, k=2)
    res = TreeSolver(3).solve(m)
    assert isinstance(res, SolveResult) and res.solver == "tree" and res.horizon == 3
    assert res.params["terminal"] == "rho" and not res.policies
    assert [res.tables["V*"].at(t)[0] for t in range(4)] == pytest.approx(
        [optimal_value(m, t=t) for t in range(4)], abs=1e-12)
    b = np.array([0.1, 0.2, 0.3, 0.4])
    assert res.value(b, 2) == pytest.approx(optimal_value(m, b, 2), abs=1e-12)
    assert set(res.tables) == {"V*", "Q*_1", "Q*_2", "Q*_3"}
    g = TreeSolver(3, maximizer="greedy").solve(m)
    assert g.value(m.initial_belief) == pytest.approx(greedy_value(m, t=3), abs=1e-12)
    assert "VG" in g.tables and "QG_2" in g.tables
    with pytest.raises(ValueError, match="maximizer"):
        TreeSolver(2, maximizer="lazy").solve(m)


def test_memoisation_merges_equal_beliefs():
    """A detection puts the belief on one cell whatever came before: many paths, one node."""
    m = ring_tracking(cells=4, k=2)
    res = TreeSolver(3, q_tables=False).solve(m)
    nodes = res.stats["nodes_per_level"]
    # observations of positive probability per belief: ∅ 1, a camera 2, a pair 3 (not two detections)
    children = 1 + 4 * 2 + 6 * 3
    assert nodes[0] == 1 and nodes[1] < children and nodes[2] < nodes[1] * children / 2


def test_max_nodes_raises_tree_too_large():
    with pytest.raises(TreeTooLarge, match="max_nodes"):
        optimal_value(ring_tracking(cells=5, k=2), t=4, max_nodes=1000)


def test_ring_5_2_horizon_4_in_seconds():
    m = ring_tracking(cells=5, k=2)
    start = time.perf_counter()
    v = optimal_value(m, t=4)
    g = greedy_value(m, t=4)
    elapsed = time.perf_counter() - start
    assert g <= v + 1e-12 and math.isfinite(v)
    assert elapsed < 10.0, f"ring N=5 K=2 h=4 took {elapsed:.1f} s"


@pytest.mark.slow
def test_ring_5_2_horizon_5_against_naive_recursion_at_h2():
    m = ring_tracking(cells=5, k=2)
    assert optimal_value(m, t=2) == pytest.approx(_naive(m, m.initial_belief, 2), abs=1e-10)
    assert greedy_value(m, t=5) <= optimal_value(m, t=5) + 1e-12


def test_subset_helpers_roundtrip():
    for s in itertools.chain.from_iterable(itertools.combinations(range(5), k) for k in range(6)):
        assert subset_of(mask_of(s)) == s
