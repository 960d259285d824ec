r"""Lemma ``eoptimal2`` (appendix, results of Section 6.1): one greedy Bellman backup keeps a (1 − ε) ratio.

    *If for all b,* :math:`\rho(b) \ge 0`, :math:`V^\pi_t(b) \ge (1-\epsilon) V^*_t(b)` *(eq.* ``assum`` *),
    and* :math:`Q^\pi_t(b,\mathfrak a)` *is non-negative, monotone, and submodular in* :math:`\mathfrak a`,
    *then, for* :math:`\epsilon \in [0,1]`,

    .. math:: (\mathfrak B^G V^\pi_t)(b) \ \ge\ (1-e^{-1})(1-\epsilon)\,(\mathfrak B^G V^*_t)(b).

:math:`\mathfrak B^G V(b) = Q(b, \mathfrak a^G)` with :math:`Q(b, \mathfrak a) = \rho(b) + \gamma
\mathbb E_{\mathbf z \mid b, \mathfrak a} V(b^{\mathfrak a, \mathbf z})` and :math:`\mathfrak a^G` =
Algorithm 1 on that Q (the tree's greedy, its tie rule).

**Which Q, which index — the paper is inconsistent.** By eq. ``q-def`` (and Corollary ``Lemma1``, which
writes :math:`\mathfrak B^G V^\pi_{t-1}` with :math:`Q^\pi_t`), the Q of a backup of :math:`V^\pi_t` is
:math:`Q^\pi_{t+1}`. The statement puts its hypotheses on :math:`Q^\pi_t` (the Q whose backup is
:math:`V^\pi_{t-1}`); the proof uses :math:`Q^\pi_{t+1}` (eq. ``toshow`` and Theorem 3 applied to
:math:`Q^\pi_{t+1}(b,\cdot)`) and writes :math:`\mathfrak a^G_* =` greedy on :math:`Q^*_t` where it needs
:math:`Q^*_{t+1}`. Theorem 4 applies the lemma with :math:`V^\pi_t = V^G_{t-1}`, i.e. with the lemma's
index one below the theorem's. This check decides the verdict on the hypotheses **as the statement
prints them** (:math:`Q^\pi_t`, lemma t = 1..h − 1, so that the backed-up values have t + 1 ≤ h
decisions; eq. ``q-def`` defines no :math:`Q^\pi_0`), and reports **the proof's reading**
(:math:`Q^\pi_{t+1}` at b, and eq. ``assum`` at the beliefs the proof uses it) in
``figures.proof_reading``: a case where those hold and the conclusion fails would be an error in the
proof's chain (none is possible: Theorem 3 on :math:`Q^\pi_{t+1}`, then
:math:`Q^\pi_{t+1} \ge (1-\epsilon) Q^*_{t+1}` pointwise), so that figure is a differential check of
the computation itself.

**How each hypothesis is decided** (all are "for all b"; per (t, π), the conclusion per belief):

* ρ ≥ 0: exact, :math:`\min_b \rho(b)` + shift (closed form for −H, an LP for a PWLC ρ;
  :func:`proofs_checks._cases.reward_floor`). The default shift (``corrected``) is the smallest
  making it true; ``shift=none`` with ρ = −H makes it fail (vacuous).
* eq. ``assum``: ε is the smallest ε ∈ [0, 1] making it true at the checked beliefs (``eps="measured"``:
  the case beliefs and their posteriors under the two greedy sets of the conclusion, where the
  conclusion depends on :math:`V^\pi_t, V^*_t`), or Theorem 4's :math:`1-\epsilon = (1-e^{-1})^{2t}` with
  :math:`V^\pi = V^G` (``eps="theorem4"``). It **holds** exactly for π = π\* (:math:`V^\pi \equiv V^*`,
  ε ≥ 0); it **fails** where a checked belief refutes it beyond the band (``theorem4``), or when no
  ε ∈ [0, 1] fits the checked beliefs; otherwise it is **undecided** ("for all b" is not enumerable).
* :math:`Q^\pi_t` non-negative: exact from ρ + shift ≥ 0 (every value is then ≥ 0); else refuted by a
  negative entry at a checked belief, or undecided.
* :math:`Q^\pi_t` monotone, submodular: refuted exactly by a checked belief (the whole lattice); at
  t = 1 decided true for every belief and π by structure when Lemma 4 applies
  (:func:`proofs_checks._convexity.lemma4_structure`: eq. 16 and ρ = −H); otherwise undecided.

A (t, π) whose hypotheses are all decided true is judged at every checked belief: π\* at t = 1 on
models where Lemma 4 applies (there the conclusion reduces to :math:`\mathfrak B^G V^* \ge 0`). Other
(t, π) are satisfied when a hypothesis fails or the conclusion holds, open (inconclusive) when a
hypothesis is undecided and the conclusion fails.
"""

from __future__ import annotations

import math

import numpy as np

from apverify import setfun
from apverify.beliefs import update
from proofs_checks._rounding import VALUES_FLOOR_TEXT
from apverify.claims import Claim, Hypothesis
from apverify.errors import UsageError
from apverify.setfun import mask_to_set
from proofs_checks._common import (PolicySpec, Record, beliefs_and_policies, case_witness, conclusion_of, fl,
                                   lattice_check, lattice_status, lemma4_structure, per_case_verdict,
                                   policy_values, q_rows, reject_options, reward_floor, shift_amount, shift_weight)
from proofs_checks._cases import Case
from apverify.setfun import UNIT_ROUNDOFF, gamma_n
from proofs_checks._rounding import at_most, mixture_rounding, ratio_error, sign_status, tree_rounding
from proofs_checks.thm3_nemhauser import greedy_vs_optimum

__all__ = ["LemmaEOptimal2", "HYPOTHESES", "greedy_backups", "eps_needed", "theorem4_eps"]

HYPOTHESES = ("rho >= 0", "V^pi_t >= (1 - eps) V*_t", "Q^pi_t non-negative", "Q^pi_t monotone",
              "Q^pi_t submodular")
EPS_MODES = ("measured", "theorem4")
_OPT = PolicySpec("optimal", "optimal", "optimal", "V*: exhaustive max in every backup")
_GRD = PolicySpec("greedy", "greedy", "greedy", "VG: greedy-argmax (Algorithm 1) in every backup")
_RATIO = 1.0 - math.exp(-1.0)


def theorem4_eps(t: int) -> float:
    r"""Theorem 4's use of the lemma: :math:`1 - \epsilon = (1 - e^{-1})^{2t}` at the lemma's index t
    (the theorem's t − 1), with :math:`V^\pi_t = V^G_t`."""
    return 1.0 - _RATIO ** (2 * t)


def eps_needed(v_pi, v_star, rtol: float = 1e-12) -> tuple[float, bool]:
    r"""The smallest ε ∈ [0, 1] with :math:`V^\pi \ge (1-\epsilon) V^*` at every point, and whether one
    exists: V* > 0 bounds ε below by 1 − V^π/V*, V* < 0 bounds it above, V* = 0 needs V^π ≥ 0. Values
    within ``rtol`` · max(1, |V|) of 0 count as 0 (rounding decides no refutation)."""
    vp, vs = np.asarray(v_pi, float), np.asarray(v_star, float)
    tiny = rtol * max(1.0, float(np.max(np.abs(np.r_[vp, vs])))) if vp.size else 0.0
    lo, hi = 0.0, 1.0
    pos, neg = vs > tiny, vs < -tiny
    zero = ~(pos | neg)
    if pos.any():
        lo = max(lo, float(np.max(1.0 - vp[pos] / vs[pos])))
    if neg.any():
        hi = min(hi, float(np.min(1.0 - vp[neg] / vs[neg])))
    ok = lo <= hi + rtol and not np.any(vp[zero] < -tiny)
    return min(max(lo, 0.0), 1.0), bool(ok)


def _posteriors(model, b, mask: int) -> np.ndarray:
    """The posteriors :math:`b^{\\mathfrak a, \\mathbf z}` of positive probability for the set ``mask``."""
    a = mask_to_set(mask)
    P, pr = update(np.asarray(b, float)[None], np.asarray(model.transition(a), float),
                   np.asarray(model.observation_matrix(a), float))
    return P[0][pr[0] > 0]


def greedy_backups(model, beliefs, t: int, spec: PolicySpec, *, shift: float = 0.0, terminal=None,
                   inject=None) -> dict:
    r"""Both sides of the conclusion at each belief, for ρ + ``shift``:
    :math:`\mathfrak B^G V^\pi_t = Q^\pi_{t+1}(b, \mathfrak a^G_\pi)` and
    :math:`\mathfrak B^G V^*_t = Q^*_{t+1}(b, \mathfrak a^G_*)` (Algorithm 1 on each table), with the tables
    (shifted), the greedy masks and the optimum of :math:`Q^\pi_{t+1}` over the feasible sets."""
    s1 = shift * shift_weight(model, t + 1, terminal)
    qp = q_rows(model, beliefs, t + 1, spec, terminal=terminal, inject=inject)[0] + s1
    qs = q_rows(model, beliefs, t + 1, _OPT, terminal=terminal, inject=inject)[0] + s1
    K, mode = model.budget, model.budget_mode
    out = {"Qpi": qp, "Qstar": qs, "bg_pi": [], "bg_star": [], "mask_pi": [], "mask_star": [], "opt_pi": []}
    for i in range(len(beliefs)):
        gp, vp, _, op = greedy_vs_optimum(qp[i], K, mode)
        gs, vs, _, _ = greedy_vs_optimum(qs[i], K, mode)
        out["bg_pi"].append(vp)
        out["bg_star"].append(vs)
        out["mask_pi"].append(setfun.set_to_mask(gp))
        out["mask_star"].append(setfun.set_to_mask(gs))
        out["opt_pi"].append(op)
    for k in ("bg_pi", "bg_star", "opt_pi"):
        out[k] = np.asarray(out[k], float)
    return out


def _one_minus_rel(e: float, t: int) -> float:
    r"""Relative error of the computed 1 − ε: ε = 1 − y with y = (1 − 1/e)^{2t} (Theorem 4's ε) is within
    :math:`\gamma_{8t+4}y + u` of its value, and 1 − ε adds one rounding, so relative to 1 − ε ≈ y at most
    :math:`\gamma_{8t+4} + 3u/(1-\varepsilon)` (a measured ε, taken as given, needs only u/(1 − ε)). At ε = 1 the
    factor is 0 and so is the product."""
    return gamma_n(8 * int(t) + 4) + 3 * UNIT_ROUNDOFF / max(1.0 - float(e), 1e-300)


def _values_at(model, points, t, spec, shift, terminal):
    s = shift * shift_weight(model, t, terminal)
    return (np.asarray(policy_values(model, points, t, spec, terminal=terminal), float) + s,
            np.asarray(policy_values(model, points, t, _OPT, terminal=terminal), float) + s)


class LemmaEOptimal2(Claim):
    """Lemma eoptimal2: ρ ≥ 0, V^π_t ≥ (1−ε)V*_t, Q^π_t non-negative monotone submodular
    ⇒ B^G V^π_t ≥ (1−1/e)(1−ε) B^G V*_t."""

    id = "lemma-eoptimal2"
    #: a statement the paper makes (appendix, results from subsection 6.1)
    source = "paper"
    title = "One greedy Bellman backup keeps the ratio: B^G V^pi_t >= (1 - 1/e)(1 - eps) B^G V*_t (Lemma eoptimal2)"
    statement = ("If for all b rho(b) >= 0, V^pi_t(b) >= (1 - eps) V*_t(b), and Q^pi_t(b, a) is non-negative, "
                 "monotone and submodular in a, then for eps in [0, 1] (B^G V^pi_t)(b) >= (1 - e^-1)(1 - eps) "
                 "(B^G V*_t)(b) (Lemma eoptimal2)")
    reference = "Appendix, results from subsection 6.1, Lemma eoptimal2 (used in the proof of Theorem 4)"
    tolerance = {"value": 1e-10, "kind": "relative",
                 "applies_to": "B^G V^pi_t(b) - (1-1/e)(1-eps) B^G V*_t(b) and eq. assum, scaled by max(1, |Q|)",
                 "floor": VALUES_FLOOR_TEXT}

    def default_instances(self):
        return ["ring:cells=3,k=1", "ring:cells=4,k=2", "ring:cells=4,k=1,p=0.9,stay=1.0"]

    def check(self, model, *, horizon=2, seed=0, beliefs=3, eps="measured", shift="corrected", policies="all",
              n_open_loop=2, n_adaptive=2, tol=None, terminal=None, assume=(), inject=None, **options):
        """Measure the lemma at lemma index t = 1..horizon − 1 (backups of t + 1 ≤ horizon decisions).

        Parameters
        ----------
        eps : {"measured", "theorem4"}
            ε of each (t, π): the smallest fitting the checked beliefs, or Theorem 4's
            1 − (1 − 1/e)^{2t} with V^π = V^G (``policies`` is then ignored).
        shift : {"corrected", "none", "paper"} or float
            Constant added to ρ (default: the smallest making ρ ≥ 0).
        policies : {"all", "proof"} or families joined by "+"
            The π of V^π_t (V* included, the case the statement's hypotheses decide).
        assume : list of str
            Hypotheses taken as given (negative controls; the row is then conditional).
        inject : callable, optional
            ``inject("Q", t, policy, Q) -> Q`` transforms every Q table (negative controls).
        """
        reject_options(options)
        if eps not in EPS_MODES:
            raise UsageError(f"option eps: expected one of {', '.join(EPS_MODES)}, found {eps!r}")
        eps_mode = eps
        if getattr(model, "has_movements", False):
            raise UsageError("lemma-eoptimal2: models with movement actions are not supported (sensor selection only)")
        c = shift_amount(model, shift)
        B, specs = beliefs_and_policies(model, horizon, seed, beliefs=beliefs, policies=policies,
                                        n_open_loop=n_open_loop, n_adaptive=n_adaptive)
        if eps_mode == "theorem4":
            specs = [_GRD]
        if horizon < 2:
            hyp = Hypothesis("a lemma index t >= 1 with t + 1 <= horizon", "fails",
                             f"horizon {horizon}: the backups B^G V_t have t + 1 <= horizon decisions, so only t = 0 "
                             "remains, where the statement's Q^pi_0 is undefined (eq. q-def defines Q_t for t >= 1)",
                             "exact", {"t": "0"})
            return self.result(model, [hyp], None, horizon=horizon, seed=seed, beliefs=len(B), belief_set=B,
                               notes=["run with --horizon 2 or more"])
        floor = reward_floor(model.belief_reward, model.n_states) + c
        rho_status = setfun.decide_at_most(-floor, 0.0, 1.0, tol=tol)
        structure = {h.name: h for h in lemma4_structure(model, 1, terminal)}
        records, proof_records, eps_by = [], [], {}
        for t in range(1, horizon):
            for spec in specs:
                recs, prec, e = self._cases_at(model, B, t, spec, c=c, eps_mode=eps_mode, tol=tol, terminal=terminal,
                                               inject=inject, rho_status=rho_status, floor=floor,
                                               structure=structure if t == 1 else {})
                records += recs
                proof_records += prec
                eps_by[f"{spec.name}@t={t}"] = fl(e)
        # per case, a status is exact (holds/fails) or undecided; the verdict rule reads them as such
        hyps, conclusion, witness, figs = per_case_verdict(
            records, HYPOTHESES, assume=assume,
            scope={"reading": "the statement's Q^pi_t (lemma index t = 1..h-1); the proof's Q^pi_{t+1} is in "
                              "figures.proof_reading"})
        judged = [r for r in records if all(r.hypotheses[k] == "holds" or k in assume for k in HYPOTHESES)]
        figures = {"eps_mode": eps_mode, "eps_by_policy_t": eps_by, "shift": fl(c), "rho_floor": fl(floor),
                   "smallest_slack_judged": fl(min(r.margin for r in judged)) if judged else None,
                   "smallest_slack_all_cases": fl(min(r.margin for r in records)) if records else None,
                   "worst_ratio_all_cases": _worst_ratio(records),
                   "proof_reading": _proof_summary(proof_records), **figs, "beliefs": len(B),
                   "policies": [s.name for s in specs]}
        notes = [f"rho + {c:.6g} (shift={shift!r}); lemma index t = 1..{horizon - 1}: B^G V_t = Q_(t+1)(b, a^G), "
                 "Algorithm 1 on each Q table (ties to the lowest index)",
                 "hypotheses as the statement prints them (Q^pi_t); figures.proof_reading: Q^pi_(t+1) at b and eq. "
                 "assum at the posteriors of a^G_* (the proof's reading), with its own eps"]
        if eps_mode == "theorem4":
            notes.append("eps = 1 - (1 - 1/e)^(2t), V^pi = V^G: the lemma as Theorem 4's proof applies it")
        w = min(records, key=lambda r: r.margin) if records else None
        text = (f"smallest slack B^G V^pi - (1-1/e)(1-eps) B^G V* = {w.margin:.4g} at {w.witness['q']}, t = "
                f"{w.witness['t']}, b{w.witness['belief_index']}" if w else "no case")
        domain = (f"lemma index t = 1..{horizon - 1} (backups of t + 1 <= {horizon} decisions); {len(B)} beliefs (the "
                  f"initial belief and {len(B) - 1} reachable, seed {seed}); value functions "
                  + ", ".join(s.name for s in specs))
        return self.result(model, hyps, conclusion, horizon=horizon, seed=seed, figures=figures, witness=witness,
                           notes=notes, conclusion_text=text, beliefs=len(B), belief_set=B, domain=domain,
                           tolerance=dict(self.tolerance, value=1e-10 if tol is None else tol))

    def _cases_at(self, model, B, t, spec, *, c, eps_mode, tol, terminal, inject, rho_status, floor, structure):
        """The records of (t, π) at every belief: the statement's reading and the proof's."""
        bg = greedy_backups(model, B, t, spec, shift=c, terminal=terminal, inject=inject)
        q_stmt = q_rows(model, B, t, spec, terminal=terminal, inject=inject)[0] + c * shift_weight(model, t, terminal)
        # eq. assum at the checked beliefs: the case beliefs and the posteriors of both greedy sets
        post_pi = [_posteriors(model, b, bg["mask_pi"][i]) for i, b in enumerate(B)]
        post_star = [_posteriors(model, b, bg["mask_star"][i]) for i, b in enumerate(B)]
        posts = [np.vstack([p, q]) for p, q in zip(post_pi, post_star)]
        pts = np.vstack([B] + posts)
        vp, vs = _values_at(model, pts, t, spec, c, terminal)
        scale_v = max(1.0, float(np.max(np.abs(np.r_[vp, vs]))))
        if eps_mode == "theorem4":
            e = theorem4_eps(t)
            # floor: values with t decisions at the beliefs and their posteriors (one update more: mixture_rounding),
            # shifted; 1 - eps, y = (1 - 1/e)^(2t) within gamma_(8t+4) relative, then 1 - (1 - y): two roundings of
            # at most u each, relative 2u/y more, 3u/y with the second order (proofs_checks._rounding)
            r_pts, s_t = mixture_rounding(model, t, terminal=terminal), c * shift_weight(model, t, terminal)
            errs = ratio_error(r_pts, t, vs, vp, s_t, 1 - e, _one_minus_rel(e, t))
            errs = [None] * len(vp) if errs is None else errs
            st = {at_most((1 - e) * float(y), float(x), scale_v, er, tol=tol) for x, y, er in zip(vp, vs, errs)}
            v_status = "fails" if "fails" in st else "undecided"
        else:
            e, fits = eps_needed(vp, vs)
            v_status = "holds" if spec.kind == "optimal" else ("undecided" if fits else "fails")
        if spec.kind == "optimal" and eps_mode == "measured":
            e = 0.0
        # the statement's Q^pi_t hypotheses, "for all b": refuted at a checked belief, else by structure at t = 1
        r_t, r_next = tree_rounding(model, t, terminal=terminal), tree_rounding(model, t + 1, terminal=terminal)
        mono_rows = [lattice_status(lattice_check(q_stmt[i], "monotone", tol=tol, rounding=r_t)) for i in range(len(B))]
        sub_rows = [lattice_status(lattice_check(q_stmt[i], "submodular", tol=tol, rounding=r_t))
                    for i in range(len(B))]
        q_scale = max(1.0, float(np.nanmax(np.abs(q_stmt))))
        nonneg = ("holds" if rho_status == "holds" else   # floor: Q_t's derived rounding, shifted
                  sign_status(r_t, t, float(np.nanmin(q_stmt)), c * shift_weight(model, t, terminal), q_scale, tol=tol))
        if nonneg == "holds" and rho_status != "holds":
            nonneg = "undecided"   # non-negative at the checked beliefs only

        def for_all_b(rows, name):
            if "fails" in rows:
                return "fails"
            h = structure.get(name)
            return "holds" if h is not None and h.status == "holds" else "undecided"

        hyp = {"rho >= 0": "holds" if rho_status == "holds" else ("fails" if rho_status == "fails" else "undecided"),
               "V^pi_t >= (1 - eps) V*_t": v_status, "Q^pi_t non-negative": nonneg,
               "Q^pi_t monotone": for_all_b(mono_rows, "monotone"),
               "Q^pi_t submodular": for_all_b(sub_rows, "submodular")}
        records, proof = [], []
        off = len(B)
        for i, b in enumerate(B):
            n = len(posts[i])
            lhs, rhs = float(bg["bg_pi"][i]), _RATIO * (1 - e) * float(bg["bg_star"][i])
            sc = max(1.0, float(np.nanmax(np.abs(bg["Qpi"][i]))), float(np.nanmax(np.abs(bg["Qstar"][i]))))
            # both backups have t + 1 decisions, shifted; r = (1 - 1/e)(1 - eps): 1 - 1/e within 4 roundings
            s1 = c * shift_weight(model, t + 1, terminal)
            err = ratio_error(r_next, t + 1, float(bg["bg_star"][i]), lhs, s1, _RATIO * (1 - e),
                              gamma_n(5) + _one_minus_rel(e, t))
            ok = conclusion_of(at_most(rhs, lhs, sc, err, tol=tol))
            case = Case(t, i, np.asarray(b, float), spec, bg["Qpi"][i])
            w = case_witness(model, case, greedy_set_pi=list(mask_to_set(bg["mask_pi"][i])),
                             greedy_set_star=list(mask_to_set(bg["mask_star"][i])), BG_V_pi=lhs,
                             BG_V_star=float(bg["bg_star"][i]), eps=e, bound=rhs, shift=c,
                             q=f"B^G {spec.v_label}_{t}")
            records.append(Record(dict(hyp), ok, lhs - rhs, w, spec.family))
            # the proof's reading: Q^pi_(t+1)(b, .) at b, eq. assum at the posteriors of a^G_* (where it is used)
            qn = bg["Qpi"][i]
            star_rows = slice(off + n - len(post_star[i]), off + n)
            e_loc, fits = eps_needed(vp[star_rows], vs[star_rows])
            rhs_loc = _RATIO * (1 - e_loc) * float(bg["bg_star"][i])
            qsc = max(1.0, float(np.nanmax(np.abs(qn))))
            ph = {"rho >= 0": hyp["rho >= 0"], "eq. assum at the posteriors of a^G_*": "holds" if fits else "fails",
                  "Q^pi_(t+1) non-negative": sign_status(r_next, t + 1, float(np.nanmin(qn)),
                                                         c * shift_weight(model, t + 1, terminal), qsc, tol=tol),
                  "Q^pi_(t+1) monotone": lattice_status(lattice_check(qn, "monotone", tol=tol, rounding=r_next)),
                  "Q^pi_(t+1) submodular": lattice_status(lattice_check(qn, "submodular", tol=tol, rounding=r_next))}
            err_loc = ratio_error(r_next, t + 1, float(bg["bg_star"][i]), lhs, s1, _RATIO * (1 - e_loc),
                                  gamma_n(5) + _one_minus_rel(e_loc, t))
            pok = conclusion_of(at_most(rhs_loc, lhs, sc, err_loc, tol=tol))
            proof.append(Record(ph, pok, lhs - rhs_loc, dict(w, eps=fl(e_loc), bound=fl(rhs_loc)), spec.family))
            off += n
        return records, proof, e


def _worst_ratio(records):
    vals = [r.witness["BG_V_pi"] / r.witness["BG_V_star"] for r in records if r.witness.get("BG_V_star", 0) > 0]
    return fl(min(vals)) if vals else None


def _proof_summary(records) -> dict:
    """Counts of the proof's reading: cases where every local hypothesis holds, and failures among them."""
    hold = [r for r in records if all(v == "holds" for v in r.hypotheses.values())]
    bad = [r for r in hold if r.conclusion is False]
    return {"n_cases": len(records), "n_cases_hypotheses_hold": len(hold), "n_counterexample_cases": len(bad),
            "n_conclusion_undecided": sum(r.conclusion is None for r in hold),
            "smallest_slack_where_hypotheses_hold": fl(min(r.margin for r in hold)) if hold else None,
            "max_eps_local": fl(max(r.witness["eps"] for r in records)) if records else None,
            "witness": min(bad, key=lambda r: r.margin).witness if bad else None,
            "hypotheses": list(records[0].hypotheses) if records else []}
