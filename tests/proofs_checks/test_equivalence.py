"""The checks thm1-rho-to-ir, thm2-ir-to-rho and decomposed-max: verdicts, figures, witnesses,
negative controls (broken reductions must be reported ``violated``) and the CLI contract."""

from __future__ import annotations

import json
from fractions import Fraction as F

import pytest

from apverify import registry
from apverify.cli import main
from apverify.frameworks import POMDPIR, RhoPOMDP
from apverify.problems import ring_tracking
from apverify.reductions import reduce_rho_to_ir
from apverify.rewards import PWLCReward
from proofs_checks.decomposed_max import DecomposedMax
from proofs_checks.thm1_rho_to_ir import Theorem1
from proofs_checks.thm2_ir_to_rho import Theorem2
from tests.apverify._framework_cases import exact_ring, rational_tangents, tiger_like, unit_vectors

JSON_KEYS = {"claim", "verdict", "hypotheses", "figures", "instance", "seed", "witness"}


def shifted_reduction(state: int = 0, by=F(1, 10)):
    """A deliberately wrong REDUCE-POMDP-ρ-IR: every prediction reward shifted in one state."""
    def reduce(rp):
        ir = reduce_rho_to_ir(rp)
        Rp = ir.prediction_rewards.copy()
        Rp[state, :] = Rp[state, :] + (by if Rp.dtype == object else float(by))
        return POMDPIR(ir.model, Rp, ir.normal_rewards, numeric=ir.numeric)
    return reduce


@pytest.mark.parametrize("cells,k,per_state,h", [(3, 1, 2, 3), (4, 2, 1, 2), (5, 1, 4, 2)])
def test_theorem1_holds_exactly_on_rational_rings(cells, k, per_state, h):
    model = RhoPOMDP(exact_ring(cells, k), rational_tangents(cells, per_state))
    res = Theorem1().check(model, horizon=h, seed=3, exact=True, policies=2, beliefs=1)
    assert res.verdict == "holds", res.summary()
    assert res.figures["max_abs_difference_exact"] == 0 and res.figures["exact"] is True
    assert res.figures["comparisons"] == h * 2 * 3  # (optimal + 2 policies) x 2 roots x h horizons
    assert res.figures["prediction_actions"] == cells * per_state and res.figures["dynamics_preserved"]
    assert all(h.holds for h in res.hypotheses) and res.witness is None


def test_theorem1_negative_control_is_violated_with_a_witness():
    model = RhoPOMDP(tiger_like(), rational_tangents(2, 2))
    res = Theorem1().check(model, horizon=2, exact=True, reduction=shifted_reduction(0))
    assert res.verdict == "violated" and res.exit_code == 1
    w = res.witness
    assert w["horizon"] == 2 and w["ir"] - w["rho"] == w["difference"]
    # t + 1 shifted rewards of 1/10 weighted by the mass of state 0 along the way: b0(s0) = 2/5 at the root
    assert w["difference"] > F(2, 5) * F(1, 10)
    assert [F(x) for x in w["belief"]] == [F(2, 5), F(3, 5)]
    assert res.figures["max_difference_by_horizon"][1] < res.figures["max_difference_by_horizon"][2]


def test_theorem1_entropy_is_vacuous_and_tangents_stay_within_the_bound():
    m = ring_tracking(3, 1)
    res = Theorem1().check(m, horizon=2)
    assert res.verdict == "vacuous" and not res.hypotheses[0].holds
    assert res.figures["tangent_approximation"]["max_gap"] > 0  # measured anyway
    res = Theorem1().check(m, horizon=2, tangents="per-state:3", beliefs=2, seed=1)
    assert res.verdict == "holds", res.summary()
    gap = res.figures["tangent_approximation"]
    assert gap["within_bound"] and 0 < gap["max_gap"] <= gap["bound_by_horizon"][2]
    assert gap["bound_by_horizon"][2] == pytest.approx(gap["eta"] * (1 + 0.99 + 0.99 ** 2))
    assert res.figures["max_abs_difference"] <= 1e-9


def test_theorem1_too_large_is_inconclusive():
    # 3 actions x 2 observations: level 1 holds 6 nodes, level 2 36 > 20. The engine stores levels
    # 0..t-1 and values level t on the fly, so t = 2 fits and t = 3 does not.
    res = Theorem1().check(RhoPOMDP(tiger_like(), unit_vectors(2)), horizon=4, max_nodes=20)
    assert res.verdict == "inconclusive" and res.figures["measured_to_horizon"] == 2


@pytest.mark.parametrize("model", [exact_ring(3, 1), exact_ring(4, 2), tiger_like(True)],
                         ids=["ring3", "ring4", "tiger-hybrid"])
def test_theorem2_holds_exactly(model):
    res = Theorem2().check(model, horizon=2, exact=True, policies=2, beliefs=1, predictions="states")
    assert res.verdict == "holds", res.summary()
    assert res.figures["max_abs_difference_exact"] == 0
    assert [h.name for h in res.hypotheses] == ["myopic-prediction", "policy-translation"]


def test_theorem2_random_predictions_are_vacuous_with_a_gap():
    res = Theorem2().check(exact_ring(3, 1), horizon=3, exact=True, prediction_policy="random", seed=2)
    assert res.verdict == "vacuous" and not res.hypotheses[0].holds
    assert res.figures["policy_max_difference"] > 0 and res.figures["optimal_max_difference"] == 0


def test_theorem2_negative_control_is_violated():
    def broken(ir):  # ρ from the prediction rewards with one vector dropped
        return RhoPOMDP(ir.model, PWLCReward(ir.prediction_rewards.T[1:]), ir.normal_rewards, numeric=ir.numeric)
    res = Theorem2().check(tiger_like(), horizon=2, exact=True, predictions="states", reduction=broken)
    assert res.verdict == "violated" and res.witness["rho"] < res.witness["ir"]


@pytest.mark.parametrize("model,predictions", [(exact_ring(3, 1), "states"), (tiger_like(True), "per-state:2"),
                                               (exact_ring(4, 1), "per-state:1")])
def test_decomposed_max_holds_exactly_and_roundtrips(model, predictions):
    res = DecomposedMax().check(model, horizon=3, exact=True, predictions=predictions, beliefs=1)
    assert res.verdict == "holds", res.summary()
    assert res.figures["max_abs_difference_exact"] == 0
    assert res.figures["comparisons"] == 3 * 2 * 2  # 3 horizons x 2 terminal conventions x 2 roots
    assert res.figures["pomdp_roundtrip"]["shape_preserved"]
    assert res.figures["pomdp_roundtrip"]["max_abs_difference"] <= 1e-9


def test_decomposed_max_negative_controls():
    def shifted(ir):  # keeps the structure, changes one joint reward consistently in a_p
        naive = ir.naive_pomdp()
        naive.R[0, :] = naive.R[0, :] + F(1, 7)
        return naive
    res = DecomposedMax().check(tiger_like(), horizon=2, exact=True, predictions="states", naive=shifted,
                                roundtrip=False)
    assert res.verdict == "violated" and res.witness["naive"] > res.witness["decomposed"]

    def coupled(ir):  # an a_n x a_p interaction: decomposition no longer applies
        naive = ir.naive_pomdp()
        naive.R[0, 1] = naive.R[0, 1] + 1
        return naive
    res = DecomposedMax().check(tiger_like(), horizon=2, exact=True, predictions="states", naive=coupled,
                                roundtrip=False)
    assert res.verdict == "vacuous" and not res.hypotheses[1].holds


def test_checks_are_registered():
    for cid, cls in (("thm1-rho-to-ir", Theorem1), ("thm2-ir-to-rho", Theorem2), ("decomposed-max", DecomposedMax)):
        assert registry.get("check", cid) is cls and cls.id == cid


# -- the CLI contract ------------------------------------------------------------------------------

def run_json(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr().out
    return code, json.loads(out)


def test_cli_entropy_ring_is_vacuous(capsys):
    code, data = run_json(capsys, "check", "thm1-rho-to-ir", "ring:cells=3,k=1", "--horizon", "2", "--json")
    assert code == 0 and data["verdict"] == "vacuous"
    assert JSON_KEYS <= set(data)
    assert all(isinstance(h["holds"], bool) and h["reason"] for h in data["hypotheses"])
    assert data["seed"] == 0 and data["instance"]["states"] == 3


def test_cli_with_tangents_holds_within_bound(capsys):
    code, data = run_json(capsys, "check", "thm1-rho-to-ir", "ring:cells=3,k=1", "--horizon", "2",
                          "-o", "tangents=per-state:2", "--json")
    assert code == 0 and data["verdict"] == "holds"
    assert data["figures"]["tangent_approximation"]["within_bound"] is True
    assert data["witness"] is None


def test_cli_other_checks_and_bad_options(capsys):
    code, data = run_json(capsys, "check", "thm2-ir-to-rho", "ring:cells=3,k=1", "--json")
    assert code == 0 and data["verdict"] == "holds"
    code, data = run_json(capsys, "check", "decomposed-max", "ring:cells=3,k=1", "--json")
    assert code == 0 and data["verdict"] == "holds"
    assert main(["check", "thm1-rho-to-ir", "ring:cells=3,k=1", "-o", "exact=true"]) == 2
    assert "rational" in capsys.readouterr().err
    assert main(["check", "thm1-rho-to-ir", "ring:cells=3,k=1", "-o", "bogus=1"]) == 2


def test_negative_control_exit_code_through_the_python_api():
    res = Theorem1().check(RhoPOMDP(exact_ring(3, 1), rational_tangents(3, 1)), horizon=2, exact=True,
                           reduction=shifted_reduction(1, F(-1, 5)))
    assert res.verdict == "violated" and res.exit_code == 1
    data = res.to_json()
    assert JSON_KEYS <= set(data) and data["witness"]["policy"] is None or "seed" in data["witness"]["policy"]
