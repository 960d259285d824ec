r"""Lemma 8 (``etasubmod``, appendix results of Section 6.3): tangent approximations are
ε'-submodular.

    *If* :math:`\|V^\pi_{t-1} - \tilde V^\pi_{t-1}\|_\infty \le \eta` *and* :math:`Q^\pi_t(b,\mathfrak a)`
    *is submodular in* :math:`\mathfrak a`, *then* :math:`\tilde Q^\pi_t(b,\mathfrak a)` *is*
    ε'-*submodular in* :math:`\mathfrak a` *for all b, where* :math:`\varepsilon' = 4(\gamma+1)\eta`:

    .. math:: \tilde Q(b, a_e \cup \mathfrak a_M) - \tilde Q(b, \mathfrak a_M) \ \ge\
              \tilde Q(b, a_e \cup \mathfrak a_N) - \tilde Q(b, \mathfrak a_N) - \varepsilon'.

:math:`\tilde Q` uses :math:`\tilde\rho`, tangents of ρ (``tangents="per-state:2"``). Each case is
(π, t, b) for V*/Ṽ*, V^G/Ṽ^G and fixed open-loop and adaptive π. Hypotheses per case:

* :math:`Q^\pi_t(b,\cdot)` submodular (exhaustive on the lattice);
* (not a hypothesis: the proof also uses :math:`\rho - \tilde\rho \le \eta`, but that term does not
  depend on the sensor set and cancels in the ε-submodularity inequality; reported as
  ``reward_error_within_eta``, with η_ρ certified);
* :math:`|V^\pi_{t-1} - \tilde V^\pi_{t-1}| \le \eta` where the proof needs it, at the posteriors
  :math:`b^{\mathfrak a,\mathbf z}` of every set: from the tables,
  :math:`\mathbb E_{\mathbf z}[V - \tilde V](b^{\mathfrak a,\mathbf z}) = [(Q - \tilde Q)(b,\mathfrak a)
  - (\rho - \tilde\rho)(b)]/\gamma`; a value above η refutes the sup-norm hypothesis.

Conclusion per case: the smallest ε of :math:`\tilde Q^\pi_t(b,\cdot)` (``eps_found``) is at most
``eps_allowed`` = 4(γ+1)η. η is the reward error η_ρ by default (``eta="reward"``, "η from the
tangents"); since the value error accumulates over the horizon, the value hypothesis then fails for
t ≥ 2, and ``eta="horizon"`` (η_ρ Σ_{k<t} γ^k) or ``"paper"`` (η_ρ/(1−γ)) bound it (see
:mod:`proofs_checks._approx`). ``by_eta_mode`` reports all three.

Also measured: the appendix lemma before Lemma 8 claims :math:`\|V^G - \tilde V^G\|_\infty \le
C\delta^\alpha/(1-\gamma)` because "the greedy Bellman operator is a contraction"; greedy
maximisation is not non-expansive, and ``greedy_value_error`` compares the measured error of V^G
with the fixed-policy bound η_ρ Σ γ^k.
"""

from __future__ import annotations

import numpy as np

from apverify.bounds import eps_prime
from apverify.claims import Claim
from apverify.errors import UsageError
from proofs_checks._approx import ETA_MODES, approximate, eta_for
from apverify import setfun
from apverify.setfun import UNIT_ROUNDOFF
from proofs_checks._rounding import at_most, tree_rounding
from proofs_checks._common import (Case, Record, beliefs_and_policies, case_witness, conclusion_of, fl, lattice_check,
                                   lattice_status, per_case_verdict, q_rows, reject_options, sensor_lattices)

__all__ = ["LemmaEpsSubmodular", "HYPOTHESES", "paired_cases"]

#: The lemma's two hypotheses as stated. The proof also uses rho - rho~ <= eta, but rho(b) - rho~(b)
#: does not depend on the sensor set and cancels in every difference of the eps-submodularity
#: inequality, so it is not a hypothesis; it is reported as ``figures["reward_error_within_eta"]``.
HYPOTHESES = ("Q^pi_t submodular", "|V^pi_{t-1} - V~^pi_{t-1}| <= eta")


def _post_error(model, approx, t, terminal, big, drho, g):
    r"""A proven bound on the rounding of :math:`|(Q_t - \tilde Q_t) - \Delta\rho|/\gamma` (the posterior value
    error) from the tree values' derived errors (:mod:`proofs_checks._rounding`): E_t of both models, E_0 (ρ's
    own rounding) of both, the three subtractions, the division; ``None`` where either is not derived."""
    r_q, r_qt = tree_rounding(model, t, terminal=terminal), tree_rounding(approx, t, terminal=terminal)
    r_0, r_0t = tree_rounding(model, 0), tree_rounding(approx, 0)
    if None in (r_q, r_qt, r_0, r_0t):
        return None
    u = UNIT_ROUNDOFF
    num = r_q.error + r_qt.error + r_0.error + r_0t.error + u * (4 * big + 3 * abs(drho))
    return num * (1 + 1e-6) / g + u * (2 * big + abs(drho)) / g


def paired_cases(model, approx, beliefs, horizon, specs, *, terminal=None, inject=None):
    """Yield (spec, t, i, movement, Q row, Q~ row, posterior value error, Δρ(b_i), largest |Q|, |Q~| of the
    belief's row) over the sensor lattice."""
    g = float(model.discount)
    drho = (np.asarray(model.belief_reward.value(beliefs), float)
            - np.asarray(approx.belief_reward.value(beliefs), float))
    for t in range(1, horizon + 1):
        for spec in specs:
            Q, _ = q_rows(model, beliefs, t, spec, terminal=terminal, inject=inject, name="Q")
            Qt, _ = q_rows(approx, beliefs, t, spec, terminal=terminal, inject=inject, name="Qtilde")
            for i in range(len(beliefs)):
                post_err = np.abs((Q[i] - Qt[i]) - drho[i]) / g
                big = float(np.nanmax(np.abs(np.r_[Q[i], Qt[i]])))
                for (m, q), (_, qt) in zip(sensor_lattices(model, Q[i]), sensor_lattices(model, Qt[i])):
                    yield spec, t, i, m, q, qt, float(np.nanmax(post_err)), float(drho[i]), big


class LemmaEpsSubmodular(Claim):
    """Lemma 8: ‖V^π − Ṽ^π‖ ≤ η and Q^π submodular ⇒ Q̃^π is 4(γ+1)η-submodular."""

    id = "lemma-eps-submodular"
    #: a statement the paper makes (docs/claims.md, "Which checks are claims of the paper")
    source = "paper"
    title = "Tangent-approximated Q is 4(gamma+1)eta-submodular (Lemma etasubmod)"
    statement = ("If ||V^pi_{t-1} - V~^pi_{t-1}||_inf <= eta and Q^pi_t(b, a) is submodular in a, then "
                 "Q~^pi_t(b, a) is eps'-submodular in a for all b, where eps' = 4(gamma + 1) eta "
                 "(Lemma etasubmod)")
    reference = "Appendix, results from subsection 6.3, Lemma etasubmod (Lemma 8)"

    def check(self, model, *, horizon=2, seed=0, beliefs=3, tangents="per-state:2", eta="reward",
              policies="all", n_open_loop=2, n_adaptive=2, tol=None, terminal=None, assume=(), inject=None,
              method="auto", budget_seconds=None, quiet=False, k_prime=None, **options):
        """Measure ε of Q̃^π_t against ε' = 4(γ+1)η on every case.

        Parameters
        ----------
        tangents : str
            Tangent strategy ``NAME:COUNT`` of :data:`apverify.tangents.STRATEGIES`.
        eta : {"reward", "horizon", "paper"} or float
            How η is obtained from the certified reward error (module docstring).
        assume : list of str
            Hypotheses taken as given (names of :data:`HYPOTHESES`).
        inject : callable, optional
            ``inject(name, t, policy, table) -> table`` for ``"Q"`` and ``"Qtilde"`` (negative controls).
        """
        reject_options(options)
        from proofs_checks._bounded import choose_method

        chosen_method = choose_method(model, horizon, method)
        if chosen_method == "bounds" and inject is not None:
            raise UsageError("option inject: only with method=tree")
        approx, gamma, eres = approximate(model, tangents, seed)
        eta_rho = float(eres.bound)
        g = float(model.discount)
        B, specs = beliefs_and_policies(model, horizon, seed, beliefs=beliefs, policies=policies,
                                        n_open_loop=n_open_loop, n_adaptive=n_adaptive)
        if chosen_method == "bounds":
            return bounded_check(self, model, approx, B, specs, horizon=horizon, seed=seed, eta=eta, eta_rho=eta_rho,
                                 tangents=tangents, n_tangents=int(np.asarray(gamma.vectors).shape[0]), tol=tol,
                                 terminal=terminal, assume=assume, budget_seconds=budget_seconds, quiet=quiet,
                                 k_prime=k_prime)
        reward_ok = True
        records, by_t, by_mode, greedy_err = [], {}, {m: {"violations": 0, "value_hypothesis_refuted": 0}
                                                      for m in ETA_MODES}, {}
        for spec, t, i, m, q, qt, post_err, drho, big in paired_cases(model, approx, B, horizon, specs,
                                                                  terminal=terminal, inject=inject):
            e = eta_for(eta, eta_rho, g, t)
            allowed = eps_prime(g, e)
            sub = lattice_check(q, "submodular", tol=tol, rounding=tree_rounding(model, t, terminal=terminal))
            eps = lattice_check(qt, "epsilon", tol=tol, claimed=allowed,
                                rounding=tree_rounding(approx, t, terminal=terminal))
            found = float(eps.figures["epsilon"])
            scale = 1e-10 * max(1.0, float(np.nanmax(np.abs(qt))))
            proven = spec.kind != "greedy" and e >= eta_for("horizon", eta_rho, g, t) * (1 - 1e-12)
            # the error at the posteriors is a lower bound on the sup norm: above eta (beyond the
            # tolerance band) it refutes the hypothesis; the certificate proves it for a fixed policy or V*
            measured = at_most(post_err, e, max(abs(e), 1.0), _post_error(model, approx, t, terminal, big, drho, g))
            value_status = "fails" if measured == "fails" else ("holds" if proven else "undecided")
            reward_ok &= bool(eta_rho <= e * (1 + 1e-12))
            hyp = {HYPOTHESES[0]: lattice_status(sub), HYPOTHESES[1]: value_status}
            case = Case(t, i, B[i], spec, qt, m)
            w = case_witness(model, case, eps.witness, eps_found=found, eps_allowed=allowed, eta=e,
                             eta_reward=eta_rho, value_error_at_posteriors=post_err,
                             Q_submodular=sub.verdict)
            records.append(Record(hyp, conclusion_of(lattice_status(eps)), allowed - found, w, spec.family))
            row = by_t.setdefault(str(t), {"eps_found": 0.0, "eps_allowed": allowed, "value_error": 0.0})
            row["eps_found"] = fl(max(row["eps_found"], found))
            row["value_error"] = fl(max(row["value_error"], post_err))
            if spec.kind == "greedy":
                greedy_err[str(t)] = fl(max(greedy_err.get(str(t), 0.0), post_err))
            for mode in ETA_MODES:
                em = eta_for(mode, eta_rho, g, t)
                by_mode[mode]["violations"] += int(hyp[HYPOTHESES[0]] == "holds" and found > eps_prime(g, em) + scale)
                by_mode[mode]["value_hypothesis_refuted"] += int(post_err > em + scale)
        hyps, conclusion, witness, figs = per_case_verdict(
            records, HYPOTHESES, assume=assume,
            methods={HYPOTHESES[0]: "exact", HYPOTHESES[1]: "certified"},
            reasons={HYPOTHESES[1]: "certified where eta >= eta_rho sum_{k<t} gamma^k for a fixed policy or V* (the "
                                    "same belief process, a non-expansive max); for V^G or a smaller eta it is only "
                                    "measured at the case's posteriors: refuted there (fails) or undecided"})
        judged = [r for r in records if all(r.hypotheses[k] == "holds" or k in assume for k in HYPOTHESES)] or records
        worst = max(judged, key=lambda r: r.witness["eps_found"] / max(r.witness["eps_allowed"], 1e-300))
        for mode in ETA_MODES:
            by_mode[mode]["eta_t1"] = fl(eta_for(mode, eta_rho, g, 1))
            by_mode[mode][f"eta_t{horizon}"] = fl(eta_for(mode, eta_rho, g, horizon))
        figures = {"eps_found": worst.witness["eps_found"], "eps_allowed": worst.witness["eps_allowed"],
                   "eps_by_t": by_t, "eta_reward": fl(eta_rho), "eta_reward_attained": fl(eres.value),
                   "eta_mode": eta, "n_tangents": int(np.asarray(gamma.vectors).shape[0]),
                   "by_eta_mode": by_mode, "reward_error_within_eta": reward_ok,
                   "greedy_value_error": {"measured_at_posteriors": greedy_err,
                                          "fixed_policy_bound": {str(t): fl(eta_for("horizon", eta_rho, g, t))
                                                                 for t in range(1, horizon + 1)}},
                   **figs, "beliefs": len(B), "policies": [s.name for s in specs]}
        notes = [f"rho~ = max of {figures['n_tangents']} tangents ({tangents}); eta_rho = sup|rho - rho~| = "
                 f"{eta_rho:.6g} certified ({eres.method})",
                 f"eta = {eta!r}: eps' = 4(gamma+1) eta per t; the value hypothesis is measured at the posteriors "
                 "b^{a,z} (where the proof uses it), a lower bound on the sup norm"]
        return self.result(model, hyps, conclusion, horizon=horizon, seed=seed, figures=figures,
                           witness=witness, notes=notes, beliefs=len(B), belief_set=B)


def bounded_check(claim, model, approx, B, specs, *, horizon, seed, eta, eta_rho, tangents, n_tangents, tol, terminal,
                  assume, budget_seconds, quiet, k_prime):
    r"""Lemma 8 on certified intervals of :math:`Q^\pi_t` (the model) and :math:`\tilde Q^\pi_t` (the
    tangent approximation) over the sets of at most K′ sensors (:func:`proofs_checks._bounded.lattice_family`;
    by default every subset when the 2^N sets fit).

    Per case: "Q^π_t submodular" from the intervals (refuted on the family is refuted; holds only on
    the whole lattice); the value hypothesis certified as on the tree for a fixed policy or V* with
    η ≥ η_ρ Σ_{k<t} γ^k, otherwise refuted when the smallest possible :math:`|E_z[V - \tilde V]|`
    at the posteriors exceeds η; the conclusion from :func:`apverify.interval_setfun.epsilon_intervals`:
    false when ε of Q̃ exceeds ε' for every value inside the intervals, true when it stays below
    ε' for every value — like Theorem 5's bounded conclusion, on the checked sets, which the result
    states (``checked_sets``; the whole lattice by default up to 10 sensors)."""
    from apverify.interval_setfun import IntervalLattice, decide_intervals, epsilon_intervals
    from proofs_checks._bounded import (BoundedRun, interval_cases, lattice_family, on_family,
                                        require_one_level)

    g = float(model.discount)
    sets, kp, full = lattice_family(model, k_prime)
    half = None if budget_seconds is None else budget_seconds / 2
    n_tasks = horizon * len(specs) * len(B)
    run = BoundedRun(model, terminal=terminal, budget_seconds=half, quiet=quiet, n_tasks=n_tasks)
    run_t = BoundedRun(approx, terminal=terminal, budget_seconds=half, quiet=quiet, n_tasks=n_tasks)
    require_one_level(run, model, len(B), kp, f"Q_t on every set of at most {kp} sensors")
    lat = IntervalLattice(sets)
    drho = (np.asarray(model.belief_reward.value(B), float) - np.asarray(approx.belief_reward.value(B), float))
    cases, missing = interval_cases(run, B, horizon, specs, sets)
    cases_t, missing_t = interval_cases(run_t, B, horizon, specs, sets)
    tilde = {(c.t, c.policy.name, c.index): c for c in cases_t}
    records, by_t, widest = [], {}, 0.0
    open_cases = len(missing) + sum(1 for c in cases if (c.t, c.policy.name, c.index) not in tilde)
    for cq in cases:
        ct = tilde.get((cq.t, cq.policy.name, cq.index))
        if ct is None:
            continue
        t, i, spec = cq.t, cq.index, cq.policy
        e = eta_for(eta, eta_rho, g, t)
        allowed = eps_prime(g, e)
        sub = decide_intervals(lat, cq.lower, cq.upper, "submodular", tol=tol, rounding_only=cq.complete)
        er = epsilon_intervals(lat, ct.lower, ct.upper)
        sc = max(1.0, float(np.max(np.abs(np.r_[ct.lower, ct.upper]))))
        if setfun.decide_at_most(er["eps_lower"], allowed, sc, tol=tol) == "fails":
            concl = False
        elif setfun.decide_at_most(er["eps_upper"], allowed, sc, tol=tol) == "holds":   # on the checked sets
            concl = True
        else:
            concl = None
        # the smallest |E_z[V - V~]| the intervals allow at the posteriors of the family's sets
        dlo = cq.lower - ct.upper - drho[i]
        dhi = cq.upper - ct.lower - drho[i]
        post_lower = float(np.max(np.maximum(0.0, np.maximum(dlo, -dhi)))) / g
        proven = spec.kind != "greedy" and e >= eta_for("horizon", eta_rho, g, t) * (1 - 1e-12)
        measured = setfun.decide_at_most(post_lower, e, max(abs(e), 1.0))
        value_status = "fails" if measured == "fails" else ("holds" if proven else "undecided")
        hyp = {HYPOTHESES[0]: on_family(sub["status"], full), HYPOTHESES[1]: value_status}
        widest = max(widest, float(np.max(ct.upper - ct.lower)), float(np.max(cq.upper - cq.lower)))
        w = {"t": t, "belief_index": i, "belief": [fl(x) for x in cq.belief], "q": f"Q~{spec.q_label[1:]}",
             "policy": spec.description, "eps_found": [fl(er["eps_lower"]), fl(er["eps_upper"])],
             "eps_allowed": fl(allowed), "eta": fl(e), "eta_reward": fl(eta_rho),
             "value_error_at_posteriors_at_least": fl(post_lower), "Q_submodular": sub["status"],
             "depth": [cq.depth, ct.depth], **({"witness": er["witness"]} if "witness" in er else {})}
        records.append(Record(hyp, concl, allowed - er["eps_upper"], w, spec.family))
        row = by_t.setdefault(str(t), {"eps_found_lower": 0.0, "eps_found_upper": 0.0, "eps_allowed": fl(allowed)})
        row["eps_found_lower"] = fl(max(row["eps_found_lower"], er["eps_lower"]))
        row["eps_found_upper"] = fl(max(row["eps_found_upper"], er["eps_upper"]))
    for _ in range(open_cases):   # not bounded within the budget: nothing is decided there
        records.append(Record({k: "undecided" for k in HYPOTHESES}, None, float("inf"), {}, "not bounded"))
    hyps, conclusion, witness, figs = per_case_verdict(
        records, HYPOTHESES, assume=assume, methods={HYPOTHESES[0]: "bounded", HYPOTHESES[1]: "certified"},
        scope={"sets": f"|a| <= {kp}" + (" (every subset)" if full else "")},
        reasons={HYPOTHESES[0]: "decided from certified intervals" + ("" if full else
                                f"; on the sets of at most {kp} sensors it can be refuted, not established"),
                 HYPOTHESES[1]: "certified where eta >= eta_rho sum_{k<t} gamma^k for a fixed policy or V*; otherwise "
                                "refuted when the smallest error the intervals allow at the posteriors exceeds eta"})
    meta = {"model": run.close(), "approximation": run_t.close()}
    decided = sum(r.conclusion is not None for r in records)
    figures = {"method": "bounded", "eps_by_t": by_t, "eta_reward": fl(eta_rho), "eta_mode": eta,
               "n_tangents": n_tangents, "n_cases": len(records), "n_cases_not_bounded": open_cases,
               "fraction_conclusion_decided": fl(decided / len(records)) if records else None,
               "widest_interval": fl(widest), "k_prime": kp,
               "checked_sets": f"every set of at most {kp} sensors ({len(sets)} sets)" + (", the whole lattice" if full else ""),
               **figs, "bounds": meta, "beliefs": len(B), "policies": [s.name for s in specs]}
    notes = [f"rho~ = max of {n_tangents} tangents ({tangents}); eta_rho = sup|rho - rho~| = {eta_rho:.6g} certified",
             f"Q_t and Q~_t bounded by solvers.value_bounds on every set of at most {kp} sensors"
             + ("" if full else "; a property established there is not established on the whole lattice")]
    notes += meta["model"]["notes"] + meta["approximation"]["notes"]
    return claim.result(model, hyps, conclusion, horizon=horizon, seed=seed, figures=figures, witness=witness,
                        notes=notes, beliefs=len(B), belief_set=B)
