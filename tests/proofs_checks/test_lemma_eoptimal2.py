"""lemma-eoptimal2: one greedy Bellman backup keeps a (1 - 1/e)(1 - eps) ratio (issue 26, deliverable 6)."""

import math

import numpy as np
import pytest

from apverify.problems import from_spec
from proofs_checks._common import policy_set
from proofs_checks.lemma_eoptimal2 import LemmaEOptimal2, eps_needed, greedy_backups, theorem4_eps
from solvers.tree import values as tree_values
from tests import naive_tree
from tests.proofs_checks._claim_helpers import bad_greedy_table

CLAIM = LemmaEOptimal2()


def _naive_greedy_backup(model, b, t, shift):
    """B^G V*_t(b) written out: Q*_(t+1)(b, a) = rho(b) + gamma sum_z Pr(z|b,a) V*_t(b^{a,z}) for every subset a
    (own Bayes rule, V*_t by tests/naive_tree.py), then Algorithm 1 by hand (K steps from the empty set, the
    largest gain, ties within 1e-9 to the lowest sensor)."""
    N, S = model.n_sensors, model.n_states
    T = np.asarray(model.transition(()), float)
    W = sum(model.discount ** k for k in range(t + 2))
    pred = np.asarray(b, float) @ T

    def rho(x):
        x = x[x > 0]
        return float(np.sum(x * np.log(x)))

    def q(a):
        O = np.asarray(model.observation_matrix(tuple(a)), float)
        cont = 0.0
        for z in range(O.shape[1]):
            u = pred * O[:, z]
            p = u.sum()
            if p > 0:
                cont += p * float(naive_tree.optimal_value(model, t, belief=(u / p)[None]))
        return rho(np.asarray(b, float)) + model.discount * cont + shift * W

    Y = []
    for _ in range(model.budget):
        gains = [(q(sorted(Y + [e])), e) for e in range(N) if e not in Y]
        best = max(v for v, _ in gains)
        Y.append(min(e for v, e in gains if v >= best - 1e-9))
    return q(sorted(Y))


@pytest.mark.parametrize("spec", ["ring:cells=3,k=1", "ring:cells=4,k=2"])
def test_greedy_backups_against_the_tree_and_a_naive_evaluation(spec):
    """Differential: B^G V^G_t = V^G_(t+1) of the tree, and B^G V*_t against the naive tree plus greedy by hand."""
    m = from_spec(spec)
    B = np.vstack([m.initial_belief, [0.6, 0.3, 0.1] + [0.0] * (m.n_states - 3)])
    greedy = policy_set(m, 2, 0, families=("greedy",))[0]
    c = math.log(m.n_states)
    for t in (1, 2):
        bg = greedy_backups(m, B, t, greedy, shift=c)
        vg = np.asarray(tree_values(m, B, t + 1, "greedy"), float) + c * sum(m.discount ** k for k in range(t + 2))
        assert bg["bg_pi"] == pytest.approx(vg, abs=1e-10)
        naive = [_naive_greedy_backup(m, b, t, c) for b in B]
        assert bg["bg_star"] == pytest.approx(naive, abs=1e-9)


def test_eps_needed_exact_values():
    assert eps_needed([1.0, 2.0], [2.0, 2.0]) == (0.5, True)
    assert eps_needed([3.0], [2.0]) == (0.0, True)        # V^pi above V*: eps = 0
    assert eps_needed([-1.0], [0.0])[1] is False          # V* = 0 needs V^pi >= 0
    assert theorem4_eps(1) == pytest.approx(1 - (1 - math.exp(-1)) ** 2)


def test_holds_on_rings_and_the_proofs_reading_has_no_counterexample():
    for spec in ("ring:cells=3,k=1", "ring:cells=4,k=2", "ring:cells=4,k=1,p=0.9,stay=1.0"):
        r = CLAIM.check(from_spec(spec), horizon=3, seed=0)
        assert r.verdict == "holds", r.summary()
        pr = r.figures["proof_reading"]
        assert pr["n_cases_hypotheses_hold"] > 0 and pr["n_counterexample_cases"] == 0
        assert r.figures["eps_by_policy_t"]["optimal@t=1"] == 0.0
        # the statement's hypotheses are decided true only for pi* at t = 1 (Lemma 4's structure)
        assert r.figures["n_cases_hypotheses_hold"] == r.figures["beliefs"]


def test_one_sensor_set_every_policy_is_optimal_so_eps_is_zero_and_both_backups_agree():
    m = from_spec("ring:cells=2,k=2,stay=1.0,mode=exactly")
    r = CLAIM.check(m, horizon=3, seed=0)
    assert all(v == pytest.approx(0.0, abs=1e-12) for v in r.figures["eps_by_policy_t"].values())
    assert r.figures["worst_ratio_all_cases"] == pytest.approx(1.0, abs=1e-12)


def test_theorem4_use_is_undecided_not_violated():
    r = CLAIM.check(from_spec("ring:cells=4,k=2"), horizon=3, seed=0, eps="theorem4")
    assert r.verdict == "inconclusive"
    assert r.figures["policies"] == ["greedy"]
    assert r.figures["eps_by_policy_t"]["greedy@t=2"] == pytest.approx(theorem4_eps(2))
    assert r.figures["conclusion_on_all_cases"] is True


def test_negative_control_rho_below_zero_is_vacuous_not_violated():
    r = CLAIM.check(from_spec("ring:cells=3,k=1"), horizon=2, seed=0, shift="none")
    assert r.verdict == "vacuous"
    assert {h.name: h.status for h in r.hypotheses}["rho >= 0"] == "fails"
    assert r.figures["n_conclusion_failures_all_cases"] > 0     # the conclusion is false there, and reported


def _trap_on(policy_name, index, offset=0.0):
    """Replace Q^pi_index of one value function by the monotone non-submodular trap of bad_greedy_table
    (greedy 0.1, optimum 0.9), times 10, plus ``offset``."""
    trap = bad_greedy_table(3)

    def inject(name, t, policy, Q):
        out = np.array(Q, float, copy=True)
        if policy == policy_name and t == index:
            out[:] = trap[None, :] * 10.0 + offset
        return out
    return inject


def test_negative_control_a_non_submodular_q_is_vacuous_and_assumed_it_is_conditional():
    m = from_spec("ring:cells=3,k=2")
    kw = dict(horizon=2, seed=0, beliefs=0, policies="optimal", shift="none")
    # Q*_1 replaced: the statement's hypothesis fails -> vacuous, never violated
    r = CLAIM.check(m, inject=_trap_on("optimal", 1), **kw)
    assert r.verdict == "vacuous"
    assert {h.name: h.status for h in r.hypotheses}["Q^pi_t submodular"] == "fails"
    # the trap on Q^G_2 alone (Q*_2 untouched), every hypothesis assumed: greedy misses the bound -> conditional
    r = CLAIM.check(m, inject=_trap_on("greedy", 2, offset=-8.0), horizon=2, seed=0, beliefs=0,
                    policies="greedy", assume=list(CLAIM_HYPS))
    assert r.verdict == "violated-if-assumed", r.summary()
    assert r.witness["greedy_set_pi"] == [0, 1]          # the trap's greedy: 0 first, then a zero gain
    assert r.witness["BG_V_pi"] < r.witness["bound"]


CLAIM_HYPS = ("rho >= 0", "V^pi_t >= (1 - eps) V*_t", "Q^pi_t non-negative", "Q^pi_t monotone", "Q^pi_t submodular")


def test_horizon_one_has_no_lemma_index():
    r = CLAIM.check(from_spec("ring:cells=3,k=1"), horizon=1, seed=0)
    assert r.verdict == "vacuous" and "Q^pi_0 is undefined" in r.hypotheses[0].reason


def test_eps_needed_reads_rounding_around_zero_as_zero():
    assert eps_needed([-1e-17], [0.0]) == (0.0, True)            # V* = 0, V^pi = 0 up to rounding
    assert eps_needed([-1e-3], [0.0])[1] is False                # a real shortfall refutes every eps
