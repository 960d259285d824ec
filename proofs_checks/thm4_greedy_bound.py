r"""Theorem 4 (``th:bound``, Section 6.1 and appendix): greedy Bellman backups against the optimum.

    *If for all policies* π, :math:`Q^\pi_t(b, \mathfrak a)` *is non-negative, monotone and
    submodular in* :math:`\mathfrak a`, *then for all b* (eq. ``bound``)

    .. math:: V^G_t(b) \ \ge\ (1 - e^{-1})^{2t}\, V^*_t(b).

Measured: :math:`V^*_t` and :math:`V^G_t` (exhaustive tree, Algorithm 1 in every backup of V^G) at
every belief of the set, t = 1..h; ``ratio_by_t`` is the smallest :math:`V^G_t / V^*_t` per t, drawn
against :math:`(1-e^{-1})^{2t}` and against the tighter :math:`(1-e^{-1})^t` (not claimed), always
with the corrected shift (the only one under which the ratio is meaningful; the verdict's shift is
in ``ratio_by_t_verdict_shift`` and ``by_shift``).

**Which values.** With :math:`\rho = -H` every value is ≤ 0 and :math:`V^G \le V^* \le 0`, so
:math:`(1-e^{-1})^{2t} V^* > V^*` ≥ :math:`V^G` whenever :math:`V^* < 0`: the inequality fails for the
trivial reason that the bound multiplies a negative number by a factor below 1, and
:math:`V^G/V^*` ≥ 1 measures the loss inverted. The theorem needs non-negative values; the paper's
Section 6.2 adds a constant to −H "to guarantee non-negativity". The meaningful comparison, and this
check's default (``shift="corrected"``), adds :math:`+\log|S|` (the smallest constant making ρ ≥ 0);
equivalently it measures :math:`(V^G_t - V^{\min}_t)/(V^*_t - V^{\min}_t)` with the worst possible
value :math:`V^{\min}_t = -\log|S|\sum_{k\le t}\gamma^k`. The figures ``by_shift`` report the same
numbers with no shift and with the paper's shift :math:`\log(1/|S|)` (Theorem 6).

**Hypotheses.** Non-negativity for all π follows exactly from ρ + shift ≥ 0 on the simplex. "For
all π" monotone and submodular cannot be enumerated: a measured Q^π that fails one (decided
exhaustively on the lattice) makes the hypothesis fail, and so does a *constructed* policy for
t ≥ 2 (:func:`~proofs_checks._common.switching_policy_monotonicity`: best sensor set at the posteriors of
X, worst at those of X + e, so Q^π_t(b, X) > Q^π_t(b, X + e) — exact); none failing leaves it
``undecided`` (sampled policies and beliefs), so the verdict is at best ``inconclusive``. The proof (Lemma ``eoptimal2`` with
:math:`V^\pi = V^G_{t-1}` and Corollary ``Lemma1`` with :math:`V^*_{t-1}`) uses only :math:`Q^G_t` and
:math:`Q^*_t`, so ``policies="proof"`` (default) tests those, ``policies="all"`` adds sampled
open-loop and adaptive policies, at every belief of the set and t = 1..h.
"""

from __future__ import annotations

import math

import numpy as np

from apverify import setfun
from apverify.bounds import conjectured_greedy_bellman_ratio, greedy_bellman_ratio
from proofs_checks._rounding import VALUES_FLOOR_TEXT
from apverify.claims import Claim, Hypothesis
from apverify.errors import UsageError
from apverify.setfun import gamma_n
from proofs_checks._rounding import at_most, tree_rounding, value_error
from proofs_checks._rounding import ratio_error as rounding_ratio_error
from proofs_checks._common import (PolicySpec, SHIFTS, assumed, beliefs_and_policies, fl, lattice_check,
                                   policy_values, q_cases, reject_options, reward_floor, shift_amount,
                                   shift_weight, refute_by_construction, switching_policy_monotonicity,
                                   decide_by_structure, lemma4_structure)

__all__ = ["Theorem4GreedyBound", "greedy_bound_table", "shifted_comparison", "q_hypotheses", "plot_ratios",
           "bound_errors", "ratio_error"]

_OPT = PolicySpec("optimal", "optimal", "optimal", "V*: exhaustive max in every backup")
_GRD = PolicySpec("greedy", "greedy", "greedy", "VG: greedy-argmax (Algorithm 1) in every backup")


def greedy_bound_table(model, beliefs, horizon: int, *, terminal=None, inject=None) -> dict:
    """``{t: (V*_t, V^G_t)}`` at the beliefs for t = 1..horizon (unshifted ρ)."""
    out = {}
    for t in range(1, horizon + 1):
        vs = policy_values(model, beliefs, t, _OPT, terminal=terminal)
        vg = policy_values(model, beliefs, t, _GRD, terminal=terminal)
        if inject is not None:
            vs = np.asarray(inject("V", t, "optimal", vs), float)
            vg = np.asarray(inject("V", t, "greedy", vg), float)
        out[t] = (vs, vg)
    return out


def _all_at_most(lhs, rhs, scale, error=None, tol=None):
    """``lhs <= rhs`` at every belief, three-valued (:func:`apverify.setfun.decide_at_most`, tolerance
    1e-10 relative to max(1, |V*_t(b)|)): ``False`` if it fails beyond the band at some belief, ``None``
    if it is undecided at some belief and fails at none, else ``True``. ``error`` (per belief): a proven
    bound on the rounding of lhs − rhs (:mod:`proofs_checks._rounding`), below which no failure counts;
    ``None``: setfun's default floor."""
    err = [None] * len(lhs) if error is None else np.broadcast_to(np.asarray(error, float), np.shape(lhs))
    st = {at_most(float(x), float(y), float(s), e, tol=tol) for x, y, s, e in zip(lhs, rhs, scale, err)}
    return False if "fails" in st else (None if "undecided" in st else True)


def ratio_error(t: int) -> float:
    r"""Relative error of the computed :math:`(1-e^{-1})^{2t}` and :math:`(1-e^{-1})^{t}` of
    :mod:`apverify.bounds`: :math:`1 - e^{-1}` within 4 roundings, a power within one ulp (2u) times
    the exponent's growth, so at most :math:`\gamma_{8t+4}`."""
    return gamma_n(8 * int(t) + 4)


def bound_errors(model, t: int, a, g, shift: float, ratio: float, *, terminal=None):
    r"""Per belief, a proven bound on the rounding of :math:`r\hat a - \hat g` for shifted tree values
    a = V*_t + c W_t, g = V^G_t + c W_t with t decisions (both computed values' errors, the product by the
    computed r and the subtraction; :func:`proofs_checks._rounding.ratio_error`), or ``None`` where the
    reward's rounding is not derived."""
    return rounding_ratio_error(tree_rounding(model, t, terminal=terminal), t, a, g, shift, ratio, ratio_error(t))


def _all_of(values):
    """Three-valued conjunction: ``False`` if any is ``False``, else ``None`` if any is ``None``."""
    values = list(values)
    return False if any(v is False for v in values) else (None if any(v is None for v in values) else True)


def shifted_comparison(model, beliefs, table: dict, shift: float, *, terminal=None, tol=None) -> dict:
    r"""Eq. ``bound`` for ρ + ``shift``: per t the smallest ratio :math:`V^G/V^*` over beliefs with
    :math:`V^* > 0` (``ratio_by_t``), the largest over beliefs with :math:`V^* < 0`
    (``loss_factor_negative_by_t``, ≥ 1: there the loss shows as a ratio above 1), whether
    :math:`V^G \ge (1-e^{-1})^{2t} V^*` (and :math:`(1-e^{-1})^t`) held at every belief, and the worst
    belief (smallest margin :math:`V^G - (1-e^{-1})^{2t}V^*`). Each comparison's floor is at least its proven
    rounding (:func:`bound_errors`); ``tol`` (default 1e-10, the claim's ``tolerance``) is not the check's
    ``-o tol``, which applies to the hypotheses' lattice checks."""
    ratio_by_t, neg_by_t, held_by_t, tight_by_t, worst = {}, {}, {}, {}, None
    min_value = math.inf
    for t, (vs, vg) in table.items():
        s = shift * shift_weight(model, t, terminal)
        a, g = vs + s, vg + s
        min_value = min(min_value, float(a.min()), float(g.min()))
        bound, tight = greedy_bellman_ratio(t), conjectured_greedy_bellman_ratio(t)
        margin = g - bound * a
        held_by_t[str(t)] = _all_at_most(bound * a, g, a, bound_errors(model, t, a, g, s, bound, terminal=terminal), tol)
        tight_by_t[str(t)] = _all_at_most(tight * a, g, a, bound_errors(model, t, a, g, s, tight, terminal=terminal),
                                          tol)
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(a != 0, g / np.where(a != 0, a, 1.0), np.nan)
        ratio_by_t[str(t)] = fl(np.min(r[a > 0])) if np.any(a > 0) else None
        neg_by_t[str(t)] = fl(np.max(r[a < 0])) if np.any(a < 0) else None
        i = int(np.argmin(margin))
        if worst is None or margin[i] < worst["margin"]:
            worst = {"t": t, "belief_index": i, "belief": [fl(x) for x in beliefs[i]], "V*": fl(a[i]),
                     "VG": fl(g[i]), "bound": fl(bound), "bound_times_V*": fl(bound * a[i]),
                     "ratio": fl(r[i]), "margin": fl(margin[i]), "shift": fl(shift)}
    return {"shift": fl(shift), "ratio_by_t": ratio_by_t, "loss_factor_negative_by_t": neg_by_t,
            "held_by_t": held_by_t,
            "held": _all_of(held_by_t.values()), "tighter_held_by_t": tight_by_t,
            "tighter_held": _all_of(tight_by_t.values()), "min_value": fl(min_value),
            "values_nonnegative": bool(min_value >= 0), "worst": worst}


def plot_ratios(comparison: dict) -> dict:
    """``ratio_by_t`` without the horizons where no belief had V* > 0 (for the suite plots)."""
    return {t: v for t, v in comparison["ratio_by_t"].items() if v is not None}


def q_hypotheses(model, beliefs, horizon, specs, *, shift, tol=None, terminal=None, inject=None):
    """Non-negativity, monotonicity and submodularity of Q^π_t(b, ·) for the given value functions."""
    floor = reward_floor(model.belief_reward, model.n_states) + shift
    cases = q_cases(model, beliefs, horizon, specs, terminal=terminal, inject=inject)
    bad = {"monotone": [], "submodular": []}
    near = {"monotone": 0, "submodular": 0}
    min_q, max_q, min_err = math.inf, -math.inf, 0.0
    for c in cases:
        s = shift * shift_weight(model, c.t, terminal)
        q = float(np.nanmin(c.values)) + s
        if q < min_q:
            # its rounding: a tree value with c.t decisions plus the shift (proofs_checks._rounding)
            e = value_error(c.rounding, q, shift=s, t=c.t)
            min_q, min_err = q, (None if e is None else float(e) * (1.0 + 1e-6))
        max_q = max(max_q, float(np.nanmax(c.values)) + s)
        for prop in bad:
            r = lattice_check(c.values, prop, tol=tol, rounding=c.rounding)
            if r.verdict == "violated":
                bad[prop].append((float(r.figures["max_violation"]), c))
            elif r.verdict == "undecided":
                near[prop] += 1
    names = ", ".join(s.v_label for s in specs)
    where = f"{len(cases)} cases ({names}; {len(beliefs)} beliefs; t = 1..{horizon})"
    scope = {"policies": names, "beliefs": f"the check's {len(beliefs)} beliefs", "t": f"1..{horizon}"}
    if floor >= -1e-12:
        nonneg = Hypothesis("non-negative", True, f"min_b rho(b) + shift = {floor:.6g} >= 0, so Q^pi >= 0 for every pi",
                            "exact", {"policies": "every policy", "beliefs": "every belief"})
    elif (sign := at_most(-min_q, 0.0, abs(min_q), min_err, tol=tol)) == "fails":
        nonneg = Hypothesis("non-negative", False, f"min_b rho(b) + shift = {floor:.6g} < 0; smallest Q over {where}: "
                                                   f"{min_q:.6g}", "exact", scope)
    elif sign == "undecided":
        nonneg = Hypothesis("non-negative", "undecided", f"min_b rho(b) + shift = {floor:.6g} < 0; smallest Q over "
                                                         f"{where}: {min_q:.6g}, within the band around the tolerance "
                                                         "above its rounding", "exact", scope)
    else:
        nonneg = Hypothesis("non-negative", True, f"min_b rho(b) + shift = {floor:.6g} < 0, yet Q >= 0 on {where}",
                            "sampled", scope)
    hyps = [nonneg]
    for prop, items in bad.items():
        if items:
            v, c = max(items, key=lambda x: x[0])
            hyps.append(Hypothesis(prop, False, f"fails on {len(items)}/{len(cases)} cases; worst "
                                                f"{v:.4g} at {c.label}, t={c.t} (exhaustive over the lattice)",
                                   "exact", dict(scope, policies=c.policy.description)))
        else:
            band = f" ({near[prop]} within the band around the tolerance)" if near[prop] else ""
            hyps.append(Hypothesis(prop, True, f"not refuted on {where}{band}; 'for all pi' and all b are not "
                                               "enumerable", "sampled", scope))
    return hyps, {"min_Q": fl(min_q), "max_Q": fl(max_q), "n_cases": len(cases),
                  **{f"n_not_{p}": len(v) for p, v in bad.items()},
                  **{f"n_undecided_{p}": v for p, v in near.items()}}


class Theorem4GreedyBound(Claim):
    """Theorem 4: V^G_t ≥ (1 − 1/e)^{2t} V*_t when every Q^π_t is non-negative, monotone, submodular."""

    id = "thm4-greedy-bound"
    #: a statement the paper makes (docs/claims.md, "Which checks are claims of the paper")
    source = "paper"
    title = "Greedy Bellman backups: V^G_t >= (1 - 1/e)^{2t} V*_t (Theorem 4)"
    statement = ("If for all policies pi, Q^pi_t(b, a) is non-negative, monotone and submodular in a, "
                 "then for all b V^G_t(b) >= (1 - e^-1)^{2t} V*_t(b) (Theorem 4, eq. bound)")
    reference = "Section 6.1, Theorem 4 (th:bound); appendix Lemma eoptimal2 and Corollary Lemma1"
    tolerance = {"value": 1e-10, "kind": "relative",
                 "applies_to": "V^G_t(b) - (1-1/e)^{2t} V*_t(b) >= -1e-10 max(1, |V*_t(b)|)",
                 "floor": VALUES_FLOOR_TEXT}

    def default_instances(self):
        return [f"ring:cells={n},k={k}" for n in (3, 4, 5) for k in (1, 2, 3) if k <= n]

    def check(self, model, *, horizon=2, seed=0, beliefs=3, shift="corrected", policies="proof",
              n_open_loop=2, n_adaptive=2, tol=None, terminal=None, assume=(), inject=None, method="auto",
              budget_seconds=None, quiet=False, k_prime=None, **options):
        """Measure eq. ``bound`` at every belief of the set and t = 1..horizon.

        Parameters
        ----------
        shift : {"corrected", "none", "paper"} or float
            Constant added to ρ for the verdict (module docstring); all three are in ``by_shift``.
        policies : {"proof", "all"} or families joined by "+"
            Value functions whose Q tables test the hypotheses.
        assume : list of str
            Hypotheses taken as given ("non-negative", "monotone", "submodular").
        inject : callable, optional
            ``inject(name, t, kind, array) -> array`` for name "V" (V*, V^G) and "Q" (negative controls).
        method : {"auto", "tree", "bounds"}
            ``tree``: the exhaustive tree; ``bounds``: certified intervals (:mod:`proofs_checks._bounded`);
            ``auto``: the tree where it fits.
        budget_seconds, quiet, k_prime
            Bounds only: the time budget, no progress bar, the largest set in the hypotheses' lattice.
        """
        reject_options(options)
        from proofs_checks._bounded import choose_method

        c = shift_amount(model, shift)
        chosen_method = choose_method(model, horizon, method)
        if chosen_method == "bounds" and inject is not None:
            raise UsageError("option inject: only with method=tree")
        B, specs = beliefs_and_policies(model, horizon, seed, beliefs=beliefs, policies=policies,
                                        n_open_loop=n_open_loop, n_adaptive=n_adaptive)
        if chosen_method == "bounds":
            return bounded_check(self, model, B, specs, horizon=horizon, seed=seed, shift=shift, c=c, tol=tol,
                                 terminal=terminal, assume=assume, budget_seconds=budget_seconds, quiet=quiet,
                                 k_prime=k_prime)
        hyps, hfig = q_hypotheses(model, B, horizon, specs, shift=c, tol=tol, terminal=terminal, inject=inject)
        # "for all pi": a constructed switching policy can refute monotonicity where the sample cannot (issue 26)
        hyps = refute_by_construction(hyps, switching_policy_monotonicity(model, B, horizon, terminal=terminal))
        hyps = decide_by_structure(hyps, lemma4_structure(model, horizon, terminal))  # t = 1: Lemma 4
        hyps = assumed(hyps, assume)
        table = greedy_bound_table(model, B, horizon, terminal=terminal, inject=inject)
        chosen = shifted_comparison(model, B, table, c, terminal=terminal)
        by_shift = {m: shifted_comparison(model, B, table, shift_amount(model, m), terminal=terminal)
                    for m in SHIFTS}
        gaps = {str(t): fl(float(np.max(vs - vg))) for t, (vs, vg) in table.items()}
        figures = {"ratio_by_t": plot_ratios(by_shift["corrected"]), "ratio_by_t_shift": "corrected",
                   "held_by_t": chosen["held_by_t"], "ratio_by_t_verdict_shift": chosen["ratio_by_t"],
                   "bound_by_t": {str(t): fl(greedy_bellman_ratio(t)) for t in table},
                   "tighter_bound_by_t": {str(t): fl(conjectured_greedy_bellman_ratio(t)) for t in table},
                   "tighter_held_by_t": chosen["tighter_held_by_t"],
                   "tighter_held": chosen["tighter_held"], "gap_by_t": gaps, "shift": fl(c),
                   "values_nonnegative": chosen["values_nonnegative"], "by_shift": by_shift,
                   "hypothesis_cases": hfig, "beliefs": len(B), "policies": [s.name for s in specs]}
        witness = None if chosen["held"] else dict(chosen["worst"], q_hypotheses=[
            {"name": h.name, "holds": h.holds} for h in hyps])
        notes = [f"V*_t and V^G_t by exhaustive expectimax at {len(B)} beliefs (the initial one and "
                 f"{len(B) - 1} reachable, seed {seed}), t = 1..{horizon}",
                 f"verdict for rho + {c:.6g} (shift={shift!r}); gap_by_t = max (V* - V^G) does not depend on the shift"]
        if not chosen["values_nonnegative"]:
            notes.append("values are negative under this shift: V^G <= V* < 0 makes the bound fail for any "
                         "factor below 1, and V^G/V* >= 1 (see the module docstring)")
        w = chosen["worst"]
        text = (f"smallest margin V^G - (1-1/e)^{{2t}} V* = {w['margin']:.4g} at t={w['t']}, b{w['belief_index']}; "
                f"min V^G/V* per t {plot_ratios(by_shift['corrected'])} (corrected shift)")
        return self.result(model, hyps, chosen["held"], horizon=horizon, seed=seed, figures=figures,
                           witness=witness, notes=notes, conclusion_text=text, beliefs=len(B), belief_set=B)


# --------------------------------------------------------------------------- method=bounds

def _bounded_held(lo_rhs, hi_rhs, lo_g, hi_g, scale):
    """Three-valued ``bound·V* ≤ V^G`` from intervals: holds when it holds at the ends least
    favourable to it, fails when it fails at the ends most favourable."""
    if setfun.decide_at_most(float(hi_rhs), float(lo_g), float(scale)) == "holds":
        return True
    if setfun.decide_at_most(float(lo_rhs), float(hi_g), float(scale)) == "fails":
        return False
    return None


#: The conclusion's value bounds get this many shares of the time budget for one share of each Q case.
_VALUE_WEIGHT = 8.0


def bounded_value_table(run, B, horizon: int, weight: float = None) -> dict:
    """``{t: (Bounds of V*_t, Bounds of V^G_t)}`` at the beliefs (either None when not bounded in time)."""
    w = _VALUE_WEIGHT if weight is None else weight
    return {t: (run.values(B, t, "optimal", weight=w), run.values(B, t, "greedy", weight=w))
            for t in range(1, horizon + 1)}


def bounded_comparison(model, B, vals: dict, c: float, terminal, bound_of_t) -> dict:
    r"""``V^G_t ≥ r_t V*_t − d_t`` (``bound_of_t(t) = (r_t, d_t)``, r_t ≥ 0) for ρ + ``c``, decided at
    every belief from the intervals of :func:`bounded_value_table`: true where it holds at the ends
    least favourable to it (:math:`L_G \ge r U_* - d`), false where it fails at the ends most
    favourable (:math:`U_G < r L_* - d`), else undecided; V^G ≤ V* tightens both intervals.
    Returns ``held_by_t``, ``held``, the certified ratio interval ends per t and the worst belief."""
    held_by_t, ratio_lo, ratio_hi, worst = {}, {}, {}, None
    for t, (vs, vg) in vals.items():
        bound, offset = bound_of_t(t)
        if vs is None or vg is None:
            held_by_t[str(t)] = None
            continue
        s = c * shift_weight(model, t, terminal)
        a_lo, a_hi, g_lo, g_hi = vs.lower + s, vs.upper + s, vg.lower + s, vg.upper + s
        # V^G <= V* always: the upper end of V^G is at most that of V*
        g_hi = np.minimum(g_hi, a_hi)
        a_lo = np.maximum(a_lo, g_lo)
        st = [_bounded_held(bound * a_lo[i] - offset, bound * a_hi[i] - offset, g_lo[i], g_hi[i],
                            max(abs(a_hi[i]), abs(a_lo[i]))) for i in range(len(B))]
        held_by_t[str(t)] = _all_of(st)
        pos = a_hi > 0
        if pos.any():
            ratio_lo[str(t)] = fl(float(np.min(np.where(pos, g_lo / np.where(pos, a_hi, 1), np.inf))))
        if (a_lo > 0).any():
            ok = a_lo > 0
            ratio_hi[str(t)] = fl(float(np.min(np.where(ok, g_hi / np.where(ok, a_lo, 1), np.inf))))
        margin = g_lo - (bound * a_hi - offset)
        i = int(np.argmin(margin))
        if worst is None or margin[i] < worst["margin_lower"]:
            worst = {"t": t, "belief_index": i, "belief": [fl(x) for x in B[i]], "V*": [fl(a_lo[i]), fl(a_hi[i])],
                     "VG": [fl(g_lo[i]), fl(g_hi[i])], "bound": fl(bound), "offset": fl(offset),
                     "margin_lower": fl(margin[i]), "depth": [vs.depth, vg.depth], "shift": fl(c)}
    return {"held_by_t": held_by_t, "held": _all_of(held_by_t.values()), "ratio_lo": ratio_lo, "ratio_hi": ratio_hi,
            "worst": worst}


def bounded_check(claim, model, B, specs, *, horizon, seed, shift, c, tol, terminal, assume, budget_seconds,
                  quiet, k_prime):
    """Theorem 4 on certified intervals of V*_t, V^G_t (and of Q*_t, Q^G_t for the hypotheses)."""
    from apverify.conventions import feasible_sizes
    from proofs_checks._bounded import BoundedRun, checked_family, interval_cases, require_one_level
    from apverify.interval_setfun import IntervalLattice, decide_intervals

    run = BoundedRun(model, terminal=terminal, budget_seconds=budget_seconds, quiet=quiet,
                     n_tasks=2 * horizon * _VALUE_WEIGHT + horizon * len(specs) * len(B))
    require_one_level(run, model, len(B), model.budget, "V*_t over every feasible sensor set",
                      sizes=list(feasible_sizes(model.budget, getattr(model, "budget_mode", "at_most"))))
    sets, kp = checked_family(model, model.budget if k_prime is None else k_prime)
    vals = bounded_value_table(run, B, horizon)
    cmp = bounded_comparison(model, B, vals, c, terminal, lambda t: (greedy_bellman_ratio(t), 0.0))
    held_by_t, ratio_lo, ratio_hi, worst, held = (cmp[k] for k in ("held_by_t", "ratio_lo", "ratio_hi", "worst", "held"))
    # hypotheses: non-negativity exactly; monotone / submodular of Q*, Q^G refuted by intervals or undecided
    floor = reward_floor(model.belief_reward, model.n_states) + c
    hyps = [Hypothesis("non-negative", floor >= -1e-12,
                       f"min_b rho(b) + shift = {floor:.6g} " + (">= 0, so Q^pi >= 0 for every pi" if floor >= -1e-12
                                                                 else "< 0"),
                       "exact", {"policies": "every policy", "beliefs": "every belief"})]
    lat = IntervalLattice(sets)
    cases, missing = interval_cases(run, B, horizon, specs, sets)
    for prop in ("monotone", "submodular"):
        bad = [(decide_intervals(lat, cs.lower, cs.upper, prop, tol=tol, rounding_only=cs.complete), cs) for cs in cases]
        refuted = [(r, cs) for r, cs in bad if r["status"] == "fails"]
        scope = {"policies": ", ".join(s.v_label for s in specs), "beliefs": f"the check's {len(B)} beliefs",
                 "t": f"1..{horizon}", "sets": f"|a| <= {kp}"}
        if refuted:
            r, cs = max(refuted, key=lambda x: x[0]["min_violation"])
            hyps.append(Hypothesis(prop, False, f"fails on {len(refuted)}/{len(cases)} cases; at {cs.label} by at least "
                                                f"{r['min_violation']:.4g} (certified intervals, depth {cs.depth})",
                                   "bounded", dict(scope, policies=cs.policy.description)))
        else:
            n_und = sum(r["status"] == "undecided" for r, _ in bad)
            hyps.append(Hypothesis(prop, True, f"not refuted on {len(cases)} cases ({n_und} undecided by the intervals"
                                               f"{', ' + str(len(missing)) + ' not bounded in the budget' if missing else ''}); "
                                               "'for all pi' and all b are not enumerable", "sampled", scope))
    hyps = assumed(hyps, assume)
    meta = run.close()
    figures = {"method": "bounded", "certified_ratio_lower_by_t": ratio_lo, "ratio_upper_by_t": ratio_hi,
               "bound_by_t": {str(t): fl(greedy_bellman_ratio(t)) for t in vals},
               "held_by_t": held_by_t, "shift": fl(c),
               "width_by_t": {str(t): [None if v is None else fl(float(np.max(v.width))) for v in vals[t]]
                              for t in vals},
               "depth_by_t": {str(t): [None if v is None else v.depth for v in vals[t]] for t in vals},
               "checked_sets": f"every set of at most {kp} sensors ({len(sets)} sets)",
               "bounds": meta, "beliefs": len(B), "policies": [s.name for s in specs]}
    notes = [f"V*_t and V^G_t bounded by solvers.value_bounds (exact expansion near the root, certified frontier "
             f"bounds) at {len(B)} beliefs, t = 1..{horizon}; decided only where the intervals decide it"] + meta["notes"]
    witness = None
    if held is False:
        witness = dict(worst or {}, q_hypotheses=[{"name": h.name, "holds": h.holds} for h in hyps])
    text = (f"certified min V^G/V* per t {ratio_lo} against (1-1/e)^(2t) "
            f"{ {str(t): fl(greedy_bellman_ratio(t), 6) for t in vals} } (shift {shift!r})")
    return claim.result(model, hyps, held, horizon=horizon, seed=seed, figures=figures, witness=witness,
                        notes=notes, conclusion_text=text, beliefs=len(B), belief_set=B)
