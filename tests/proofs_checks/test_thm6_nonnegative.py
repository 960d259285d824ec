"""thm6-nonnegative: Theorem 6 (the shift log(1/|S|) makes rho negative, not non-negative)."""

import math

import pytest

from apverify.problems import from_spec
from proofs_checks.thm6_nonnegative import Theorem6Nonnegative
from tests.proofs_checks._claim_helpers import run_cli

CLAIM = Theorem6Nonnegative()


def test_paper_shift_violates_theorem6_with_its_hypotheses_holding(capsys):
    code, res = run_cli(capsys, "check", "thm6-nonnegative", "ring:cells=3,k=1", "--horizon", "2")
    assert code == 1 and res["verdict"] == "violated"
    assert all(h["holds"] for h in res["hypotheses"])
    f = res["figures"]
    assert f["proof_step_nonnegative"] == {"paper": False, "corrected": True}
    assert f["proof_steps"]["paper"]["max_QG"] < 0
    assert f["by_shift"]["paper"]["held"] is False and f["by_shift"]["corrected"]["held"] is True
    w = res["witness"]
    assert w["V*"] < 0 and w["VG"] <= w["V*"] + 1e-12 and w["VG"] < w["bound_times_V*"]
    assert f["paper_shift"] == pytest.approx(-math.log(3))


def test_corrected_shift_holds_on_a_ring():
    r = CLAIM.check(from_spec("ring:cells=4,k=2"), horizon=2, seed=0, shift="corrected")
    assert r.verdict == "holds", r.summary()
    assert r.figures["values_nonnegative"] is True


def test_correlated_sensors_are_vacuous():
    r = CLAIM.check(from_spec("xor:states=2,k=2"), horizon=1, seed=0)
    assert r.verdict == "vacuous"
    assert {h.name: h.holds for h in r.hypotheses}["conditionally independent sensors"] is False
