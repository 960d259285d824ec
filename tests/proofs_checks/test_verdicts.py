"""Verdicts of the registered claims: sensorless models and trees too large give verdicts, not
tracebacks. (The verdict rule and the three-valued hypotheses themselves: tests/apverify/test_claims.py.)"""

from pathlib import Path

import pytest

from apverify.errors import TreeTooLarge
from apverify.problems import from_spec
from tests.proofs_checks._claim_helpers import run_cli

TIGER = Path(__file__).parents[1] / "data" / "peer-models" / "tiger.95.POMDP"
SENSOR_CLAIMS = ["thm3-nemhauser", "thm4-greedy-bound", "thm5-submodular", "lemma-monotone", "thm6-nonnegative",
                 "lemma-eps-submodular", "lemma9-eps-greedy", "thm7-approx-bound", "matroid-greedy", "ci-multistep",
                 "lemma-eoptimal2"]


@pytest.mark.parametrize("claim", SENSOR_CLAIMS)
def test_sensor_claims_on_a_plain_pomdp_are_vacuous_without_sensors(capsys, claim):
    code, res = run_cli(capsys, "check", claim, str(TIGER))
    assert code == 0 and res["verdict"] == "vacuous"
    assert res["hypotheses"][0]["name"] == "the model has sensors" and res["hypotheses"][0]["status"] == "fails"


@pytest.mark.parametrize("claim", ["thm1-rho-to-ir", "thm2-ir-to-rho", "decomposed-max"])
def test_pomdp_claims_give_a_verdict_on_a_plain_pomdp(capsys, claim):
    code, res = run_cli(capsys, "check", claim, str(TIGER), "--horizon", "1")
    assert code in (0, 1) and res["verdict"] in ("holds", "violated", "vacuous", "inconclusive")


@pytest.mark.parametrize("claim", ["thm3-nemhauser", "thm4-greedy-bound", "thm5-submodular", "thm6-nonnegative",
                                   "thm7-approx-bound", "lemma-monotone", "ci-multistep", "lemma-eoptimal2"])
def test_a_tree_too_large_is_inconclusive_with_the_reason(monkeypatch, claim):
    """The engine's TreeTooLarge (as solvers.tree raises it) becomes an inconclusive verdict."""
    import proofs_checks._cases as cases
    import proofs_checks._convexity as convexity
    from apverify.commands.check import load_claim

    def too_large(*a, **k):
        raise TreeTooLarge("belief tree: a level would hold 16719118 nodes before deduplication (max_nodes=5000000)",
                           nodes=16719118, max_nodes=5_000_000)
    for room, name in ((cases, "q_table"), (cases, "tree_values"), (convexity, "q_table")):
        monkeypatch.setattr(room, name, too_large)      # the rooms of proofs_checks._common that build trees
    if claim == "ci-multistep":  # it builds no tree: make the belief sampler hit the limit instead
        monkeypatch.setattr(cases, "sample_reachable", too_large)
    r = load_claim(claim).check(from_spec("ring:cells=3,k=2"), horizon=2)
    assert r.verdict == "inconclusive" and r.conclusion is None
    assert "tree too large" in r.reason and "16719118" in r.reason


@pytest.mark.slow
def test_a_real_tree_too_large_is_inconclusive():
    from apverify.commands.check import load_claim
    r = load_claim("thm5-submodular").check(from_spec("ring:cells=8,k=3"), horizon=4, beliefs=0, policies="optimal",
                                            method="tree")
    assert r.verdict == "inconclusive" and "max_nodes" in r.reason


def test_json_and_summary_show_each_hypothesis_with_method_scope_and_the_tolerance(capsys):
    code, res = run_cli(capsys, "check", "thm5-submodular", "parity:k=1", "--horizon", "2")
    h = res["hypotheses"][0]
    assert set(h) >= {"name", "status", "method", "scope", "reason"}
    assert res["tolerance"]["value"] == 1e-10 and res["tolerance"]["kind"] == "relative"
    from apverify.cli import main
    main(["check", "thm5-submodular", "parity:k=1", "--horizon", "2"])
    text = capsys.readouterr().out
    assert "FAILS (exact;" in text and "judged with relative tolerance 1e-10" in text
