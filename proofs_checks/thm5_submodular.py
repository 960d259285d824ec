r"""Theorem 5 (``th:submod``, Section 6.2 and appendix): submodularity of :math:`Q^\pi_t` under
conditionally independent sensors and :math:`\rho = -H`.

    *If* :math:`\mathfrak z^{t:k}` *is conditionally independent given* :math:`s^k` *and*
    :math:`\rho(b) = -H_b(s)`, *then* :math:`Q^\pi_t(b, \mathfrak a)` *is submodular in*
    :math:`\mathfrak a` *for all* :math:`\pi`:

    .. math:: Q^\pi_t(b, \mathfrak a_M \cup \{e\}) - Q^\pi_t(b, \mathfrak a_M)
              \ \ge\ Q^\pi_t(b, \mathfrak a_N \cup \{e\}) - Q^\pi_t(b, \mathfrak a_N),
              \qquad \mathfrak a_M \subseteq \mathfrak a_N,\ e \notin \mathfrak a_N.

The hypotheses are decided as the paper states them: :math:`\mathfrak z^{t:k}` conditionally
independent given :math:`s^k` (:func:`apverify.independence.decide_multistep_ci`: exact — it holds
structurally in a static world, T = I, with per-step independent sensors, and fails, with an exact
witness, for a moving target whose states are not determined by the later state) and ρ the
negative entropy (a constant offset changes no marginal gain). Eq. 16 alone (per-step
independence) is *not* the hypothesis: with T ≠ I two readings of one step are dependent given the
state k steps later (check ``ci-multistep``). The conclusion is measured
exhaustively over the whole lattice of sensor subsets, for :math:`Q^*_t`, :math:`Q^G_t` and
:math:`Q^\pi_t` of open-loop and adaptive policies, at every belief of the set and t = 1..h.

What the proof does. Lemma ``lem:GcondEnt`` writes the k-steps-to-go term as a conditional
entropy :math:`H(s^k \mid \mathbf z^{t:k})`; Lemma ``Lemma2`` then treats the observations of
:math:`\mathfrak a_M \cup \mathfrak a_N` over t..k as the union of those of :math:`\mathfrak a_M` and
:math:`\mathfrak a_N`, and applies Lemma ``Lemma4`` (supermodularity of :math:`H(s \mid \mathfrak z)`
for observations conditionally independent given *s*). Neither step survives t ≥ 2: the later
observation sets depend on π and on the earlier observations, and the first-step readings are
conditionally independent given :math:`s^t`, not given :math:`s^k`. At t = 1,
:math:`Q_1(b, \mathfrak a) = \rho(b) - \gamma H(s' \mid \mathbf z_{\mathfrak a})` and Lemma 4 applies;
this check reports t = 1 separately. The instance ``parity:`` violates the conclusion at t = 2 with
deterministic sensors, but its world moves, so the hypothesis fails there (``vacuous``); in static
worlds (``stay=1``), where every hypothesis holds exactly, the conclusion still fails for Q* (e.g.
``ring:cells=3,k=2,p=0.8,stay=1.0,false_positive=0.3``, ``docs/witnesses/``) — a valid
counterexample.

Lemma 4's own proof writes :math:`H(\mathfrak z_M \cup \mathfrak z_N \mid s) = H(\mathfrak z_M \mid s) +
H(\mathfrak z_N \mid s)`, which double counts :math:`\mathfrak z_M \cap \mathfrak z_N`; its "positive
term" :math:`H(\mathfrak z_M \cap \mathfrak z_N \mid s)` is spurious (the inequality still follows from
the submodularity of entropy). :func:`lemma4_terms` evaluates both identities.
"""

from __future__ import annotations

import numpy as np

from apverify.claims import Claim, Hypothesis
from apverify.independence import decide_multistep_ci, reading_steps
from apverify.rewards import NegativeEntropy
from proofs_checks._rounding import FLOOR_TEXT
from proofs_checks._common import (beliefs_and_policies, case_witness, element_names, fl, lattice_check,
                                   q_cases, reject_options)

__all__ = ["Theorem5Submodular", "lemma4_terms", "literal_features_figure"]

#: Witness preference: a violation of Q* is reported before one of Q^G, open-loop or adaptive Q^π.
_FAMILY_ORDER = ("optimal", "greedy", "open-loop", "adaptive")


def _entropy(P, axis=-1):
    P = np.asarray(P, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return -np.where(P > 0, P * np.log(np.where(P > 0, P, 1.0)), 0.0).sum(axis=axis)


def lemma4_terms(model, belief, M, N) -> dict:
    r"""Both sides of Lemma 4 at the predicted belief :math:`b' = bT` for sensor sets M, N.

    Returns :math:`H(s|\mathfrak z_{M\cup N}) + H(s|\mathfrak z_{M\cap N})` (``lhs``), the right-hand
    side as the paper's proof writes it (``paper_rhs``, with its extra :math:`H(\mathfrak z_{M\cap N}|s)`)
    and as it is (``true_rhs`` = :math:`H(s|\mathfrak z_M) + H(s|\mathfrak z_N)` plus the entropy
    submodularity bracket), and ``inequality_holds``: lhs ≥ :math:`H(s|\mathfrak z_M) + H(s|\mathfrak z_N)`.
    """
    p = np.asarray(belief, float) @ np.asarray(model.transition(()), float)

    def terms(A):
        O = np.asarray(model.observation_matrix(tuple(sorted(A))), float)
        H_z_s = float(p @ _entropy(O))
        H_z = float(_entropy(p @ O))
        H_s = float(_entropy(p))
        return H_s + H_z_s - H_z, H_z_s, H_z  # H(s|z), H(z|s), H(z)

    M, N = set(M), set(N)
    hu, _, Hzu = terms(M | N)
    hi, Hzi_s, Hzi = terms(M & N)
    hm, _, Hzm = terms(M)
    hn, _, Hzn = terms(N)
    bracket = Hzm + Hzn - Hzu - Hzi
    lhs = hu + hi
    return {"M": sorted(M), "N": sorted(N), "lhs": fl(lhs), "rhs": fl(hm + hn),
            "paper_rhs": fl(hm + hn + Hzi_s + bracket), "true_rhs": fl(hm + hn + bracket),
            "paper_identity_error": fl(lhs - (hm + hn + Hzi_s + bracket)),
            "true_identity_error": fl(lhs - (hm + hn + bracket)),
            "inequality_holds": bool(lhs >= hm + hn - 1e-12)}


def literal_features_figure(model, specs, horizon: int, terminal=None) -> dict:
    r"""The hypothesis under the paper's literal features (unselected readings are ∅), measured per value
    function at the initial belief (:func:`proofs_checks._literal_features.literal_feature_dependence`): a
    figure, not the verdict's reading (:data:`apverify.independence.READING`, docs/claims.md). Per policy,
    the largest |Pr(f, f' | s^k) − Pr(f | s^k) Pr(f' | s^k)| over pairs of features of the reading steps."""
    from apverify.independence import reading_steps
    from proofs_checks._literal_features import literal_feature_dependence

    steps = reading_steps(horizon, terminal)
    by = {s.name: literal_feature_dependence(model, s, model.initial_belief, horizon, steps) for s in specs}
    return {"reading": "literal features: a sensor's reading at a step if the policy selected it, else none; "
                       "independence given s^k of every pair (not the verdict's reading)",
            "belief": "b0", "reading_steps": steps, "by_policy": by,
            "dependent_policies": [k for k, v in by.items() if (v["dependence"] or 0.0) > 1e-12]}


class Theorem5Submodular(Claim):
    """Theorem 5: conditionally independent sensors and ρ = −H ⇒ Q^π_t(b, ·) submodular for all π."""

    id = "thm5-submodular"
    #: a statement the paper makes (docs/claims.md, "Which checks are claims of the paper")
    source = "paper"
    title = "Q^pi_t is submodular under conditional independence and rho = -H (Theorem 5)"
    statement = ("If z^{t:k} is conditionally independent given s^k and rho(b) = -H_b(s), then "
                 "Q^pi_t(b, a) is submodular in a for all pi: Q(b, a_M + e) - Q(b, a_M) >= "
                 "Q(b, a_N + e) - Q(b, a_N) for a_M ⊆ a_N, e ∉ a_N (Theorem 5, Section 6.2)")
    reference = "Section 6.2, Theorem 5 (th:submod); appendix Lemmas lem:GcondEnt, Lemma4, Lemma2"
    tolerance = {"value": 1e-10, "kind": "relative", "applies_to": "each submodularity inequality, scaled by max |Q|", "floor": FLOOR_TEXT}

    def default_instances(self):
        return ["ring:cells=3,k=1", "ring:cells=4,k=2", "parity:k=1", "xor:states=2,k=2"]

    def check(self, model, *, horizon=2, seed=0, beliefs=3, policies="all", n_open_loop=2, n_adaptive=2,
              tol=None, terminal=None, inject=None, method="auto", budget_seconds=None, quiet=False,
              k_prime=None, **options):
        """Measure submodularity of every Q^π_t(b, ·), t = 1..horizon, at ``beliefs`` + 1 beliefs.

        Parameters
        ----------
        beliefs : int
            Reachable beliefs sampled (with ``seed``) besides the initial belief.
        policies : str or list
            ``"all"`` (V*, V^G, open-loop, adaptive), ``"proof"`` or families joined by ``+``.
        n_open_loop, n_adaptive : int
            Sampled open-loop and adaptive policies.
        tol : float, optional
            Relative tolerance of :func:`apverify.setfun.check_submodular` (1e-10 by default).
        inject : callable, optional
            ``inject(name, t, policy, Q) -> Q`` transforms the Q tables before the lattice checks
            (negative controls).
        method : {"auto", "tree", "bounds"}
            ``bounds``: certified intervals on the sets of at most ``k_prime`` sensors
            (:func:`bounded_check`); ``auto``: the tree where it fits.
        """
        reject_options(options)
        from proofs_checks._bounded import choose_method

        chosen_method = choose_method(model, horizon, method)
        rho = model.belief_reward
        is_h = isinstance(rho, NegativeEntropy)
        B, specs = beliefs_and_policies(model, horizon, seed, beliefs=beliefs, policies=policies,
                                        n_open_loop=n_open_loop, n_adaptive=n_adaptive)
        ci = decide_multistep_ci(model, B, reading_steps(horizon, terminal))
        hyps = [ci, Hypothesis("rho = -H", is_h, f"belief reward is {rho!r}" + (
            " (a constant offset changes no marginal gain)" if is_h and rho.offset else ""), "exact",
            {"beliefs": "every belief"})]
        if chosen_method == "bounds":
            return bounded_check(self, model, B, specs, hyps, horizon=horizon, seed=seed, tol=tol, terminal=terminal,
                                 budget_seconds=budget_seconds, quiet=quiet, k_prime=k_prime)
        cases = q_cases(model, B, horizon, specs, terminal=terminal, inject=inject)
        K = model.budget
        worst, wcase, wres, wrank = -np.inf, None, None, 9
        by_family, by_t, bad_by_t, in_budget = {}, {}, {}, -np.inf
        n_bad, n_near = 0, 0
        for c in cases:
            r = lattice_check(c.values, "submodular", tol=tol, rounding=c.rounding)
            v = float(r.figures.get("max_violation", 0.0))
            by_family[c.policy.family] = max(by_family.get(c.policy.family, -np.inf), v)
            by_t[c.t] = max(by_t.get(c.t, -np.inf), v)
            n_near += r.verdict == "undecided"
            if r.verdict == "violated":
                n_bad += 1
                bad_by_t[c.t] = bad_by_t.get(c.t, 0) + 1
                rb = lattice_check(c.values, "submodular", tol=tol, max_size=K + 1, rounding=c.rounding)
                in_budget = max(in_budget, float(rb.figures.get("max_violation", 0.0)))
                # the witness: the largest violation of the most basic value function that has one
                rank = _FAMILY_ORDER.index(c.policy.family) if c.policy.family in _FAMILY_ORDER else 9
                if wcase is None or (rank, -v) < (wrank, -worst):
                    worst, wcase, wres, wrank = v, c, r, rank
        # a violation beyond the band decides the conclusion false; one within it leaves it undecided
        conclusion = False if n_bad else (None if n_near else True)
        figures = {"max_violation": fl(max([0.0] + [v for v in by_family.values()])), "n_cases": len(cases), "n_violating_cases": n_bad,
                   "n_undecided_cases": n_near,
                   "max_violation_by_family": {k: fl(max(0.0, v)) for k, v in by_family.items()},
                   "max_violation_by_t": {str(k): fl(max(0.0, v)) for k, v in sorted(by_t.items())},
                   "n_violating_cases_by_t": {str(k): bad_by_t.get(k, 0) for k in sorted(by_t)},
                   "t1_submodular": bad_by_t.get(1, 0) == 0,
                   "max_violation_Y_within_budget": fl(max(0.0, in_budget)),
                   "beliefs": len(B), "policies": [s.name for s in specs]}
        if model.n_sensors >= 3 and ci.holds and not getattr(model, "has_movements", False):
            figures["lemma4_at_initial_belief"] = lemma4_terms(model, model.initial_belief, (0, 1), (1, 2))
        if not getattr(model, "has_movements", False):
            figures["literal_features"] = literal_features_figure(model, specs, horizon, terminal)
        witness = None
        if wcase is not None:
            witness = case_witness(model, wcase, wres.witness, violation=worst)
        notes = [f"submodularity decided exhaustively on the 2^{model.n_sensors} sensor subsets of every "
                 f"case ({len(cases)} cases: {len(B)} beliefs x t=1..{horizon} x {len(specs)} value functions"
                 + (", each movement fixed" if getattr(model, "has_movements", False) else "") + ")",
                 "t = 1 is Lemma 4 (Q_1 = rho - gamma H(s'|z)); for t >= 2 the proof's Lemma 2 does not apply "
                 "(later observation sets depend on pi and on earlier readings)"]
        tolerance = dict(self.tolerance, value=1e-10 if tol is None else tol)
        if wcase is not None:
            names = witness.get("X_names", []), witness.get("Y_names", []), witness.get("e_name")
            text = (f"{wcase.label} not submodular by {worst:.4g} (gain of {names[2]} on {{{', '.join(names[0])}}} "
                    f"below its gain on {{{', '.join(names[1])}}}); {n_bad}/{len(cases)} cases")
        elif n_near:
            text = (f"no violation beyond the tolerance band, {n_near}/{len(cases)} cases within it "
                    f"(largest {max(by_t.values()):.3g})")
        else:
            text = f"every Q_t(b, ·) submodular ({len(cases)} cases)"
        return self.result(model, hyps, conclusion, horizon=horizon, seed=seed, figures=figures,
                           witness=witness, notes=notes, tolerance=tolerance, conclusion_text=text, beliefs=len(B), belief_set=B)


# --------------------------------------------------------------------------- method=bounds

def bounded_check(claim, model, B, specs, hyps, *, horizon, seed, tol, terminal, budget_seconds, quiet, k_prime):
    """Theorem 5's conclusion decided from certified intervals of Q^π_t on every set of at most K′
    sensors (:mod:`proofs_checks._bounded`): violated only by a case that fails for every value
    inside its intervals, true only when every local inequality holds with the widths added."""
    from apverify.interval_setfun import IntervalLattice, decide_intervals
    from proofs_checks._bounded import BoundedRun, checked_family, interval_cases, require_one_level

    sets, kp = checked_family(model, k_prime)
    run = BoundedRun(model, terminal=terminal, budget_seconds=budget_seconds, quiet=quiet,
                     n_tasks=horizon * len(specs) * len(B))
    require_one_level(run, model, len(B), kp, f"Q_t on every set of at most {kp} sensors")
    lat = IntervalLattice(sets)
    cases, missing = interval_cases(run, B, horizon, specs, sets)
    meta = run.close()
    results = [(decide_intervals(lat, c.lower, c.upper, "submodular", tol=tol, rounding_only=c.complete), c) for c in cases]
    bad = [(r, c) for r, c in results if r["status"] == "fails"]
    und = [(r, c) for r, c in results if r["status"] == "undecided"]
    n_total = len(cases) + len(missing)
    by_family: dict = {}
    for r, c in results:
        f = by_family.setdefault(c.policy.family, {"cases": 0, "violated": 0, "undecided": 0})
        f["cases"] += 1
        f["violated"] += r["status"] == "fails"
        f["undecided"] += r["status"] == "undecided"
    undecided_by_t: dict = {}
    for _, c in und:
        undecided_by_t[str(c.t)] = undecided_by_t.get(str(c.t), 0) + 1
    for t, _, _ in missing:
        undecided_by_t[str(t)] = undecided_by_t.get(str(t), 0) + 1
    conclusion = False if bad else (None if (und or missing) else True)
    widest = max((r.get("widest_undecided_width", 0.0) for r, _ in und), default=None)
    figures = {"method": "bounded", "n_cases": n_total, "n_violating_cases": len(bad), "n_undecided_cases": len(und),
               "n_cases_not_bounded": len(missing),
               "fraction_decided": fl((len(cases) - len(und)) / n_total) if n_total else None,
               "widest_undecided_interval": None if widest is None else fl(widest),
               "by_family": by_family, "undecided_or_missing_by_t": dict(sorted(undecided_by_t.items(), key=lambda x: int(x[0]))),
               "checked_sets": f"every set of at most {kp} sensors ({len(sets)} sets)",
               "k_prime": kp, "bounds": meta, "beliefs": len(B), "policies": [s.name for s in specs]}
    witness = None
    if bad:
        rank = {f: i for i, f in enumerate(_FAMILY_ORDER)}
        r, c = min(bad, key=lambda x: (rank.get(x[1].policy.family, 9), -x[0]["min_violation"]))
        names = element_names(model)
        w = r["witness"]
        witness = {"t": c.t, "belief_index": c.index, "belief": [fl(x) for x in c.belief], "q": c.policy.q_label,
                   "policy": c.policy.description, "X": w["X"], "Y": w["Y"], "e": w["e"],
                   "X_names": [names[i] for i in w["X"]], "Y_names": [names[i] for i in w["Y"]],
                   "e_name": names[w["e"]], "numbers": w["numbers"], "intervals": w["intervals"], "depth": c.depth}
        text = (f"{c.label} not submodular by at least {r['min_violation']:.4g} (certified intervals: gain of "
                f"{names[w['e']]} on {{{', '.join(witness['X_names'])}}} below its gain on "
                f"{{{', '.join(witness['Y_names'])}}}); {len(bad)}/{n_total} cases")
    elif und or missing:
        text = (f"{len(und)} of {n_total} cases undecided by the intervals (widest {widest if widest is None else fl(widest, 4)})"
                + (f", {len(missing)} not bounded within the budget" if missing else ""))
    else:
        text = f"every Q_t(b, ·) submodular on the sets of at most {kp} sensors ({n_total} cases, certified intervals)"
    notes = [f"Q_t(b, ·) bounded by solvers.value_bounds on every set of at most {kp} sensors ({len(sets)} sets; "
             f"{lat.n_inequalities['submodular']} local inequalities per case, which imply every diminishing-returns "
             "inequality of that family)"] + meta["notes"]
    return claim.result(model, hyps, conclusion, horizon=horizon, seed=seed, figures=figures, witness=witness,
                        notes=notes, tolerance=dict(claim.tolerance, value=1e-10 if tol is None else tol),
                        conclusion_text=text, beliefs=len(B), belief_set=B)
