"""thm5-submodular: Theorem 5 (submodularity of Q^pi_t under conditional independence, rho = -H)."""

import math

import pytest

from apverify.problems import from_spec
from proofs_checks.thm5_submodular import Theorem5Submodular, lemma4_terms
from tests.proofs_checks._claim_helpers import bad_greedy_table, replace_rows, run_cli

CLAIM = Theorem5Submodular()


def test_holds_on_a_ring():
    r = CLAIM.check(from_spec("ring:cells=3,k=1"), horizon=3, seed=0)
    assert r.verdict == "holds", r.summary()
    assert all(h.holds for h in r.hypotheses)
    assert r.figures["n_violating_cases"] == 0
    assert set(r.figures["max_violation_by_family"]) == {"optimal", "greedy", "open-loop", "adaptive"}


def test_parity_dynamics_violate_theorem5_with_independent_sensors():
    """Genuine counterexample: deterministic, conditionally independent sensors, t = 2, Q*."""
    m = from_spec("parity:k=1")
    r = CLAIM.check(m, horizon=2, seed=0, policies="proof")
    assert r.verdict == "violated"
    assert all(h.holds for h in r.hypotheses)
    w = r.witness
    assert w["t"] == 2 and w["q"] in ("Q*", "QG")
    assert len(w["X"]) == 0 and len(w["Y"]) == 1 and w["e"] not in w["Y"]
    assert w["violation"] == pytest.approx(0.9 ** 2 * math.log(2), rel=1e-9)
    assert r.figures["t1_submodular"] is True  # Lemma 4 (t = 1) holds


def test_negative_control_injected_supermodular_table_is_flagged():
    r = CLAIM.check(from_spec("ring:cells=3,k=2"), horizon=1, seed=0, beliefs=0, policies="optimal",
                    inject=replace_rows(bad_greedy_table(3)))
    assert r.verdict == "violated"
    assert r.witness["e"] in (1, 2) and r.witness["numbers"]["violation"] == pytest.approx(0.9)


def test_cli_xor_is_vacuous_with_exit_0(capsys):
    code, res = run_cli(capsys, "check", "thm5-submodular", "xor:states=2,k=2")
    assert code == 0
    assert res["verdict"] == "vacuous"
    hyp = {h["name"]: h["holds"] for h in res["hypotheses"]}
    assert hyp["conditionally independent sensors"] is False
    assert res["conclusion"] is False  # measured: Q is not submodular
    assert res["figures"]["max_violation"] > 0


def test_cli_violation_exits_1_with_witness(capsys, tmp_path):
    out = tmp_path / "witness.json"
    code, res = run_cli(capsys, "check", "thm5-submodular", "parity:k=1", "--horizon", "2",
                        "--save-witness", str(out))
    assert code == 1 and res["verdict"] == "violated"
    assert res["witness"]["model_file"] == str(out) and out.is_file()
    code2, res2 = run_cli(capsys, "check", "thm5-submodular", str(out), "--horizon", "2")
    assert code2 == 1 and res2["verdict"] == "violated"


def test_lemma4_proof_identity_is_off_by_the_intersection_entropy():
    m = from_spec("ring:cells=4,k=2,p=0.8")
    d = lemma4_terms(m, m.initial_belief, (0, 1), (1, 2))
    assert d["inequality_holds"]
    assert abs(d["true_identity_error"]) < 1e-12
    assert d["paper_identity_error"] < -1e-3  # the spurious + H(z_{M∩N} | s)
    d0 = lemma4_terms(m, m.initial_belief, (0,), (1,))
    assert abs(d0["paper_identity_error"]) < 1e-12  # disjoint sets: the two identities agree


def test_even_the_optimal_q_violates_theorem5_on_the_papers_ring():
    r = CLAIM.check(from_spec("ring:cells=5,k=2"), horizon=3, seed=0, policies="proof")
    assert r.verdict == "violated"
    assert r.witness["q"] in ("Q*", "QG") and r.witness["t"] == 3
    assert r.figures["t1_submodular"] is True


def test_open_loop_policies_violate_theorem5_too():
    r = CLAIM.check(from_spec("ring:cells=5,k=1"), horizon=3, seed=0, policies="open-loop")
    assert r.verdict == "violated" and r.witness["policy"].startswith("open-loop")


@pytest.mark.slow
def test_random_instances_violate_theorem5_with_v_star_alone():
    import io

    from proofs_checks.sweep import thm5_random_scan
    res = thm5_random_scan(seeds=20, out=io.StringIO())
    assert sum(res["violating"].values()) > 0


def test_cli_bad_options_exit_2(capsys):
    from apverify.cli import main
    assert main(["check", "thm5-submodular", "ring:cells=3,k=1", "-o", "bogus=1"]) == 2
    assert main(["check", "thm5-submodular", "ring:cells=3,k=1", "-o", "policies=bogus"]) == 2
    assert "unknown family" in capsys.readouterr().err
