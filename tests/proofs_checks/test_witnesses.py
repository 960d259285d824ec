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
    "thm5-static-ring4.json": (["thm5-submodular", "--horizon", "2", "-o", "policies=optimal"], "violated"),
    "thm6-single-action.json": (["thm6-nonnegative", "--horizon", "1"], "violated"),
    "thm5-parity.json": (["thm5-submodular", "--horizon", "2"], "vacuous"),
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
    assert np.array_equal(np.asarray(d["transition"]), np.eye(4))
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
    r = Theorem5Submodular().check(load_model(W / "thm5-static-ring4.json"), horizon=2, policies="optimal")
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
