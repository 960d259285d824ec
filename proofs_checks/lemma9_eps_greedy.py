r"""Lemma 9 (``oneappG``, appendix results of Section 6.3): greedy on an ε-submodular Q.

    *If* :math:`\tilde Q^\pi_t(b,\mathfrak a)` *is non-negative, monotone and ε-submodular in*
    :math:`\mathfrak a`, *then*

    .. math:: \tilde Q^\pi_t(b, \mathfrak a^G) \ \ge\ (1 - e^{-1})\,\tilde Q^\pi_t(b, \mathfrak a^*)
              - 4\chi_K\varepsilon, \qquad \chi_K = \sum_{p=0}^{K-1}(1 - K^{-1})^p.

Cases are the tables :math:`\tilde Q_t(b,\cdot)` of the tangent-approximated model (``tangents``;
``tangents="none"`` uses the model's own ρ) for Ṽ*, Ṽ^G and open-loop and adaptive π, every belief
of the set, t = 1..h, shifted to be non-negative (``shift="corrected"``: minus the minimum of
ρ̃ on the simplex, a linear program). ε is the smallest ε for which the case is ε-submodular
(``eps="measured"``, the strongest instance of the lemma) or the ε' = 4(γ+1)η of Lemma 8
(``eps="lemma"``; the case must then be ε'-submodular).

The proof's telescoping step adds one ε per element of :math:`\mathfrak a^*`, i.e. Kε per round,
which gives :math:`\chi_K\varepsilon`; the stated :math:`4\chi_K\varepsilon` is four times looser
(:func:`apverify.bounds.eps_greedy_bound_derived`). Both are reported: ``derived_bound_held``.
"""

from __future__ import annotations

import numpy as np

from apverify.bounds import chi, eps_greedy_bound, eps_greedy_bound_derived, eps_prime, nemhauser_ratio
from apverify.setfun import UNIT_ROUNDOFF, gamma_n
from proofs_checks._rounding import at_most, difference_error, ratio_error, sign_status
from apverify.claims import Claim
from apverify.errors import UsageError
from proofs_checks._approx import approximate, eta_for
from apverify import setfun
from proofs_checks._common import (Record, beliefs_and_policies, case_witness, conclusion_of, fl, lattice_check,
                                   lattice_status, per_case_verdict, q_cases, reject_options, reward_floor, shift_amount,
                                   shift_weight)
from proofs_checks.thm3_nemhauser import greedy_vs_optimum

__all__ = ["Lemma9EpsGreedy", "HYPOTHESES", "approx_or_model"]

HYPOTHESES = ("non-negative", "monotone", "eps-submodular")


def approx_or_model(model, tangents, seed):
    """(model used, its η_ρ or 0, description): the tangent approximation unless ``tangents="none"``."""
    if tangents in (None, "none"):
        return model, 0.0, "the model's own rho"
    approx, gamma, eres = approximate(model, tangents, seed)
    return approx, float(eres.bound), f"rho~ = {np.asarray(gamma.vectors).shape[0]} tangents ({tangents})"


class Lemma9EpsGreedy(Claim):
    """Lemma 9: Q̃(a^G) ≥ (1 − 1/e) Q̃(a*) − 4 χ_K ε for non-negative, monotone, ε-submodular Q̃."""

    id = "lemma9-eps-greedy"
    #: a statement the paper makes (docs/claims.md, "Which checks are claims of the paper")
    source = "paper"
    title = "Greedy on an eps-submodular Q (Lemma oneappG)"
    statement = ("If Q~^pi_t(b, a) is non-negative, monotone and eps-submodular in a, then "
                 "Q~^pi_t(b, a^G) >= (1 - e^-1) Q~^pi_t(b, a*) - 4 chi_K eps, "
                 "chi_K = sum_{p=0}^{K-1} (1 - 1/K)^p (Lemma oneappG)")
    reference = "Appendix, results from subsection 6.3, Lemma oneappG (Lemma 9)"

    def check(self, model, *, horizon=2, seed=0, beliefs=3, tangents="per-state:2", eps="measured",
              eta="horizon", shift="corrected", policies="all", n_open_loop=2, n_adaptive=2, tol=None,
              terminal=None, assume=(), inject=None, method="auto", budget_seconds=None, quiet=False, k_prime=None,
              **options):
        """Measure Lemma 9 on every case of the approximated model.

        Parameters
        ----------
        eps : {"measured", "lemma"}
            ε of each case: its smallest ε, or ε' = 4(γ+1)η of Lemma 8 with η by ``eta``.
        shift : {"corrected", "none", "paper"} or float
            Constant added to ρ̃ (default: the smallest making ρ̃ ≥ 0).
        assume, inject
            As in the other checks (``inject(name, t, policy, Q) -> Q``, name ``"Qtilde"``).
        """
        reject_options(options)
        from proofs_checks._bounded import choose_method

        chosen_method = choose_method(model, horizon, method)
        if chosen_method == "bounds" and inject is not None:
            raise UsageError("option inject: only with method=tree")
        approx, eta_rho, desc = approx_or_model(model, tangents, seed)
        c = shift_amount(approx, shift)
        g, K = float(model.discount), max(model.budget, 1)
        B, specs = beliefs_and_policies(model, horizon, seed, beliefs=beliefs, policies=policies,
                                        n_open_loop=n_open_loop, n_adaptive=n_adaptive)
        if chosen_method == "bounds":
            return bounded_check(self, model, approx, B, specs, horizon=horizon, seed=seed, c=c, eps=eps, eta=eta,
                                 eta_rho=eta_rho, desc=desc, tol=tol, terminal=terminal, assume=assume,
                                 budget_seconds=budget_seconds, quiet=quiet, k_prime=k_prime)
        cases = q_cases(approx, B, horizon, specs, terminal=terminal, inject=inject, name="Qtilde")
        records, derived_ok, ratios = [], True, []
        for case in cases:
            vals = case.values + c * shift_weight(model, case.t, terminal)
            scale = 1e-10 * max(1.0, float(np.max(np.abs(vals))))
            mono = lattice_check(vals, "monotone", tol=tol, rounding=case.rounding)
            found = float(lattice_check(vals, "epsilon", tol=tol, rounding=case.rounding).figures["epsilon"])
            e = found if eps == "measured" else eps_prime(g, eta_for(eta, eta_rho, g, case.t))
            gset, gval, oset, oval = greedy_vs_optimum(vals, model.budget, model.budget_mode)
            bound = eps_greedy_bound(oval, e, K)
            derived = eps_greedy_bound_derived(oval, e, K)
            derived_ok &= bool(gval >= derived - scale) or oval < 0
            if oval > 0:
                ratios.append(gval / oval)
            w = case_witness(model, case, greedy_set=list(gset), greedy_value=gval, optimal_set=list(oset),
                             optimal_value=oval, eps=e, eps_found=found, bound=bound, derived_bound=derived,
                             chi_K=chi(K), shift=c)
            sc = float(np.max(np.abs(vals)))
            # floors from the case's derived rounding (proofs_checks._rounding): Q's sign and
            # (1-1/e) Q(a*) - 4 chi_K eps - Q(a^G): 1 - 1/e within 4 roundings, 4 chi_K eps within 3K + 4
            s_t = c * shift_weight(model, case.t, terminal)
            err = ratio_error(case.rounding, case.t, oval, gval, s_t, nemhauser_ratio(), gamma_n(4),
                              4.0 * chi(K) * e, gamma_n(3 * K + 4))
            # the measured eps is a largest 4-term difference of table values: 4 (E_t + u M) + gamma_3 4 M
            M = float(np.nanmax(np.abs(vals)))
            e_found = (None if case.rounding is None else difference_error(
                4 * (case.rounding.error + UNIT_ROUNDOFF * M) + gamma_n(3) * 4 * M, 0.0, found, e))
            hyp = {"non-negative": sign_status(case.rounding, case.t, float(vals.min()), s_t, sc, tol=tol),
                   "monotone": lattice_status(mono),
                   "eps-submodular": "holds" if eps == "measured" else at_most(found, e, sc, e_found, tol=tol)}
            ok = conclusion_of(at_most(bound, gval, sc, err, tol=tol))
            records.append(Record(hyp, ok, gval - bound, w, case.policy.family))
        hyps, conclusion, witness, figs = per_case_verdict(records, HYPOTHESES, assume=assume)
        judged = [r for r in records if all(r.hypotheses[k] == "holds" or k in assume for k in HYPOTHESES)]
        figures = {"smallest_slack_judged": fl(min(r.margin for r in judged)) if judged else None,
                   "max_eps_found": fl(max(r.witness["eps_found"] for r in records)) if records else None,
                   "derived_bound_held": bool(derived_ok), "worst_ratio": fl(min(ratios)) if ratios else None,
                   "chi_K": fl(chi(K)), "eps_mode": eps, "eta_reward": fl(eta_rho), "shift": fl(c), **figs, "beliefs": len(B),
                   "policies": [s.name for s in specs]}
        notes = [f"Q~ from {desc}, shifted by {c:.6g}; greedy takes K = {model.budget} steps",
                 "derived_bound_held: the bound the proof's steps give, [1-(1-1/K)^K] Q(a*) - chi_K eps"]
        return self.result(model, hyps, conclusion, horizon=horizon, seed=seed, figures=figures,
                           witness=witness, notes=notes, beliefs=len(B), belief_set=B)


def bounded_check(claim, model, approx, B, specs, *, horizon, seed, c, eps, eta, eta_rho, desc, tol, terminal, assume,
                  budget_seconds, quiet, k_prime):
    r"""Lemma 9 on certified intervals of :math:`\tilde Q^\pi_t + c` over the sets of at most K′ sensors
    (:func:`proofs_checks._bounded.lattice_family`).

    Hypotheses per case: non-negative exactly from ρ̃'s range when ρ̃ + c ≥ 0 (then every Q̃ ≥ 0),
    else from the intervals; monotone from the intervals; ε-submodular with ε the upper end of
    :func:`apverify.interval_setfun.epsilon_intervals` (``eps="measured"``: the function is
    ε-submodular for every ε at least its own, so the lemma applies with that ε — a weaker but valid
    instance) or ε' (``eps="lemma"``). On a family smaller than the lattice a property can be
    refuted there, not established. Conclusion: every set greedy can return on some function
    inside the intervals (:func:`apverify.interval_setfun.greedy_sets`, any tie rule) has its lower
    end above (1 − 1/e) U(a*) − 4χ_K ε_lo (true), or every one has its upper end below
    (1 − 1/e) L(a*) − 4χ_K ε_hi (false); the bound decreases in ε, so these hold for the true ε. With a
    measured ε on a partial family a failure is left undecided (the lattice's ε may be larger)."""
    from apverify.conventions import TIE_RTOL, feasible_sizes
    from apverify.interval_setfun import IntervalLattice, decide_intervals, epsilon_intervals, greedy_sets
    from proofs_checks._bounded import (BoundedRun, interval_cases, lattice_family, on_family,
                                        require_one_level)

    g, K = float(model.discount), max(model.budget, 1)
    sets, kp, full = lattice_family(model, k_prime)
    run = BoundedRun(approx, terminal=terminal, budget_seconds=budget_seconds, quiet=quiet,
                     n_tasks=horizon * len(specs) * len(B))
    require_one_level(run, approx, len(B), kp, f"Q~_t on every set of at most {kp} sensors")
    lat = IntervalLattice(sets)
    sizes = set(feasible_sizes(model.budget, getattr(model, "budget_mode", "at_most")))
    feas = np.array([len(a) in sizes for a in sets])
    index = {a: i for i, a in enumerate(sets)}
    floor = reward_floor(approx.belief_reward, approx.n_states) + c
    cases, missing = interval_cases(run, B, horizon, specs, sets)
    records, ratios, derived_ok = [], [], True
    for cs in cases:
        s = c * shift_weight(model, cs.t, terminal)
        L, U = cs.lower + s, cs.upper + s
        sc = max(1.0, float(np.max(np.abs(np.r_[L, U]))))
        if floor >= -1e-12:
            nonneg = "holds"
        else:
            st = setfun.decide_at_most(-float(np.min(U)), 0.0, sc, tol=tol)
            nonneg = "fails" if st == "fails" else on_family(setfun.decide_at_most(-float(np.min(L)), 0.0, sc, tol=tol), full)
        mono = on_family(decide_intervals(lat, L, U, "monotone", tol=tol, rounding_only=cs.complete)["status"], full)
        er = epsilon_intervals(lat, L, U)
        if eps == "measured":   # the strongest instance: the function's own ε, somewhere in [eps_lower, eps_upper]
            e_hold, e_fail, eps_status = er["eps_lower"], er["eps_upper"], ("holds" if full else "undecided")
        else:
            e_hold = e_fail = eps_prime(g, eta_for(eta, eta_rho, g, cs.t))
            eps_status = ("fails" if setfun.decide_at_most(er["eps_lower"], e_hold, sc, tol=tol) == "fails" else
                          on_family(setfun.decide_at_most(er["eps_upper"], e_hold, sc, tol=tol), full))
        tau = 2 * TIE_RTOL * max(1.0, run.engine._scale(cs.t) + abs(s), sc)
        G = greedy_sets(lat, L, U, model.budget, tau)
        gi = np.array([index[a] for a in G])
        g_lo, g_hi = float(np.min(L[gi])), float(np.max(U[gi]))
        o_lo, o_hi = float(np.max(L[feas])), float(np.max(U[feas]))
        # the bound decreases in ε: it holds for the true ε if it holds at the smallest ε possible, fails if
        # it fails at the largest (known only on the whole lattice when ε is measured)
        b_lo, b_hi = eps_greedy_bound(o_lo, e_fail, K), eps_greedy_bound(o_hi, e_hold, K)
        if setfun.decide_at_most(b_hi, g_lo, sc, tol=tol) == "holds":
            ok = True
        elif setfun.decide_at_most(b_lo, g_hi, sc, tol=tol) == "fails" and (eps == "lemma" or full):
            ok = False
        else:
            ok = None
        derived_ok &= bool(g_lo >= eps_greedy_bound_derived(o_hi, e_hold, K) - 1e-10 * sc) or o_hi < 0
        if o_hi > 0:
            ratios.append(g_lo / o_hi)
        w = {"t": cs.t, "belief_index": cs.index, "belief": [fl(x) for x in cs.belief], "q": f"Q~{cs.policy.q_label[1:]}",
             "policy": cs.policy.description, "greedy_sets": [list(a) for a in G[:10]], "n_greedy_sets": len(G),
             "greedy_value": [fl(g_lo), fl(g_hi)], "optimal_value": [fl(o_lo), fl(o_hi)], "eps": [fl(e_hold), fl(e_fail)],
             "eps_found": [fl(er["eps_lower"]), fl(er["eps_upper"])], "bound": [fl(b_lo), fl(b_hi)],
             "chi_K": fl(chi(K)), "shift": fl(c), "depth": cs.depth}
        hyp = {"non-negative": nonneg, "monotone": mono, "eps-submodular": eps_status}
        records.append(Record(hyp, ok, g_lo - b_hi, w, cs.policy.family))
    for _ in missing:   # not bounded within the budget: nothing is decided there
        records.append(Record({k: "undecided" for k in HYPOTHESES}, None, float("inf"), {}, "not bounded"))
    hyps, conclusion, witness, figs = per_case_verdict(
        records, HYPOTHESES, assume=assume, methods={k: "bounded" for k in HYPOTHESES},
        scope={"sets": f"|a| <= {kp}" + (" (every subset)" if full else "")})
    meta = run.close()
    decided = sum(r.conclusion is not None for r in records)
    figures = {"method": "bounded", "worst_ratio_lower": fl(min(ratios)) if ratios else None,
               "derived_bound_held": bool(derived_ok), "chi_K": fl(chi(K)), "eps_mode": eps, "eta_reward": fl(eta_rho),
               "shift": fl(c), "n_cases": len(records), "n_cases_not_bounded": len(missing),
               "fraction_conclusion_decided": fl(decided / len(records)) if records else None, "k_prime": kp,
               "checked_sets": f"every set of at most {kp} sensors ({len(sets)} sets)" + (", the whole lattice" if full else ""),
               **figs, "bounds": meta, "beliefs": len(B), "policies": [s.name for s in specs]}
    notes = [f"Q~ from {desc}, shifted by {c:.6g}; greedy takes K = {model.budget} steps; Q~_t bounded by "
             f"solvers.value_bounds on every set of at most {kp} sensors"] + meta["notes"]
    return claim.result(model, hyps, conclusion, horizon=horizon, seed=seed, figures=figures, witness=witness,
                        notes=notes, beliefs=len(B), belief_set=B)
