r"""Theorem 7 (``th:approx-bound``, Section 6.3 and appendix): greedy PBVI with tangents.

    *For all beliefs, the error between* :math:`\tilde V^G_t(b)` *and* :math:`\tilde V^*_t(b)` *is
    bounded, if* :math:`\rho(b) = -H_b(s)`, :math:`V^\pi_t` *is convex in the belief space for all
    π, t, and if* :math:`\mathfrak z^{t:k}` *is conditionally independent given* :math:`s^k`.

"Bounded" is vacuous on a finite instance, so this check measures the bound the appendix proof
derives when written out (:func:`apverify.bounds.theorem7_bound`): with
:math:`c_t = (1-e^{-1})^{2t}`, :math:`d_t = (1-e^{-1})\gamma d_{t-1} + 4\chi_K\varepsilon[1 +
(1-e^{-1})c_{t-1}]`,

.. math:: \tilde V^G_t(b) \ \ge\ c_t\,\tilde V^*_t(b) - d_t .

ε is Lemma 8's :math:`\varepsilon' = 4(\gamma+1)\eta` (``eps="lemma"``, η by ``eta``, default the
paper's :math:`\eta_\rho/(1-\gamma)`), or the largest ε measured on :math:`\tilde Q^*_s`,
:math:`\tilde Q^G_s`, s ≤ t, at the belief set (``eps="measured"``); both are in ``by_eps_mode``.
The affine bound is not shift-invariant and Lemma 9 needs :math:`\tilde Q \ge 0`, but tangents lie
below −H ≤ 0: by default ρ̃ is shifted by minus its minimum on the simplex (``shift="corrected"``).

Proof steps measured (``proof_steps``): the proof cites "Theorem 6" for the submodularity of
:math:`Q^G_t` (it is Theorem 5, which fails for t ≥ 2 — ``thm5-submodular``), uses monotonicity of
:math:`\tilde Q^G_t` and non-negativity of ρ̃ (false without a shift).
"""

from __future__ import annotations

import numpy as np

from apverify.bounds import eps_prime, theorem7_bound
from proofs_checks._rounding import VALUES_FLOOR_TEXT
from apverify.claims import Claim, Hypothesis
from apverify.errors import UsageError
from apverify.rewards import NegativeEntropy
from apverify.setfun import gamma_n
from proofs_checks._rounding import ratio_error, tree_rounding
from proofs_checks._approx import approximate, eta_for
from proofs_checks._common import (assumed, belief_set, beliefs_and_policies, fl, lattice_check, policy_set, q_cases,
                                   reject_options, reward_floor, shift_amount, shift_weight)
from proofs_checks.thm4_greedy_bound import _all_at_most, _all_of, greedy_bound_table
from apverify.independence import decide_multistep_ci, reading_steps
from proofs_checks._common import convexity_for_all_policies, held_word, proof_class_convexity

__all__ = ["Theorem7ApproxBound", "EPS_MODES"]

EPS_MODES = ("lemma", "measured")


def _lower_errors(model, t, a, gr, s, bnd, K, terminal):
    r"""Per belief, a proven bound on the rounding of :math:`(c_t\hat a - d_t) - \hat g` for shifted tree
    values with t decisions (:mod:`proofs_checks._rounding`): both values' errors, the computed c_t's and
    d_t's relative errors (:func:`apverify.bounds.theorem7_bound`'s recursion: c_t within
    :math:`\gamma_{11t}`, one power of a constant within 4 roundings and one product per step; d_t, a sum
    of non-negative terms with at most 3K + 11t + 17 factors added per step, within
    :math:`\gamma_{t(3K+11t+17)}`), the product, the subtraction of d_t and the comparison's subtraction.
    ε is taken as given (the bound is a function of it). ``None`` where the rounding is not derived."""
    return ratio_error(tree_rounding(model, t, terminal=terminal), t, a, gr, s, bnd.ratio, gamma_n(11 * t),
                       bnd.offset, gamma_n(t * (3 * K + 11 * t + 17)))


def _compare(model, B, table, shift, eps_by_t, K, terminal, tol=None):
    """Per t: the affine bound, the margin Ṽ^G − (c_t Ṽ* − d_t) and the worst belief."""
    g = float(model.discount)
    out, worst, held = {}, None, True
    for t, (vs, vg) in table.items():
        s = shift * shift_weight(model, t, terminal)
        a, gr = vs + s, vg + s
        bnd = theorem7_bound(t, eps_by_t[t], K, g)
        lower = bnd(a)
        margin = gr - lower
        i = int(np.argmin(margin))
        ok = _all_at_most(lower, gr, a, _lower_errors(model, t, a, gr, s, bnd, K, terminal), tol)
        held = _all_of([held, ok])
        out[str(t)] = {"c": fl(bnd.ratio), "d": fl(bnd.offset), "eps": fl(eps_by_t[t]), "held": ok,
                       "min_margin": fl(margin[i]), "worst_ratio": fl(np.min(gr[a > 0] / a[a > 0]))
                       if np.any(a > 0) else None}
        if worst is None or margin[i] < worst["margin"]:
            worst = {"t": t, "belief_index": i, "belief": [fl(x) for x in B[i]], "V~*": fl(a[i]), "V~G": fl(gr[i]),
                     "c_t": fl(bnd.ratio), "d_t": fl(bnd.offset), "lower_bound": fl(lower[i]), "margin": fl(margin[i])}
    return held, out, worst


class Theorem7ApproxBound(Claim):
    """Theorem 7: Ṽ^G_t ≥ c_t Ṽ*_t − d_t, the bound the appendix proof implies."""

    id = "thm7-approx-bound"
    #: apverify's statement about the paper, not one the paper makes (docs/claims.md)
    source = "diagnostic"
    title = "Greedy with tangent-approximated entropy has bounded error (Theorem 7)"
    statement = ("For all beliefs, the error between V~G_t(b) and V~*_t(b) is bounded, if rho(b) = -H_b(s), "
                 "V^pi_t is convex for all pi, t, and z^{t:k} is conditionally independent given s^k "
                 "(Theorem 7); measured as V~G_t >= (1-1/e)^{2t} V~*_t - d_t (apverify.bounds.theorem7_bound)")
    reference = "Section 6.3, Theorem 7 (th:approx-bound); appendix Lemmas etasubmod and oneappG"
    tolerance = {"value": 1e-10, "kind": "relative", "applies_to": "V~G_t - (c_t V~*_t - d_t), scaled by max(1, |V~*_t|)",
                 "floor": VALUES_FLOOR_TEXT}

    def check(self, model, *, horizon=2, seed=0, beliefs=3, tangents="per-state:2", eps="lemma", eta="paper",
              shift="corrected", policies="proof", n_open_loop=2, n_adaptive=2, n_pairs=40, tol=None,
              terminal=None, assume=(), inject=None, method="auto", budget_seconds=None, quiet=False, **options):
        """Measure the explicit Theorem 7 bound at every belief of the set, t = 1..horizon.

        Parameters
        ----------
        eps : {"lemma", "measured"}
            ε of the bound (module docstring).
        eta : {"paper", "horizon", "reward"} or float
            η of ε' = 4(γ+1)η (:mod:`proofs_checks._approx`).
        policies : {"proof", "all"} or families joined by "+"
            Value functions of the approximated model whose convexity is tested.
        inject : callable, optional
            ``inject(name, t, kind, array) -> array`` for ``"V"`` (Ṽ*, Ṽ^G) and ``"Qtilde"``.
        """
        reject_options(options)
        from proofs_checks._bounded import choose_method

        if eps not in EPS_MODES:
            raise UsageError(f"option eps: expected one of {', '.join(EPS_MODES)}, found {eps!r}")
        chosen_method = choose_method(model, horizon, method)
        if chosen_method == "bounds" and (inject is not None or eps == "measured"):
            raise UsageError(f"option {'inject' if inject is not None else 'eps=measured'}: only with method=tree "
                             "(the bounded method takes eps' of Lemma 8, eps=lemma)")
        rho = model.belief_reward
        approx, gamma, eres = approximate(model, tangents, seed)
        eta_rho, g, K = float(eres.bound), float(model.discount), max(model.budget, 1)
        c = shift_amount(approx, shift)
        if chosen_method == "bounds":
            B = belief_set(model, beliefs, horizon, seed)   # the tree's beliefs (drawn before the policies)
            return bounded_check(self, model, approx, B, horizon=horizon, seed=seed, c=c, eta=eta, eta_rho=eta_rho,
                                 n_tangents=int(np.asarray(gamma.vectors).shape[0]), tangents=tangents,
                                 terminal=terminal, assume=assume, budget_seconds=budget_seconds, quiet=quiet)
        B, specs = beliefs_and_policies(model, horizon, seed, beliefs=beliefs, policies=policies,
                                        n_open_loop=n_open_loop, n_adaptive=n_adaptive, policy_model=approx)
        conv = convexity_for_all_policies(approx, B, horizon, terminal=terminal)
        conv_details = proof_class_convexity(approx, B, horizon, specs, n_pairs=n_pairs, seed=seed, terminal=terminal)
        hyps = [Hypothesis("rho = -H (approximated by tangents)", isinstance(rho, NegativeEntropy),
                           f"belief reward is {rho!r}", "exact", {"beliefs": "every belief"}),
                conv, decide_multistep_ci(model, B, reading_steps(horizon, terminal))]
        hyps = assumed(hyps, assume)
        table = greedy_bound_table(approx, B, horizon, terminal=terminal, inject=inject)
        proof = [s for s in policy_set(approx, horizon, seed, families=("optimal", "greedy"))]
        cases = q_cases(approx, B, horizon, proof, terminal=terminal, inject=inject, name="Qtilde")
        measured, steps = {}, {"QG~ monotone": True, "QG~ eps-submodular within eps'": True}
        for case in cases:
            vals = case.values + c * shift_weight(model, case.t, terminal)
            e = float(lattice_check(vals, "epsilon", tol=tol, rounding=case.rounding).figures["epsilon"])
            measured[case.t] = max(measured.get(case.t, 0.0), e)
            if case.policy.kind == "greedy":
                steps["QG~ monotone"] &= lattice_check(vals, "monotone", tol=tol,
                                                       rounding=case.rounding).verdict in ("holds", "vacuous")
                steps["QG~ eps-submodular within eps'"] &= e <= eps_prime(g, eta_for(eta, eta_rho, g, case.t)) + 1e-9
        eps_t = {"lemma": {}, "measured": {}}
        for t in table:
            eps_t["lemma"][t] = max(eps_prime(g, eta_for(eta, eta_rho, g, s)) for s in range(1, t + 1))
            eps_t["measured"][t] = max(measured.get(s, 0.0) for s in range(1, t + 1))
        by_mode = {}
        for mode in EPS_MODES:
            held, per_t, worst = _compare(approx, B, table, c, eps_t[mode], K, terminal)
            by_mode[mode] = {"held": held, "by_t": per_t, "worst": worst}
        held, chosen = by_mode[eps]["held"], by_mode[eps]
        steps["rho~ non-negative (unshifted)"] = reward_floor(approx.belief_reward, model.n_states) >= 0
        ratio_by_t = {t: row["worst_ratio"] for t, row in chosen["by_t"].items() if row["worst_ratio"] is not None}
        figures = {**({"ratio_by_t": ratio_by_t} if ratio_by_t else {}),
                   "bound_held": {m: by_mode[m]["held"] for m in EPS_MODES}, "bound_by_t": chosen["by_t"], "eps_mode": eps, "eta_mode": eta,
                   "eta_reward": fl(eta_rho), "shift": fl(c), "by_eps_mode": by_mode, "proof_steps": steps,
                   "convexity": conv_details, "beliefs": len(B), "n_tangents": int(np.asarray(gamma.vectors).shape[0])}
        notes = [f"rho~ = max of {figures['n_tangents']} tangents ({tangents}); eta_rho = {eta_rho:.6g} (certified); "
                 f"rho~ shifted by {c:.6g}",
                 f"eps={eps!r}: eps_t = max over s <= t of the eps of Q~_s; the bound is "
                 f"{held_word(by_mode['measured']['held'])} with measured eps and "
                 f"{held_word(by_mode['lemma']['held'])} with eps' of Lemma 8"]
        return self.result(model, hyps, held, horizon=horizon, seed=seed, figures=figures,
                           witness=None if held else chosen["worst"], notes=notes, beliefs=len(B), belief_set=B)


def bounded_check(claim, model, approx, B, *, horizon, seed, c, eta, eta_rho, n_tangents, tangents, terminal, assume,
                  budget_seconds, quiet):
    """Theorem 7's explicit bound with ε' of Lemma 8 (``eps="lemma"``) on certified intervals of Ṽ*_t
    and Ṽ^G_t of the tangent-approximated model (:func:`proofs_checks.thm4_greedy_bound.bounded_comparison`
    with r_t = c_t, d_t of :func:`apverify.bounds.theorem7_bound`). Hypotheses as on the tree, the
    convexity for all π on certified intervals (:func:`proofs_checks._bounded.convexity_for_all_policies`)."""
    from proofs_checks._bounded import BoundedRun, convexity_for_all_policies as bounded_convexity
    from proofs_checks.thm4_greedy_bound import bounded_comparison, bounded_value_table

    g, K = float(model.discount), max(model.budget, 1)
    run = BoundedRun(approx, terminal=terminal, budget_seconds=budget_seconds, quiet=quiet,
                     n_tasks=2 * horizon * 8.0 + 8)
    hyps = [Hypothesis("rho = -H (approximated by tangents)", isinstance(model.belief_reward, NegativeEntropy),
                       f"belief reward is {model.belief_reward!r}", "exact", {"beliefs": "every belief"}),
            bounded_convexity(run, approx, B, horizon), decide_multistep_ci(model, B, reading_steps(horizon, terminal))]
    hyps = assumed(hyps, assume)
    eps_t = {t: max(eps_prime(g, eta_for(eta, eta_rho, g, s)) for s in range(1, t + 1)) for t in range(1, horizon + 1)}

    def bound_of_t(t):
        bnd = theorem7_bound(t, eps_t[t], K, g)
        return bnd.ratio, bnd.offset

    vals = bounded_value_table(run, B, horizon)
    cmp = bounded_comparison(approx, B, vals, c, terminal, bound_of_t)
    meta = run.close()
    held = cmp["held"]
    per_t = {str(t): {"c": fl(bound_of_t(t)[0]), "d": fl(bound_of_t(t)[1]), "eps": fl(eps_t[t]),
                      "held": cmp["held_by_t"][str(t)]} for t in vals}
    figures = {"method": "bounded", "bound_held": {"lemma": held}, "bound_by_t": per_t, "eps_mode": "lemma",
               "eta_mode": eta, "eta_reward": fl(eta_rho), "shift": fl(c),
               "certified_ratio_lower_by_t": cmp["ratio_lo"],
               "width_by_t": {str(t): [None if v is None else fl(float(np.max(v.width))) for v in vals[t]]
                              for t in vals},
               "convexity": "not measured with method=bounds (the sampled chords need the tree)",
               "bounds": meta, "beliefs": len(B), "n_tangents": n_tangents}
    notes = [f"rho~ = max of {n_tangents} tangents ({tangents}); eta_rho = {eta_rho:.6g} (certified); rho~ shifted by "
             f"{c:.6g}", f"V~*_t and V~G_t bounded by solvers.value_bounds at {len(B)} beliefs, t = 1..{horizon}; "
             "decided only where the intervals decide it"] + meta["notes"]
    return claim.result(model, hyps, held, horizon=horizon, seed=seed, figures=figures,
                        witness=None if held is not False else cmp["worst"], notes=notes, beliefs=len(B), belief_set=B)
