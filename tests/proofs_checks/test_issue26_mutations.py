"""Issue 26's must-show: reverting any of the eight fixes (one per row of the issue's table) makes a named test
fail. Each mutation monkeypatches the fixed code back to its old, naive behaviour (the old code is quoted from
the repository's history); the test then asserts that the row's check gives the old, wrong answer and that the
row's test in ``test_issue26_rows.py`` fails. Without the mutation that row test passes (it runs in the suite).

Row, fix — the mutation (old behaviour) — the named row test:

1. rounding floor — ``setfun.rounding_floor`` = 0 — ``test_a_tiny_tol_cannot_go_below_the_rounding_floor``;
2. tol < 0 and tol = 0 refused — the ``tol`` option and ``setfun.check_tolerance`` accept anything —
   ``test_negative_tol_is_refused``;
3. assumptions are conditional — ``claims.decide`` without ``violated-if-assumed`` —
   ``test_an_assumed_hypothesis_is_never_a_counterexample``;
4. Theorem 6's shift is decided — the shift hypothesis is ``isinstance(rho, NegativeEntropy)`` —
   ``test_thm6_is_never_violated_by_a_shift_other_than_the_papers``;
5. nested belief samples — one ``sample_reachable(model, n, depth, seed)`` draw — ``test_belief_samples_are_nested``;
6. one exactness rule — ``Fraction(float)``, no tolerance for floats the model summed —
   ``test_thm5_and_ci_multistep_are_not_vacuous_on_the_einsum_model``;
7. ``-o`` validated before any work — ``Claim.validate_options`` does nothing —
   ``test_ci_multistep_no_longer_reads_an_unknown_terminal_as_rho``;
8. ``terminal=rho`` refused without a belief reward — ``resolve_terminal`` returns what it is given —
   ``test_terminal_rho_without_a_belief_reward_is_refused_by_every_solver``.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

import tests.proofs_checks.test_issue26_rows as rows
from apverify.claims import CONDITIONAL, Claim, Hypothesis, Option
from apverify.problems import from_spec
from apverify.registry import load_claim
from apverify.rewards import NegativeEntropy
from tests.proofs_checks._claim_helpers import run_cli


from tests.proofs_checks.test_issue26_rows import static_blind  # noqa: E402,F401  (the rows' model M, a fixture)


def _fails(test, *args):
    """Run a row test of test_issue26_rows.py and assert that it fails (an assertion or its exit-code check)."""
    with pytest.raises(AssertionError):
        test(*args)


# ---------------------------------------------------------------- the mutations (old behaviour)

def _no_floor(monkeypatch):
    import apverify.setfun as setfun
    monkeypatch.setattr(setfun, "rounding_floor", lambda *a, **k: 0.0)


def _any_tol(monkeypatch):
    import apverify.setfun as setfun
    real = Option.check

    def check(self, value, claim_id, options):
        if self.kind == "tol":
            return None
        return real(self, value, claim_id, options)
    monkeypatch.setattr(Option, "check", check)
    monkeypatch.setattr(setfun, "check_tolerance", lambda *a, **k: None)


def _old_decide(monkeypatch):
    import apverify.claims as claims

    def decide(hypotheses, conclusion):
        if any(h.status == "fails" for h in hypotheses):
            return "vacuous"
        if conclusion is None or any(h.status != "holds" for h in hypotheses):
            return "inconclusive"
        return "holds" if conclusion else "violated"
    monkeypatch.setattr(claims, "decide", decide)


def _old_shift(monkeypatch):
    import proofs_checks.thm6_nonnegative as thm6

    def shift_hypothesis(model, shift_added, user_shift=None):
        rho = model.belief_reward
        return Hypothesis("rho = -H + log(1/|S|)", isinstance(rho, NegativeEntropy), f"belief reward is {rho!r}",
                          "exact", {"beliefs": "every belief"})
    monkeypatch.setattr(thm6, "paper_shift_hypothesis", shift_hypothesis)


def _old_belief_set(monkeypatch):
    import proofs_checks._cases as cases
    from apverify.beliefs import sample_reachable

    def belief_set(model, n, depth, seed=0):
        b0 = np.asarray(model.initial_belief, float)
        rows_ = [b0]
        if n > 0:
            rows_.extend(sample_reachable(model, int(n), max(int(depth), 0), seed=seed))
        seen, out = set(), []
        for b in rows_:
            key = tuple(np.round(b, 12))
            if key not in seen:
                seen.add(key)
                out.append(b)
        return np.array(out)
    import proofs_checks._common as common
    for mod in (cases, common):   # the definition and its re-export (the checks import either)
        monkeypatch.setattr(mod, "belief_set", belief_set)


def _old_exactness(monkeypatch):
    import apverify.independence as independence
    import proofs_checks.ci_multistep as ci

    def frac(A):
        return np.vectorize(lambda v: v if isinstance(v, Fraction) else Fraction(float(v)), otypes=[object])(A)

    def per_step_ci_exact(model):
        if getattr(model, "joint_observation", None) is None:
            return True, "observation model is factored: one matrix per sensor"
        S = model.n_states
        J = frac(np.asarray(model.joint_observation).reshape(S, -1))
        indep = np.full((S, 1), Fraction(1), dtype=object)
        for o in model.sensors:
            indep = (indep[:, :, None] * frac(o)[:, None, :]).reshape(S, -1)
        diff = J - indep
        if all(d == 0 for d in diff.ravel()):
            return True, "joint observation table equals the product of its sensor marginals (exact)"
        return False, "eq. 16 fails (exact)"
    monkeypatch.setattr(independence, "per_step_ci_exact", per_step_ci_exact)
    monkeypatch.setattr(ci, "per_step_ci_exact", per_step_ci_exact)


def _no_option_validation(monkeypatch):
    monkeypatch.setattr(Claim, "validate_options", classmethod(lambda cls, options, **k: None))


def _old_terminal(monkeypatch):
    import apverify.kernel as kernel

    monkeypatch.setattr(kernel, "resolve_terminal",
                        lambda terminal, has_belief_reward: terminal or ("rho" if has_belief_reward else "zero"))


# ---------------------------------------------------------------- one test per fix

def test_row1_without_the_rounding_floor_a_tiny_tol_makes_round_off_a_violation(capsys, monkeypatch, static_blind):
    _no_floor(monkeypatch)
    code, res = run_cli(capsys, "check", "thm5-submodular", static_blind, "--horizon", "2", "-o", "tol=1e-30")
    assert res["verdict"] == "violated" and code == 1
    assert abs(res["witness"]["violation"]) < 1e-12        # the issue's 4.441e-16 (printed rounded): round-off
    _fails(rows.test_a_tiny_tol_cannot_go_below_the_rounding_floor, capsys, static_blind, "thm5-submodular")


def test_row2_without_the_tol_validation_a_negative_tol_is_accepted(capsys, monkeypatch, static_blind):
    _any_tol(monkeypatch)
    code, res = run_cli(capsys, "check", "lemma-monotone", static_blind, "--horizon", "2", "-o", "tol=-1")
    assert code != 2 and res is not None                     # accepted, where it must be refused
    _fails(rows.test_negative_tol_is_refused, capsys, static_blind, "lemma-monotone")
    _no_floor(monkeypatch)                                   # and with the floor gone too: the issue's symptom
    code, res = run_cli(capsys, "check", "lemma-monotone", static_blind, "--horizon", "2", "-o", "tol=-1")
    assert res["verdict"] == "violated" and code == 1


def test_row3_without_the_conditional_verdict_an_assumption_is_a_counterexample(capsys, monkeypatch):
    _old_decide(monkeypatch)
    code, res = run_cli(capsys, *rows.THM6_ASSUME)
    assert res["verdict"] == "violated" and res["verdict"] != CONDITIONAL and code == 1
    _fails(rows.test_an_assumed_hypothesis_is_never_a_counterexample, capsys)


def test_row4_without_the_shift_hypothesis_any_shift_is_a_counterexample(capsys, monkeypatch):
    _old_shift(monkeypatch)
    code, res = run_cli(capsys, "check", "thm6-nonnegative", "ring:cells=2,k=2,stay=1.0,mode=exactly",
                        "--horizon", "1", "-o", "shift=none")
    assert res["verdict"] == "violated" and code == 1
    _fails(rows.test_thm6_is_never_violated_by_a_shift_other_than_the_papers, capsys, "none",
           "ring:cells=2,k=2,stay=1.0,mode=exactly")


def test_row5_without_nested_samples_more_beliefs_are_not_a_superset(monkeypatch):
    _old_belief_set(monkeypatch)
    import proofs_checks._cases as cases

    m = from_spec("ring:cells=4,k=2")
    a, b = cases.belief_set(m, 3, 3, 0), cases.belief_set(m, 5, 3, 0)
    assert not np.array_equal(b[:len(a)], a)                 # asking for more replaces the first beliefs
    # the check's own beliefs change with the count (the witness the issue lost at N = 5 and 8)
    r3 = load_claim("thm5-submodular").check(m, horizon=2, seed=0, beliefs=3, policies="proof")
    r5 = load_claim("thm5-submodular").check(m, horizon=2, seed=0, beliefs=5, policies="proof")
    assert r5.instance["belief_set"][:4] != r3.instance["belief_set"]
    _fails(rows.test_belief_samples_are_nested)


def test_row6_without_one_exactness_rule_the_einsum_model_is_vacuous(monkeypatch):
    _old_exactness(monkeypatch)
    for claim in ("thm5-submodular", "ci-multistep"):
        r = load_claim(claim).check(rows._einsum_model(), horizon=2, seed=0)
        assert r.verdict == "vacuous", (claim, r.reason)
        _fails(rows.test_thm5_and_ci_multistep_are_not_vacuous_on_the_einsum_model, claim)


def test_row7_without_option_validation_ci_multistep_reads_an_unknown_terminal_as_rho(capsys, monkeypatch):
    _no_option_validation(monkeypatch)
    r = load_claim("ci-multistep").check(from_spec(rows.RING), horizon=2, seed=0, terminal="foo")
    assert r.verdict == "violated"                            # silently read as V_0 = rho
    _fails(rows.test_ci_multistep_no_longer_reads_an_unknown_terminal_as_rho, capsys)


def test_row8_without_the_one_resolver_rho_runs_on_a_state_reward_model(capsys, monkeypatch):
    _old_terminal(monkeypatch)
    from pathlib import Path

    tiger = str(Path(rows.__file__).resolve().parents[1] / "data" / "peer-models" / "tiger.95.POMDP")
    code, res = run_cli(capsys, "value", tiger, "--horizon", "2", "--terminal", "rho", "--solver", "tree")
    assert code == 0                                          # the tree runs, with no belief reward to be rho
    _fails(rows.test_terminal_rho_without_a_belief_reward_is_refused_by_every_solver, capsys, "tree")
