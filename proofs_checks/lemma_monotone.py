r"""Lemma ``lem:mono`` (appendix, results of Section 6.2): convex values give monotone Q.

    *If* :math:`V^\pi_t` *is convex over the belief space for all t, then*
    :math:`Q^\pi_t(b, \mathfrak a)` *is monotone in* :math:`\mathfrak a`, *i.e. for all b and*
    :math:`\mathfrak a_M \subseteq \mathfrak a_N`,
    :math:`Q^\pi_t(b, \mathfrak a_M) \le Q^\pi_t(b, \mathfrak a_N)`.

The proof uses only :math:`V^\pi_{t-1}` (Jensen's inequality over the extra readings: the posterior
of :math:`\mathfrak a_M` is the expectation of the posteriors of :math:`\mathfrak a_N`). So each case
is a pair (π, t): hypothesis ":math:`V^\pi_{t-1}` convex", tested by sampled chords
:math:`V(\lambda b_1 + (1-\lambda) b_2) \le \lambda V(b_1) + (1-\lambda)V(b_2)` (a violation refutes
convexity; none found does not prove it), conclusion ":math:`Q^\pi_t(b,\cdot)` monotone at every
belief of the set", decided exhaustively on the sensor lattice. Where monotonicity fails at
(b, X, X + e), the check also tests the one chord the proof's Jensen step needs there — the
posterior of X as the average of the posteriors of X + e (:func:`~proofs_checks._common.jensen_chord`);
random chords alone miss most non-convexities of adaptive policies.

Which π have convex values. For a convex ρ (−H) and an *open-loop* policy (a fixed action for
each step to go), :math:`V^\pi_t(b) = \sum_k \gamma^k \mathbb E[\rho(b_k)]` and each term is a
perspective of a convex function of the unnormalised posterior, hence convex in b; V* is convex
(a max of convex functions). For an *adaptive* policy (a function of the belief) :math:`V^\pi` is
in general **not** convex — the action switches where the belief crosses a decision boundary —
and the hypothesis "for all π" of Theorems 6 and 7 is then false on essentially every instance.
This check measures it per policy and shows, where convexity fails, whether monotonicity fails too
(``failure_where_hypotheses_fail``).
"""

from __future__ import annotations

import numpy as np

from apverify import setfun
from apverify.claims import Claim
from proofs_checks._rounding import FLOOR_TEXT
from proofs_checks._rounding import mixture_rounding
from proofs_checks._common import (Record, beliefs_and_policies, case_witness, fl, jensen_chord,
                                   lattice_check, midpoint_convexity, per_case_verdict, policy_values,
                                   q_cases, reject_options, rho_convex)

__all__ = ["LemmaMonotone", "HYPOTHESES"]

HYPOTHESES = ("V^pi_{t-1} convex",)


class LemmaMonotone(Claim):
    """Lemma lem:mono: V^π convex ⇒ Q^π_t(b, ·) monotone."""

    id = "lemma-monotone"
    #: a statement the paper makes (docs/claims.md, "Which checks are claims of the paper")
    source = "paper"
    title = "Convex V^pi gives monotone Q^pi (Lemma lem:mono)"
    statement = ("If V^pi_t is convex over the belief space for all t, then Q^pi_t(b, a) is monotone in a: "
                 "Q^pi_t(b, a_M) <= Q^pi_t(b, a_N) for all b and a_M ⊆ a_N (Lemma lem:mono)")
    reference = "Appendix, results from subsection 6.2, Lemma lem:mono"
    tolerance = {"value": 1e-10, "kind": "relative", "applies_to": "each monotonicity inequality, scaled by max |Q|", "floor": FLOOR_TEXT}

    def check(self, model, *, horizon=2, seed=0, beliefs=3, policies="all", n_open_loop=2, n_adaptive=3,
              n_pairs=40, tol=None, terminal=None, assume=(), inject=None, method="auto", budget_seconds=None,
              quiet=False, k_prime=None, **options):
        """Per (π, t): test convexity of V^π_{t-1} by chords and monotonicity of Q^π_t(b, ·).

        Parameters
        ----------
        policies : {"all", "proof"} or families joined by "+"
            Value functions measured (default: V*, V^G, open-loop and adaptive policies).
        n_pairs : int
            Sampled chords per (π, t).
        assume : list of str
            ``["V^pi_{t-1} convex"]`` takes convexity as given (negative controls).
        inject : callable, optional
            ``inject(name, t, policy, Q) -> Q`` transforms the Q tables.
        """
        reject_options(options)
        from proofs_checks._bounded import choose_method

        chosen_method = choose_method(model, horizon, method)
        B, specs = beliefs_and_policies(model, horizon, seed, beliefs=beliefs, policies=policies,
                                        n_open_loop=n_open_loop, n_adaptive=n_adaptive)
        if chosen_method == "bounds":
            return bounded_check(self, model, B, specs, horizon=horizon, seed=seed, n_pairs=n_pairs, tol=tol,
                                 terminal=terminal, assume=assume, budget_seconds=budget_seconds, quiet=quiet,
                                 k_prime=k_prime)
        records, by_family = [], {}
        rho_ok, _ = rho_convex(model)
        for spec in specs:
            for t in range(1, horizon + 1):
                conv = midpoint_convexity(
                    lambda X, t=t, spec=spec: policy_values(model, X, t - 1, spec, terminal=terminal),
                    B, n_pairs, seed=seed + 7919 * t, rounding=mixture_rounding(model, t - 1, terminal=terminal))
                cases = q_cases(model, B, horizon, [spec], terminal=terminal, inject=inject, t_values=[t])
                worst, wcase, wres, chords, near = -np.inf, None, None, [], 0
                value_fn = lambda X, t=t, spec=spec: policy_values(model, X, t - 1, spec, terminal=terminal)
                for c in cases:
                    r = lattice_check(c.values, "monotone", tol=tol, rounding=c.rounding)
                    v = float(r.figures.get("max_violation", 0.0))
                    near += r.verdict == "undecided"
                    if r.verdict == "violated":
                        # the chord the proof's Jensen step needs, at this very failure
                        chords.append(jensen_chord(model, c.belief, r.witness.X, r.witness.e, value_fn, c.movement,
                                                   rounding=mixture_rounding(model, t - 1, terminal=terminal)))
                        if v > worst:
                            worst, wcase, wres = v, c, r
                # monotone at every belief: False beyond the band, None if within it somewhere
                mono = False if wcase is not None else (None if near else True)
                refuted = [ch for ch in chords if not ch["holds"]]
                if refuted and conv["holds"]:
                    conv = {"holds": False, "max_gap": max(ch["max_gap"] for ch in refuted), "pairs": conv["pairs"],
                            "worst": dict(max(refuted, key=lambda ch: ch["max_gap"]), found_by="posterior chord")}
                fam = by_family.setdefault(spec.family, {"cases": 0, "convex": 0, "monotone": 0,
                                                         "max_monotonicity_violation": 0.0})
                fam["cases"] += 1
                fam["convex"] += int(conv["holds"])
                fam["monotone"] += int(mono is True)
                fam["max_monotonicity_violation"] = fl(max(fam["max_monotonicity_violation"], max(worst, 0.0)))
                if wcase is None:
                    w = {"t": t, "q": spec.q_label, "policy": spec.description}
                else:
                    w = case_witness(model, wcase, wres.witness, violation=worst)
                w["convexity_of_V_t-1"] = {"holds": conv["holds"], "max_gap": conv["max_gap"],
                                           "pairs": conv["pairs"], **({} if conv["holds"] else {"worst": conv["worst"]})}
                structural = rho_ok == "holds" and spec.family in ("optimal", "open-loop")
                status = "fails" if not conv["holds"] else ("holds" if structural else "undecided")
                w["convexity_of_V_t-1"]["status"] = status
                records.append(Record({HYPOTHESES[0]: status}, mono, -max(worst, 0.0), w, spec.family))
        hyps, conclusion, witness, figs = per_case_verdict(
            records, HYPOTHESES, assume=assume, methods={HYPOTHESES[0]: "exact"},
            reasons={HYPOTHESES[0]: "decided true by structure (V_0 = rho convex; V* a max of convex functions; "
                                    "open-loop V^pi by the perspective argument), false by a chord above the "
                                    "value (sampled or the proof's posterior chord), undecided otherwise"},
            scope={"policies": ", ".join(s.name for s in specs), "beliefs": f"the check's {len(B)} beliefs"})
        figures = {"by_family": by_family, **figs, "beliefs": len(B), "policies": [s.name for s in specs]}
        notes = [f"cases are (pi, t) for {len(specs)} value functions x t=1..{horizon}; monotonicity decided "
                 f"on the 2^{model.n_sensors} sensor subsets at {len(B)} beliefs; convexity by {n_pairs} "
                 "sampled chords (seeded) through the belief set and Dirichlet(1) beliefs",
                 "open-loop policies and V* have convex values when rho is convex; adaptive ones need not"]
        return self.result(model, hyps, conclusion, horizon=horizon, seed=seed, figures=figures,
                           witness=witness, notes=notes, beliefs=len(B), belief_set=B)


# --------------------------------------------------------------------------- method=bounds

def bounded_check(claim, model, B, specs, *, horizon, seed, n_pairs, tol, terminal, assume, budget_seconds, quiet,
                  k_prime):
    """Lemma lem:mono on certified intervals: per (π, t), Q^π_t(b, ·) monotone on every set of at
    most K′ sensors (:func:`apverify.interval_setfun.decide_intervals`); the hypothesis "V^π_{t-1}
    convex" decided true by structure (V_0 = ρ, V*, open-loop π, ρ convex), false by a chord whose
    interval lies above the interval chord, undecided otherwise."""
    from apverify.beliefs import as_rng
    from apverify.interval_setfun import IntervalLattice, decide_intervals
    from proofs_checks._bounded import BoundedRun, checked_family, kind_of, require_one_level

    sets, kp = checked_family(model, k_prime)
    pairs = max(0, min(int(n_pairs), 4))
    run = BoundedRun(model, terminal=terminal, budget_seconds=budget_seconds, quiet=quiet,
                     n_tasks=len(specs) * horizon * (len(B) + (1 if pairs else 0)))
    require_one_level(run, model, len(B), kp, f"Q_t on every set of at most {kp} sensors")
    lat = IntervalLattice(sets)
    rho_ok, _ = rho_convex(model)
    rng = as_rng(seed)
    records, by_family, missing = [], {}, 0
    for spec in specs:
        kind, pol = kind_of(spec)
        for t in range(1, horizon + 1):
            structural = rho_ok == "holds" and (t == 1 or spec.family in ("optimal", "open-loop"))
            conv_status, chord = ("holds" if structural else "undecided"), None
            if not structural and pairs:
                i, j = rng.integers(len(B), size=2)
                lam = rng.uniform(0.1, 0.9, size=pairs)
                P1 = B[rng.integers(len(B), size=pairs)]
                P2 = rng.dirichlet(np.ones(model.n_states), size=pairs)
                M = lam[:, None] * P1 + (1 - lam[:, None]) * P2
                bd = run.values(np.vstack([P1, P2, M]), t - 1, kind, pol)
                if bd is not None:
                    lo, hi = bd.lower, bd.upper
                    gap = lo[2 * pairs:] - (lam * hi[:pairs] + (1 - lam) * hi[pairs:2 * pairs])
                    k = int(np.argmax(gap))
                    scale = float(np.max(np.abs(np.r_[lo, hi])))
                    if setfun.decide_at_most(gap[k], 0.0, scale, tol=1e-9) == "fails":
                        conv_status = "fails"
                        chord = {"gap_at_least": fl(gap[k]), "b1": [fl(x) for x in P1[k]], "b2": [fl(x) for x in P2[k]],
                                 "lambda": fl(lam[k])}
            worst, wcase, wres, near = -np.inf, None, None, 0
            for i, b in enumerate(B):
                bd = run.q_values(b[None], t, sets, kind, pol)
                if bd is None:
                    missing += 1
                    near += 1
                    continue
                r = decide_intervals(lat, bd.lower[0], bd.upper[0], "monotone", tol=tol, rounding_only=bool(bd.complete))
                if r["status"] == "fails" and r["min_violation"] > worst:
                    worst, wcase, wres = r["min_violation"], (i, b, bd.depth), r
                near += r["status"] == "undecided"
            mono = False if wcase is not None else (None if near else True)
            fam = by_family.setdefault(spec.family, {"cases": 0, "convex": 0, "monotone": 0, "not_monotone": 0})
            fam["cases"] += 1
            fam["convex"] += int(conv_status == "holds")
            fam["monotone"] += int(mono is True)
            fam["not_monotone"] += int(mono is False)
            w = {"t": t, "q": spec.q_label, "policy": spec.description,
                 "convexity_of_V_t-1": {"status": conv_status, **({"chord": chord} if chord else {})}}
            if wcase is not None:
                i, b, depth = wcase
                w.update(belief_index=i, belief=[fl(x) for x in b], X=wres["witness"]["X"], Y=wres["witness"]["Y"],
                         e=wres["witness"]["e"], numbers=wres["witness"]["numbers"],
                         intervals=wres["witness"]["intervals"], depth=depth)
            records.append(Record({HYPOTHESES[0]: conv_status}, mono, -max(worst, 0.0), w, spec.family))
    meta = run.close()
    hyps, conclusion, witness, figs = per_case_verdict(
        records, HYPOTHESES, assume=assume, methods={HYPOTHESES[0]: "bounded"},
        reasons={HYPOTHESES[0]: "decided true by structure (V_0 = rho; V*; open-loop V^pi), false by a chord "
                                "whose certified interval lies above the chord's, undecided otherwise"},
        scope={"policies": ", ".join(s.name for s in specs), "beliefs": f"the check's {len(B)} beliefs",
               "sets": f"|a| <= {kp}"})
    figures = {"method": "bounded", "by_family": by_family, **figs, "n_q_cases_not_bounded": missing,
               "checked_sets": f"every set of at most {kp} sensors ({len(sets)} sets)", "bounds": meta,
               "beliefs": len(B), "policies": [s.name for s in specs]}
    notes = [f"Q^pi_t(b, ·) bounded by solvers.value_bounds on every set of at most {kp} sensors; monotonicity "
             "decided where the intervals decide it"] + meta["notes"]
    return claim.result(model, hyps, conclusion, horizon=horizon, seed=seed, figures=figures, witness=witness,
                        notes=notes, beliefs=len(B), belief_set=B)
