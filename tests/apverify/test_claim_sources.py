"""Claims of the paper and diagnostics: every check is classified deliberately, every result carries its
source, and every count of verdicts keeps the two apart (a diagnostic's ``violated`` is never a
counterexample to the paper)."""

from __future__ import annotations

import json
from importlib.metadata import entry_points
from pathlib import Path

import jsonschema
import pytest

from apverify import registry
from apverify.claims import SOURCES, CheckResult, Claim, Hypothesis, source_of
from apverify.cli import main
from apverify.report import build_report, headline, markdown, record_source, report_schema
from apverify.suite import Task, run_suite

from tests.apverify import _suite_claims

_suite_claims.install()
DATA = Path(__file__).resolve().parents[1] / "data" / "peer-models"

#: The classification of docs/claims.md ("Which checks are claims of the paper"), written out here so that
#: a new check fails this test until someone decides, from the paper's text, which it is.
EXPECTED = {
    "thm1-rho-to-ir": "paper",         # Theorem 1 (th:equiv1)
    "thm2-ir-to-rho": "paper",         # Theorem 2 (th:equiv2)
    "decomposed-max": "paper",         # the decomposed Bellman equation the paper derives (sec:decompMax)
    "thm3-nemhauser": "paper",         # Theorem 3 (theorem1)
    "thm4-greedy-bound": "paper",      # Theorem 4 (th:bound)
    "thm5-submodular": "paper",        # Theorem 5 (th:submod)
    "lemma-monotone": "paper",         # Lemma lem:mono
    "thm6-nonnegative": "paper",       # Theorem 6 (th:core)
    "lemma-eps-submodular": "paper",   # Lemma 8 (etasubmod)
    "lemma9-eps-greedy": "paper",      # Lemma 9 (oneappG)
    "lemma-eoptimal2": "paper",        # Lemma eoptimal2 (appendix, results of subsection 6.1; issue 26)
    "ci-multistep": "diagnostic",      # eq. 16 => Theorem 5's hypothesis: the paper does not state it
    "thm7-approx-bound": "diagnostic",  # Theorem 7 says "bounded"; the measured inequality is apverify's write-out
    "matroid-greedy": "diagnostic",    # Section 6.4 states no inequality ("beyond the scope of this article")
    "greedy-contraction": "diagnostic",  # a step of a proof ("because B^G is a contraction"), not a theorem
    "sec64-robot-submodular": "paper",  # Section 6.4: "the submodularity of such POMDPs still holds" (issue 26)
}


def test_every_registered_check_is_classified_against_the_explicit_list():
    installed = {ep.name for ep in entry_points(group="apverify.checks")}
    assert installed == set(EXPECTED), "a check was added or removed: classify it here and in docs/claims.md"
    for cid, source in EXPECTED.items():
        cls = registry.get("check", cid)
        assert "source" in vars(cls), f"{cid} must set source itself, not inherit the default"
        assert cls.source == source and source_of(cid) == source


def test_the_default_is_diagnostic_and_an_unknown_source_is_refused():
    class Unclassified(Claim):
        id = "unclassified"

        def check(self, model, *, horizon=2, seed=0, **options):
            return self.result(model, [Hypothesis("h", True, "")], False, horizon=horizon, seed=seed)

    assert Unclassified.source == "diagnostic"
    with pytest.raises(TypeError, match="source"):
        type("Bad", (Claim,), {"source": "theorem", "check": lambda self, model, **kw: None})
    with pytest.raises(ValueError, match="source"):
        CheckResult("x", "holds", "", [], True, source="theorem")
    assert SOURCES == ("paper", "diagnostic")


def test_results_carry_the_source_on_every_path():
    from apverify.io import load_model

    ci = registry.load_claim("ci-multistep")
    res = ci.check(load_model("ring:cells=3,k=1"), horizon=1)
    assert res.source == "diagnostic" and res.to_json()["source"] == "diagnostic"
    # the guarded path (a model without sensors) keeps it too
    plain = registry.load_claim("thm5-submodular").check(load_model(str(DATA / "Tiger.sarsop.pomdp")), horizon=1)
    assert plain.verdict == "vacuous" and plain.source == "paper"


def _records(tmp_path):
    tasks = [Task("test-sleepy", f"ring:cells={c},k=1", 1, 0) for c in (3, 4)]     # paper: holds, violated
    tasks += [Task("test-diagnostic", f"ring:cells={c},k=1", 1, 0) for c in (3, 4, 5)]  # diagnostic: violated x3
    return run_suite(tasks, tmp_path, workers=1, progress=False)


def test_suite_summary_counts_the_paper_and_the_diagnostics_apart(tmp_path):
    recs = _records(tmp_path)
    assert {r["task"]["claim"]: r["source"] for r in recs} == {"test-sleepy": "paper", "test-diagnostic": "diagnostic"}
    report = build_report(recs)
    jsonschema.validate(report, report_schema())
    s = report["summary"]
    paper, diag = s["by_source"]["paper"], s["by_source"]["diagnostic"]
    assert (paper["total"], paper["by_verdict"], paper["violations"]) == (2, {"holds": 1, "violated": 1}, 1)
    assert (diag["total"], diag["by_verdict"], diag["violations"]) == (3, {"violated": 3}, 3)
    assert s["violations"] == 4 and s["total"] == 5   # the exit status still counts both
    # negative control: more diagnostic violations leave the paper's counts as they were
    more = recs + [dict(r, task=dict(r["task"], key=r["task"]["key"] + "x")) for r in recs
                   if r["task"]["claim"] == "test-diagnostic"]
    again = build_report(more)["summary"]["by_source"]
    assert again["paper"] == paper and again["diagnostic"]["violations"] == 6
    # the headline: the paper's counts and violated rows first, the diagnostics' after, each under its own line
    head = headline(report)
    i_paper = next(i for i, x in enumerate(head) if x.startswith("claims of the paper: 2 checks: holds 1, violated 1"))
    i_diag = next(i for i, x in enumerate(head) if x.startswith("diagnostics (not claims of the paper): 3 checks: violated 3"))
    assert i_paper < i_diag
    assert all("test-sleepy" in x for x in head[i_paper + 2:i_diag])
    assert [x for x in head[i_diag + 1:] if x.startswith("- ")] and all(
        "test-diagnostic" in x for x in head[i_diag + 2:])
    assert "not counterexamples to the paper" in head[i_diag + 1]
    md = markdown(report)
    assert md.index("### Claims of the paper") < md.index("### Diagnostics (not claims of the paper)")
    assert "| test-diagnostic | `ring:cells=3,k=1` |  | 1 | **violated** | diagnostic |" in md


def test_records_written_before_the_field_get_their_checks_source(tmp_path):
    old = [{k: v for k, v in r.items() if k != "source"} for r in _records(tmp_path)]
    for r in old:
        r.get("result", {}).pop("source", None)
    assert [record_source(r) for r in old] == ["paper", "paper", "diagnostic", "diagnostic", "diagnostic"]
    assert build_report(old)["summary"]["by_source"]["paper"]["violations"] == 1


def test_suite_command_prints_the_paper_first_then_the_diagnostics(tmp_path, capsys):
    code = main(["suite", "ring:cells=3,k=1", "--claims", "test-sleepy,test-diagnostic", "--workers", "1",
                 "--out", str(tmp_path), "--no-progress", "--no-plots"])
    out = capsys.readouterr().out
    assert code == 1   # a violated diagnostic still exits 1 (its reason says what it means)
    assert out.index("claims of the paper: 1 check: holds 1") < out.index(
        "diagnostics (not claims of the paper): 1 check: violated 1")
    assert "violated (exit 1), counterexamples to the paper" not in out
    assert "1 violated (exit 1), apverify's statements about the paper found false; not counterexamples" in out


def test_check_line_of_a_diagnostic_says_so_and_what_its_violated_means(capsys):
    assert main(["check", "ci-multistep", "ring:cells=3,k=1", "--horizon", "2"]) == 1
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith("ci-multistep (diagnostic, not a claim of the paper): VIOLATED")
    assert "eq. 16 holds" in first and "Theorems 5-7 do not apply to this model" in first
    assert "not a counterexample" in first
    assert main(["check", "ci-multistep", "ring:cells=3,k=1", "--horizon", "2", "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["source"] == "diagnostic"
    assert main(["check", "thm5-submodular", "ring:cells=3,k=1", "--horizon", "1"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith("thm5-submodular: HOLDS") and "diagnostic" not in first


def test_sweep_summary_lines_count_the_paper_and_the_diagnostics_apart():
    from proofs_checks.sweep import summary_lines

    rows = [{"claim": "thm5-submodular", "source": "paper", "verdict": "vacuous"},
            {"claim": "ci-multistep", "source": "diagnostic", "verdict": "violated"},
            {"claim": "ci-multistep", "source": "diagnostic", "verdict": "violated"}]
    paper, diag = summary_lines(rows)
    assert paper.startswith("**claims of the paper: 1 run: vacuous 1**") and "violated" not in paper
    assert diag.startswith("**diagnostics (not claims of the paper): 2 runs: violated 2**")


def test_a_report_without_by_source_counts_its_results_by_their_checks_source(tmp_path):
    """One fallback (``report._by_source``) for the headline and report.md: a report written before
    ``summary.by_source`` and ``source`` existed prints the same counts as a current one."""
    report = build_report(_records(tmp_path))
    old = json.loads(json.dumps(report))
    del old["summary"]["by_source"]
    for r in old["results"]:
        r.pop("source", None)
        r.get("result", {}).pop("source", None)
    for v in old["summary"].get("violated", []):      # the violated rows of the headline: the check's source
        v.pop("source", None)
    assert headline(old) == headline(report)
    assert markdown(old) == markdown(report)
    # negative control: a report that drops its results as well has nothing to count for either source
    empty = dict(old, results=[])
    assert "claims of the paper: 0 checks" in headline(empty)
