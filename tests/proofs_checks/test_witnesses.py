"""The witnesses in docs/witnesses/: each replays its verdict; the Theorem 5 one is re-derived
independently of the tree engine."""

import json
from itertools import combinations, product
from pathlib import Path

import numpy as np
import pytest

from apverify.io import load_model
from proofs_checks._common import convexity_for_all_policies, belief_set
from tests.proofs_checks._claim_helpers import run_cli

W = Path(__file__).parents[2] / "docs" / "witnesses"

#: file → (arguments after the file, verdict)
REPLAYS = {
    # the witness belief (1, 1, 10, 10)/22 is b12 of seed 0's nested belief stream (issue 26)
    "thm5-static-ring4.json": (["thm5-submodular", "--horizon", "2", "-o", "policies=optimal", "-o", "beliefs=12"],
                               "violated"),
    "thm6-single-action.json": (["thm6-nonnegative", "--horizon", "1"], "violated"),
    "thm5-parity.json": (["thm5-submodular", "--horizon", "2"], "vacuous"),
    "sec64-robot-static.json": (["sec64-robot-submodular", "--horizon", "1"], "violated"),
    "thm6-ring3.json": (["thm6-nonnegative", "--horizon", "2"], "vacuous"),
}


@pytest.mark.parametrize("name", sorted(REPLAYS))
def test_witness_replays_its_verdict(capsys, name):
    (claim, *rest), verdict = REPLAYS[name]
    code, res = run_cli(capsys, "check", claim, str(W / name), *rest)
    assert res["verdict"] == verdict and code == (1 if verdict == "violated" else 0)
    if verdict == "violated":
        assert all(h["status"] == "holds" and h["method"] == "exact" for h in res["hypotheses"])
    assert res["conclusion"] is False


def test_thm5_static_witness_v0_convention(capsys):
    """V_0 = rho: horizon 2 fails; V_0 = 0: horizon 2 holds (Lemma 4) and horizon 3 fails."""
    f = str(W / "thm5-static-ring4.json")
    _, zero2 = run_cli(capsys, "check", "thm5-submodular", f, "--horizon", "2", "-o", "policies=optimal",
                       "-o", "terminal=zero")
    _, zero3 = run_cli(capsys, "check", "thm5-submodular", f, "--horizon", "3", "-o", "policies=optimal",
                       "-o", "terminal=zero")
    assert zero2["verdict"] == "holds" and zero3["verdict"] == "violated"


def _H(p):
    p = np.asarray(p, float)
    p = p[p > 0]
    return float(-(p * np.log(p)).sum())


def test_thm5_static_witness_rederived_without_the_engine():
    """Q*_2(b, a) = rho(b) + g sum_z Pr(z) max_a' [rho(b^z) + g sum_z' Pr(z') rho(b^zz')], T = I, from the
    JSON file alone; the submodularity gap at the witness equals the check's."""
    d = json.loads((W / "thm5-static-ring4.json").read_text())
    assert np.array_equal(np.asarray(d["transition"]), np.eye(4))  # static: z^{t:k} independent given s^k
    assert d["joint_observation"] is None and d["belief_reward"]["kind"] == "neg-entropy"  # factored, rho = -H
    O = [np.asarray(s["O"], float) for s in d["sensors"]]
    g, K = d["discount"], d["budget"]
    acts = [a for r in range(K + 1) for a in combinations(range(len(O)), r)]

    def branches(b, a):
        for z in product(*[range(O[i].shape[1]) for i in a]):
            u = b * np.prod([O[i][:, zi] for i, zi in zip(a, z)], axis=0) if a else b.copy()
            p = u.sum()
            if p > 0:
                yield p, u / p

    def Q(b, a, t):
        if t == 0:
            return -_H(b)
        return -_H(b) + g * sum(p * max(Q(bz, a2, t - 1) for a2 in acts) if t > 1 else p * -_H(bz)
                                for p, bz in branches(b, a))

    b = np.array([1, 1, 10, 10]) / 22  # the witness belief, reached from the uniform one by cam0, cam1 "no detect"
    from proofs_checks.thm5_submodular import Theorem5Submodular
    r = Theorem5Submodular().check(load_model(W / "thm5-static-ring4.json"), horizon=2, policies="optimal", beliefs=12)
    w = r.witness
    bw = np.asarray(w["belief"])
    assert np.allclose(bw, b, atol=1e-9)
    X, Y, e = tuple(w["X"]), tuple(w["Y"]), w["e"]
    gain = lambda S: Q(b, tuple(sorted(S + (e,))), 2) - Q(b, S, 2)
    violation = gain(Y) - gain(X)
    assert violation > 1e-3
    assert violation == pytest.approx(w["violation"], rel=1e-8)


def test_convexity_for_all_pi_structural_with_one_sensor_set_and_refuted_otherwise():
    one = load_model(W / "thm6-single-action.json")
    assert len(one.action_list()) == 1
    h = convexity_for_all_policies(one, belief_set(one, 2, 2, 0), 2)
    assert h.status == "holds" and h.method == "exact"
    from apverify.problems import from_spec
    m = from_spec("ring:cells=3,k=1,stay=1.0")
    h = convexity_for_all_policies(m, belief_set(m, 2, 2, 0), 2)
    assert h.status == "fails" and h.scope["policies"] == "a constructed belief policy"


def test_thm6_single_action_witness_rederived_from_the_file():
    """From the JSON alone: one feasible sensor set (K = 2 sensors 'exactly' of 2), factored sensors,
    rho = -H, horizon 1 (so the independence hypothesis is eq. 16); V*_1 = V^G_1 by hand under the
    paper's shift log(1/|S|) is negative and below (1 - 1/e)^2 V*_1, the check's witness numbers."""
    import math
    d = json.loads((W / "thm6-single-action.json").read_text())
    n, K = len(d["sensors"]), d["budget"]
    feasible = [a for r in range(n + 1) for a in combinations(range(n), r)
                if (r == K if d["budget_mode"] == "exactly" else r <= K)]
    assert feasible == [(0, 1)] and d["joint_observation"] is None
    assert d["belief_reward"] == {"kind": "neg-entropy", "offset": 0.0}
    S, g = len(d["states"]), d["discount"]
    T, O = np.asarray(d["transition"], float), [np.asarray(s["O"], float) for s in d["sensors"]]
    rho = lambda p: -_H(p) + math.log(1 / S)
    b = np.asarray(d["initial_belief"], float)
    pred = b @ T
    v = rho(b) + g * sum(p * rho(u / p) for u in (pred * O[0][:, z0] * O[1][:, z1]
                                                 for z0 in range(O[0].shape[1]) for z1 in range(O[1].shape[1]))
                         for p in [u.sum()] if p > 0)
    bound = (1 - math.exp(-1)) ** 2 * v
    assert v < bound < 0
    from proofs_checks.thm6_nonnegative import Theorem6Nonnegative
    r = Theorem6Nonnegative().check(load_model(W / "thm6-single-action.json"), horizon=1)
    assert r.verdict == "violated"
    assert r.witness["V*"] == pytest.approx(v, abs=1e-9) and r.witness["VG"] == pytest.approx(v, abs=1e-9)
    assert r.witness["bound_times_V*"] == pytest.approx(bound, abs=1e-9)
    assert v == pytest.approx(-2.347, abs=5e-4) and bound == pytest.approx(-0.938, abs=5e-4)  # docs/claims.md


def test_ci_multistep_witness_rederived_with_numpy():
    """`apverify check ci-multistep ring:cells=3,k=1 --horizon 2`: the two readings of the witness, at
    its belief, are dependent given the state two steps ahead — summed here over s0, s1, s2."""
    from apverify.problems import from_spec
    from proofs_checks.ci_multistep import MultiStepIndependence
    m = from_spec("ring:cells=3,k=1")
    r = MultiStepIndependence().check(m, horizon=2)
    assert r.verdict == "violated" and r.hypotheses[0].status == "holds"
    assert m.joint_observation is None  # eq. 16: factored sensors
    w = r.witness
    b, T = np.asarray(w["belief"], float), np.asarray(m.transition(()), float)
    (ni, x, ja), (nk, y, jb) = w["readings"]
    assert ja == jb == 1 and w["span"] == 2
    Oi, Ok = (np.asarray(m.sensors[m.sensor_names.index(n)], float) for n in (ni, nk))
    s = m.states.index(w["given_state"])
    p1 = b @ T
    ps = (p1 @ T)[s]
    joint = ((p1 * Oi[:, x] * Ok[:, y]) @ T)[s] / ps
    pa, pb = ((p1 * Oi[:, x]) @ T)[s] / ps, ((p1 * Ok[:, y]) @ T)[s] / ps
    assert joint == pytest.approx(w["pr_joint"], abs=1e-12) and pa * pb == pytest.approx(w["pr_product"], rel=1e-9)
    assert abs(joint - pa * pb) > 1e-3
    assert pa * pb == pytest.approx(0.0587924, abs=1e-7)  # the number in docs/claims.md


def test_ci_multistep_k1_names_cross_step_pairs_rederived_over_state_paths():
    """Issue 26: with K = 1 the witness pairs two cameras of one step (a set K = 1 never selects); the result
    also names the most dependent pair of readings of *different* steps, which needs a span of 3 steps:
    re-derived here by summing over every path s0 -> s1 -> s2 -> s3, and none at horizon 2."""
    import itertools

    from apverify.problems import from_spec
    from proofs_checks.ci_multistep import MultiStepIndependence
    m = from_spec("ring:cells=3,k=1")
    r2 = MultiStepIndependence().check(m, horizon=2)
    assert r2.witness["readings"][0][2] == r2.witness["readings"][1][2] == 1     # one step, two cameras
    assert r2.figures["cross_step_witness"]["status"] == "none"
    r = MultiStepIndependence().check(m, horizon=3)
    w = r.figures["cross_step_witness"]
    assert w["status"] == "dependent" and w["span"] == 3
    (ni, x, ja), (nk, y, jb) = w["readings"]
    assert ja != jb and max(ja, jb) < 3
    b, T = np.asarray(w["belief"], float), np.asarray(m.transition(()), float)
    O = {n: np.asarray(m.sensors[m.sensor_names.index(n)], float) for n in (ni, nk)}
    s3 = m.states.index(w["given_state"])
    joint = pa = pb = ps = 0.0
    S = m.n_states
    for s0, s1, s2 in itertools.product(range(S), repeat=3):
        p = b[s0] * T[s0, s1] * T[s1, s2] * T[s2, s3]
        st = {1: s1, 2: s2}
        fa, fb = O[ni][st[ja], x], O[nk][st[jb], y]
        ps += p
        pa += p * fa
        pb += p * fb
        joint += p * fa * fb
    assert joint / ps == pytest.approx(w["pr_joint"], abs=1e-10)
    assert (pa / ps) * (pb / ps) == pytest.approx(w["pr_product"], abs=1e-10)
    assert abs(joint / ps - (pa / ps) * (pb / ps)) > 1e-3


def test_thm5_adaptive_policy_witness_rederived_by_a_direct_recursion():
    """`apverify check thm5-submodular ring:cells=4,k=2,stay=1.0 --horizon 2` (T = I: every hypothesis
    holds structurally): Q^pi_2(b, a) = rho(b) + g sum_z Pr(z) Q_1(b^z, pi(b^z, 1)) by hand, with the
    check's adaptive policy pi; the submodularity gap at the witness is a true violation."""
    from apverify.problems import from_spec
    from proofs_checks._common import policy_set
    from proofs_checks.thm5_submodular import Theorem5Submodular
    m = from_spec("ring:cells=4,k=2,stay=1.0")
    assert np.array_equal(np.asarray(m.transition(()), float), np.eye(4)) and m.joint_observation is None
    r = Theorem5Submodular().check(m, horizon=2, seed=0)
    assert r.verdict == "violated" and all(h.status == "holds" for h in r.hypotheses)
    w = r.witness
    name = w["q"][len("Qpi["):-1]
    pi = next(s for s in policy_set(m, 2, 0) if s.name == name).fn
    O = [np.asarray(o, float) for o in m.sensors]
    g = float(m.discount)

    def branches(b, a):
        for z in product(*[range(O[i].shape[1]) for i in a]):
            u = b * np.prod([O[i][:, zi] for i, zi in zip(a, z)], axis=0) if a else b.copy()
            if u.sum() > 0:
                yield u.sum(), u / u.sum()

    def Q(b, a, t):
        if t == 1:
            return -_H(b) + g * sum(p * -_H(bz) for p, bz in branches(b, a))
        return -_H(b) + g * sum(p * Q(bz, tuple(sorted(pi(bz, t - 1))), t - 1) for p, bz in branches(b, a))

    b = np.asarray(w["belief"], float)
    X, Y, e = tuple(w["X"]), tuple(w["Y"]), w["e"]
    gain = lambda S: Q(b, tuple(sorted(S + (e,))), 2) - Q(b, S, 2)
    assert gain(Y) - gain(X) == pytest.approx(w["violation"], rel=1e-8)
    assert w["violation"] == pytest.approx(0.3878, abs=1e-4)  # docs/claims.md
