r"""Per-case conclusions and verdicts of a claim check quantified over cases.

* **Lattice conclusions** (:func:`lattice_check`, :func:`lattice_status`, :func:`conclusion_of`).
* **Verdicts per case** (:func:`per_case_verdict`): a claim "hypotheses ⇒ conclusion" quantified
  over cases is violated by a case whose hypotheses hold and whose conclusion fails.
* **Witnesses** (:func:`case_witness`): belief, t, which Q (and the policy), the sets and numbers.
"""


from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from apverify import setfun
from apverify.claims import Hypothesis
from proofs_checks._cases import Case
from proofs_checks._format import element_names, fl


# --------------------------------------------------------------------------- lattice checks

def lattice_check(values, prop: str, *, shift: float = 0.0, tol=None, max_size=None, claimed=0, family=None,
                  rounding=None):
    """A :mod:`apverify.setfun` check of ``values + shift`` over the lattice (NaN sets excluded);
    ``family`` (bool array over masks) restricts the sets that may appear in an inequality. ``rounding``
    (:class:`proofs_checks._rounding.TreeRounding`, e.g. a case's) sets the operation count of the
    rounding floor from the computation that produced the values; without it setfun's default applies."""
    vals = np.asarray(values, float)
    defined = ~np.isnan(vals)
    if family is not None:
        defined &= np.asarray(family, bool)
    f = setfun.SetFunction(np.where(defined, vals + shift, 0.0))
    feas = None if defined.all() else defined
    n_terms = 2 if prop == "monotone" else 4
    n_ops = None if rounding is None else rounding.n_ops(f.scale(), n_terms)
    if prop == "submodular":
        return setfun.check_submodular(f, tol=tol, feasible=feas, max_size=max_size, n_ops=n_ops)
    if prop == "monotone":
        return setfun.check_monotone(f, tol=tol, feasible=feas, max_size=max_size, n_ops=n_ops)
    if prop == "epsilon":
        return setfun.epsilon_submodularity(f, claimed=claimed, tol=tol, feasible=feas, max_size=max_size,
                                            n_ops=n_ops)
    raise ValueError(f"lattice_check.prop: unknown {prop!r}")


def lattice_status(result) -> str:
    """A :func:`lattice_check` result as a hypothesis status: ``holds``, ``fails`` or ``undecided``
    (a float failure within the band around the tolerance, :mod:`apverify.setfun`); a check with no
    inequality to test holds vacuously."""
    return setfun.STATUS_OF[result.verdict]


def conclusion_of(status: str):
    """A three-valued status as a conclusion: ``True``, ``False`` or ``None`` (undecided)."""
    return {"holds": True, "fails": False, "undecided": None}[status]

# --------------------------------------------------------------------------- verdicts

@dataclass
class Record:
    """One case of a claim quantified over cases: hypotheses, conclusion, slack, witness."""

    hypotheses: dict
    conclusion: bool
    margin: float
    witness: dict
    group: str = ""


def _status(v) -> str:
    if isinstance(v, str):
        return v
    return "holds" if v else "fails"


def per_case_verdict(records: Sequence[Record], names: Sequence[str], *, assume: Iterable[str] = (),
                     reasons: dict | None = None, methods: dict | None = None, scope: dict | None = None):
    """Hypotheses, conclusion and witness of "for every case: hypotheses ⇒ conclusion".

    A record's hypotheses are ``True``/``False`` or ``"holds"``/``"fails"``/``"undecided"``, each
    decided by ``methods[name]`` (default ``"exact"``: exhaustive on the case); its conclusion is
    ``True``, ``False`` or ``None`` (undecided: a float comparison within the band of
    :mod:`apverify.setfun`). Names in ``assume`` are taken as given. Each case is

    * a **counterexample** — every hypothesis holds and the conclusion is ``False``;
    * **open** — no hypothesis fails, it is not a counterexample, and the conclusion is not ``True``
      (a hypothesis undecided with a false or undecided conclusion, or every hypothesis holding
      with an undecided conclusion);
    * **satisfied** otherwise (a hypothesis fails, or the conclusion is ``True``).

    One counterexample makes the claim ``violated`` (every hypothesis reported ``holds``, the
    conclusion ``False``), whatever the open cases. Else an open case makes it ``inconclusive``
    (the hypotheses undecided on an open case reported ``undecided``, the conclusion ``False`` if an
    open case's is, else ``None``). Else the implication holds on every case: ``holds`` when some
    case has every hypothesis decided true (the conclusion is judged on those cases, which the
    reason counts), and otherwise each hypothesis is reported as measured (failed somewhere →
    ``fails``, so ``vacuous``; else undecided somewhere → ``undecided``).

    The witness is the counterexample (or, when there is none, the open case with a false
    conclusion) of smallest margin, the first in the order of ``records`` among equal margins.

    Returns ``(hypotheses, conclusion, witness, figures)``.
    """
    assume = set(assume)
    reasons = reasons or {}
    methods = methods or {}
    scope = dict(scope or {})
    n = len(records)
    if n == 0:
        return [Hypothesis("cases", False, "no case was measured")], None, None, {"n_cases": 0}

    def st(r, k):
        return "holds" if k in assume else _status(r.hypotheses.get(k, True))

    stats = [[st(r, k) for k in names] for r in records]
    ok = [all(x == "holds" for x in row) for row in stats]
    refuted = ["fails" in row for row in stats]
    judged = [r for r, o in zip(records, ok) if o]
    counter = [r for r, o in zip(records, ok) if o and r.conclusion is False]
    open_idx = [i for i, r in enumerate(records)
                if not refuted[i] and r.conclusion is not True and not (ok[i] and r.conclusion is False)]
    open_ = [records[i] for i in open_idx]
    counts = {k: sum(_status(r.hypotheses.get(k, True)) == "holds" for r in records) for k in names}
    hyps = [_reported_hypothesis(k, [row[j] for row in stats], records, counts[k], k in assume,
                                 f"; {reasons[k]}" if k in reasons else "", methods.get(k, "exact"), scope,
                                 counter, open_idx, judged)
            for j, k in enumerate(names)]
    if counter:
        conclusion = False
    elif open_:
        conclusion = False if any(r.conclusion is False for r in open_) else None
    else:
        pool = judged if judged else list(records)
        conclusion = all(r.conclusion is True for r in pool)
    failing = counter or [r for r in open_ if r.conclusion is False]
    if not failing and not counter and not open_ and not judged:
        failing = [r for r in records if r.conclusion is False]
    witness = min(failing, key=lambda r: r.margin).witness if failing else None
    figures = _case_figures(records, ok, judged, counter, open_)
    return hyps, conclusion, witness, figures


def _reported_hypothesis(k, col, records, count, assumed_, extra, how, scope, counter, open_idx, judged) -> Hypothesis:
    """How :func:`per_case_verdict` reports hypothesis ``k`` (its docstring): ``col`` its status on
    each case, ``count`` the cases where it holds, ``extra`` the caller's reason ("; ..." or "")."""
    n = len(records)
    sc = dict(scope, cases=f"{count}/{n}")
    if assumed_:
        measured_col = [_status(r.hypotheses.get(k, True)) for r in records]
        measured = "fails" if "fails" in measured_col else ("undecided" if "undecided" in measured_col else "holds")
        return Hypothesis(k, True, f"assumed by the caller (measured: holds on {count}/{n} cases){extra}",
                          "assumed", dict(sc, measured=measured, measured_reason=f"holds on {count}/{n} cases"))
    if counter:
        status = "holds"
        note = f"; decided true on each of the {len(counter)} counterexample cases"
    elif open_idx:
        status = "undecided" if any(col[i] == "undecided" for i in open_idx) else "holds"
        note = "" if status == "holds" else f"; undecided on {sum(col[i] == 'undecided' for i in open_idx)} " \
            "case(s) whose conclusion is not decided true"
    elif judged:
        status = "holds"
        note = "" if count == n else f"; the conclusion is judged on the {len(judged)} cases where every hypothesis holds"
    else:
        status = "fails" if "fails" in col else ("undecided" if "undecided" in col else "holds")
        note = ""
    return Hypothesis(k, status, f"holds on {count}/{n} cases{note}{extra}", how,
                      dict(sc, judged_cases=len(judged)) if status == "holds" else sc)


def _case_figures(records, ok, judged, counter, open_) -> dict:
    """The counts and margins :func:`per_case_verdict` reports."""
    figures = {"n_cases": len(records), "n_cases_hypotheses_hold": len(judged),
               "n_counterexample_cases": len(counter),
               "n_cases_undecided_and_conclusion_fails": sum(r.conclusion is False for r in open_),
               "n_cases_conclusion_undecided": sum(r.conclusion is None for r in records),
               "conclusion_on_all_cases": all(r.conclusion is True for r in records),
               "n_conclusion_failures_all_cases": sum(r.conclusion is False for r in records),
               "worst_margin_judged": fl(min(r.margin for r in judged)) if judged else None,
               "worst_margin_all_cases": fl(min(r.margin for r in records))}
    fails_outside = [r for r, o in zip(records, ok) if not o and r.conclusion is False]
    if fails_outside:
        figures["failure_where_hypotheses_fail"] = min(fails_outside, key=lambda r: r.margin).witness
    return figures


def case_witness(model, case: Case, lattice=None, **numbers) -> dict:
    """A JSON-ready witness: the belief, t, which Q (with the policy), the sets and the numbers."""
    names = element_names(model, full=False)
    w = {"t": case.t, "belief_index": case.index, "belief": [fl(x) for x in case.belief],
         "q": case.policy.q_label, "policy": case.policy.description}
    if case.movement is not None:
        w["movement"] = model.movement_names[case.movement]
    if lattice is not None:
        w["X"] = list(lattice.X)
        w["Y"] = list(lattice.Y)
        w["X_names"] = [names[i] for i in lattice.X]
        w["Y_names"] = [names[i] for i in lattice.Y]
        if lattice.e is not None:
            w["e"] = int(lattice.e)
            w["e_name"] = names[lattice.e]
        w["numbers"] = {k: fl(v) for k, v in lattice.numbers.items()}
    for k, v in numbers.items():
        w[k] = fl(v) if not isinstance(v, (list, tuple, dict, str)) else v
    return w
