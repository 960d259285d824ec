r"""Theorem 3 (``theorem1``, Section 6.1; Nemhauser, Wolsey & Fisher 1978): one greedy maximisation.

    *If* :math:`Q^\pi_t(b, \mathfrak a)` *is non-negative, monotone and submodular in*
    :math:`\mathfrak a`, *then for all b* (eq. ``greedyGuarantee``)

    .. math:: Q^\pi_t(b, \mathfrak a^G) \ \ge\ (1 - e^{-1})\, Q^\pi_t(b, \mathfrak a^*),

    with :math:`\mathfrak a^G = \texttt{greedy-argmax}(Q^\pi_t(b,\cdot), A^+, K)` and
    :math:`\mathfrak a^* = \arg\max_{\mathfrak a \in A} Q^\pi_t(b, \mathfrak a)`.

Each case is one set function :math:`Q_t(b, \cdot)` (V*, V^G, open-loop and adaptive π; every belief
of the set; t = 1..h). Its hypotheses are decided exhaustively on the lattice; the conclusion is
judged on the cases where they hold. ρ = −H makes Q negative, so by default the check adds the
shift that makes ρ ≥ 0 (``shift="corrected"``, +log|S| for −H; see :mod:`proofs_checks._common`),
which changes neither the greedy set nor the lattice properties.
"""

from __future__ import annotations

import numpy as np

from apverify import maximize, setfun
from apverify.bounds import nemhauser_ratio
from apverify.setfun import gamma_n
from proofs_checks._rounding import at_most, ratio_error, sign_status
from apverify.claims import Claim
from proofs_checks._common import (Record, beliefs_and_policies, case_witness, conclusion_of, fl, lattice_check,
                                   lattice_status, per_case_verdict, q_cases, reject_options, shift_amount,
                                   shift_weight)

__all__ = ["Theorem3Nemhauser", "greedy_vs_optimum", "HYPOTHESES"]

HYPOTHESES = ("non-negative", "monotone", "submodular")


def greedy_vs_optimum(values, K: int, mode: str = "at_most") -> tuple:
    """(greedy set, Q(greedy), optimal set, Q(optimal)) of a Q table over the sensor lattice."""
    f = setfun.SetFunction(np.asarray(values, float))
    g = maximize.greedy_argmax(f, K)
    o = maximize.exhaustive_argmax(f, K, mode=mode)
    return g.selected, float(g.value), o.selected, float(o.value)


def lattice_records(model, cases, *, shift, tol, ratio, terminal=None):
    """One :class:`Record` per case: the three hypotheses and Q(a^G) ≥ ratio · Q(a*)."""
    records, ratios, gaps = [], [], []
    K = model.budget
    for c in cases:
        s = shift * shift_weight(model, c.t, terminal)
        vals = c.values + s
        mono = lattice_check(vals, "monotone", tol=tol, rounding=c.rounding)
        sub = lattice_check(vals, "submodular", tol=tol, rounding=c.rounding)
        scale = float(np.max(np.abs(vals)))
        # floors from the case's derived rounding (proofs_checks._rounding): Q's sign, r Q(a*) - Q(a^G)
        nonneg = sign_status(c.rounding, c.t, float(vals.min()), s, scale, tol=tol)
        gset, gval, oset, oval = greedy_vs_optimum(vals, K, model.budget_mode)
        margin = gval - ratio * oval
        err = ratio_error(c.rounding, c.t, oval, gval, s, ratio, gamma_n(4))   # 1 - 1/e within 4 roundings
        ok = conclusion_of(at_most(ratio * oval, gval, scale, err, tol=tol))
        if oval > 0:
            ratios.append(gval / oval)
        gaps.append(oval - gval)
        w = case_witness(model, c, greedy_set=list(gset), greedy_value=gval, optimal_set=list(oset),
                         optimal_value=oval, bound=ratio * oval, ratio=(gval / oval if oval else np.nan),
                         min_Q=float(vals.min()), shift=s, monotone=mono.verdict, submodular=sub.verdict)
        records.append(Record({"non-negative": nonneg, "monotone": lattice_status(mono),
                               "submodular": lattice_status(sub)}, ok, margin, w, c.policy.family))
    return records, ratios, gaps


class Theorem3Nemhauser(Claim):
    """Theorem 3: greedy-argmax is within 1 − 1/e of the optimum on non-negative monotone submodular Q."""

    id = "thm3-nemhauser"
    #: a statement the paper makes (docs/claims.md, "Which checks are claims of the paper")
    source = "paper"
    title = "One greedy maximisation is within 1 - 1/e of the optimum (Theorem 3)"
    statement = ("If Q^pi_t(b, a) is non-negative, monotone and submodular in a, then for all b "
                 "Q^pi_t(b, a^G) >= (1 - e^-1) Q^pi_t(b, a*) (Theorem 3, eq. greedyGuarantee)")
    reference = "Section 6.1, Theorem 3 (theorem1); Nemhauser, Wolsey & Fisher (1978)"

    def check(self, model, *, horizon=2, seed=0, beliefs=3, policies="all", n_open_loop=2, n_adaptive=2,
              shift="corrected", tol=None, terminal=None, assume=(), inject=None, **options):
        """Measure eq. ``greedyGuarantee`` on every case.

        Parameters
        ----------
        shift : {"corrected", "none", "paper"} or float
            Constant added to ρ (default: the smallest making ρ ≥ 0).
        assume : list of str
            Hypotheses taken as given (names of :data:`HYPOTHESES`).
        inject : callable, optional
            ``inject(name, t, policy, Q) -> Q`` transforms the Q tables (negative controls).
        """
        reject_options(options)
        c = shift_amount(model, shift)
        B, specs = beliefs_and_policies(model, horizon, seed, beliefs=beliefs, policies=policies,
                                        n_open_loop=n_open_loop, n_adaptive=n_adaptive)
        cases = q_cases(model, B, horizon, specs, terminal=terminal, inject=inject)
        ratio = nemhauser_ratio()
        records, ratios, gaps = lattice_records(model, cases, shift=c, tol=tol, ratio=ratio, terminal=terminal)
        hyps, conclusion, witness, figs = per_case_verdict(records, HYPOTHESES, assume=assume)
        judged = [r for r in records if all(r.hypotheses[k] == "holds" or k in assume for k in HYPOTHESES)]
        jr = [r.witness["ratio"] for r in judged if r.witness["optimal_value"] > 0]
        figures = {"worst_ratio": fl(min(jr)) if jr else None, "bound": fl(ratio),
                   "bound_finite_K": fl(nemhauser_ratio(max(model.budget, 1))),
                   "worst_ratio_all_cases": fl(min(ratios)) if ratios else None,
                   "worst_gap": fl(max(gaps)) if gaps else None, "shift": fl(c), **figs,
                   "beliefs": len(B), "policies": [s.name for s in specs]}
        notes = [f"greedy-argmax takes exactly K = {model.budget} steps (Algorithm 1); a* maximises over "
                 f"|a| {'<=' if model.budget_mode == 'at_most' else '=='} K",
                 f"rho shifted by {c:.6g} (shift={shift!r}); Q_t shifts by that times sum_k gamma^k"]
        return self.result(model, hyps, conclusion, horizon=horizon, seed=seed, figures=figures,
                           witness=witness, notes=notes, beliefs=len(B), belief_set=B)
