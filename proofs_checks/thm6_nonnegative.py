r"""Theorem 6 (``th:core``, Section 6.2 and appendix): the greedy bound for shifted negative entropy.

    *If* :math:`\mathfrak z^{t:k}` *is conditionally independent given* :math:`s^k`,
    :math:`V^\pi_t` *is convex over the belief space for all t, π, and*
    :math:`\rho(b) = -H_b(s) + \log(\tfrac{1}{|S|})`, *then for all b*

    .. math:: V^G_t(b) \ \ge\ (1 - e^{-1})^{2t}\, V^*_t(b).

The proof invokes Theorem 4 and claims :math:`Q^G_t` is non-negative "as entropy is always positive
and is maximum when b is uniform". But :math:`0 \le H_b \le \log|S|` gives
:math:`-2\log|S| \le -H_b + \log(1/|S|) \le -\log|S| < 0`: the printed shift makes ρ, every
:math:`Q^\pi_t` and every :math:`V_t` *negative*, and then :math:`V^G_t \le V^*_t < 0` contradicts the
conclusion at every belief, for every instance with |S| ≥ 2. With the opposite sign, :math:`+\log|S|`,
ρ ≥ 0 and the conclusion can be measured meaningfully.

The check applies the shift itself (``shift="paper"`` by default; ``"corrected"`` for +log|S|;
both are always in ``by_shift``). Hypotheses, as the paper states them, each decided exactly:
:math:`\mathfrak z^{t:k}` conditionally independent given :math:`s^k`
(:func:`apverify.independence.decide_multistep_ci`), ρ = −H (before the shift), and
":math:`V^\pi_t` convex for all t, π" (:func:`~proofs_checks._common.convexity_for_all_policies`:
it holds when only one sensor set is feasible, so every policy is one open-loop policy, and fails
otherwise by a constructed belief policy that switches sensor sets). The value functions the proof
uses are reported in ``convexity`` (V* and open-loop V^π exactly convex, V^G and adaptive
policies by sampled chords, which can only refute; ``policies`` chooses them). A witness where
every hypothesis holds: ``ring:cells=2,k=2,mode=exactly,stay=1.0`` (``docs/witnesses/``). Non-negativity is **not** a hypothesis of Theorem 6 but a step of its proof;
it is reported in ``proof_steps`` with the other hypotheses of Theorem 4 (monotone and submodular
:math:`Q^G_t`) as measured. ``ratio_by_t`` (for the suite plots) is the smallest :math:`V^G_t/V^*_t`
with the corrected shift, the only shift under which that ratio compares like with like.
"""

from __future__ import annotations

import numpy as np

from apverify.bounds import entropy_shift, nonnegativity_shift
from proofs_checks._rounding import VALUES_FLOOR_TEXT
from apverify.claims import Claim
from apverify.errors import UsageError
from apverify.independence import decide_multistep_ci, reading_steps
from proofs_checks._common import (SHIFTS, assumed, beliefs_and_policies, convexity_for_all_policies, fl,
                                   policy_set, proof_class_convexity, reject_options, shift_amount,
                                   held_word, paper_shift_hypothesis)
from proofs_checks.thm4_greedy_bound import (bounded_comparison, bounded_value_table, greedy_bound_table, plot_ratios,
                                             q_hypotheses, shifted_comparison)
from apverify.bounds import greedy_bellman_ratio
from proofs_checks._common import reward_floor

__all__ = ["Theorem6Nonnegative"]


class Theorem6Nonnegative(Claim):
    """Theorem 6: with ρ = −H + log(1/|S|), V^G_t ≥ (1 − 1/e)^{2t} V*_t (the shift has the wrong sign)."""

    id = "thm6-nonnegative"
    #: a statement the paper makes (docs/claims.md, "Which checks are claims of the paper")
    source = "paper"
    title = "Greedy bound for rho = -H + log(1/|S|) (Theorem 6)"
    statement = ("If z^{t:k} is conditionally independent given s^k, V^pi_t is convex over the belief space "
                 "for all t, pi, and rho(b) = -H_b(s) + log(1/|S|), then for all b "
                 "V^G_t(b) >= (1 - e^-1)^{2t} V*_t(b) (Theorem 6, th:core)")
    reference = "Section 6.2, Theorem 6 (th:core); appendix proof via Theorem 4, Theorem 5, Lemma lem:mono"

    def default_instances(self):
        return ["ring:cells=3,k=1", "ring:cells=4,k=2"]

    def check(self, model, *, horizon=2, seed=0, beliefs=3, shift="paper", policies="proof", n_open_loop=2,
              n_adaptive=2, n_pairs=40, tol=None, terminal=None, assume=(), inject=None, method="auto",
              budget_seconds=None, quiet=False, **options):
        """Measure Theorem 6's conclusion under ``shift`` (default: the paper's log(1/|S|)).

        Parameters
        ----------
        shift : {"paper", "corrected", "none"} or float
            Constant added to the model's ρ (``"paper"`` replaces any offset of −H by log(1/|S|)).
        policies : {"proof", "all"} or families joined by "+"
            Value functions whose convexity is tested.
        n_pairs : int
            Sampled chords per value function and t.
        assume : list of str
            Hypotheses taken as given (e.g. ``["V^pi_t convex"]``).
        inject : callable, optional
            ``inject(name, t, kind, array) -> array`` (``"V"`` and ``"Q"``), for negative controls.
        method : {"auto", "tree", "bounds"}
            ``bounds``: V*_t and V^G_t from certified intervals (:func:`bounded_check`).
        budget_seconds, quiet
            Bounds only: the time budget and no progress bar.
        """
        reject_options(options)
        from proofs_checks._bounded import choose_method

        chosen_method = choose_method(model, horizon, method)
        if chosen_method == "bounds" and inject is not None:
            raise UsageError("option inject: only with method=tree")
        B, specs = beliefs_and_policies(model, horizon, seed, beliefs=beliefs, policies=policies,
                                        n_open_loop=n_open_loop, n_adaptive=n_adaptive)
        if chosen_method == "bounds":
            return bounded_check(self, model, B, horizon=horizon, seed=seed, shift=shift, terminal=terminal,
                                 assume=assume, budget_seconds=budget_seconds, quiet=quiet)
        conv = convexity_for_all_policies(model, B, horizon, terminal=terminal)
        conv_details = proof_class_convexity(model, B, horizon, specs, n_pairs=n_pairs, seed=seed, terminal=terminal)
        c = shift_amount(model, shift)
        hyps = [decide_multistep_ci(model, B, reading_steps(horizon, terminal)), conv,
                paper_shift_hypothesis(model, c, shift)]  # the shift is part of the hypothesis (issue 26)
        hyps = assumed(hyps, assume)
        table = greedy_bound_table(model, B, horizon, terminal=terminal, inject=inject)
        by_shift = {m: shifted_comparison(model, B, table, shift_amount(model, m), terminal=terminal)
                    for m in SHIFTS if m != "none"}
        chosen = shifted_comparison(model, B, table, c, terminal=terminal)
        S = model.n_states
        grd = [s for s in specs if s.kind == "greedy"] or policy_set(model, horizon, seed, families=("greedy",))
        steps = {}
        for mode in ("paper", "corrected"):
            q_h, q_fig = q_hypotheses(model, B, horizon, grd, shift=shift_amount(model, mode), tol=tol,
                                      terminal=terminal, inject=inject)
            steps[mode] = {h.name: h.holds for h in q_h}
            steps[mode]["min_QG"] = q_fig["min_Q"]
            steps[mode]["max_QG"] = q_fig["max_Q"]
            steps[mode]["reason_non_negative"] = q_h[0].reason
        figures = {"held_by_t": chosen["held_by_t"], "proof_step_nonnegative": None,
                   "ratio_by_t": plot_ratios(by_shift["corrected"]), "ratio_by_t_shift": "corrected",
                   "tighter_held": chosen["tighter_held"], "values_nonnegative": chosen["values_nonnegative"],
                   "shift": fl(c), "paper_shift": fl(entropy_shift(S)), "corrected_shift": fl(nonnegativity_shift(S)),
                   "rho_range_paper_shift": [fl(-2 * np.log(S)), fl(-np.log(S))],
                   "proof_steps": steps, "by_shift": by_shift, "convexity": conv_details,
                   "beliefs": len(B), "policies": [s.name for s in specs]}
        figures["proof_step_nonnegative"] = {"paper": steps["paper"]["non-negative"],
                                             "corrected": steps["corrected"]["non-negative"]}
        witness = None if chosen["held"] else dict(chosen["worst"], why=(
            "V^G <= V* < 0 under this shift, so (1-1/e)^{2t} V* > V* >= V^G" if chosen["worst"]["V*"] < 0
            else "V^G below the bound"))
        notes = [f"the paper's shift log(1/|S|) = {entropy_shift(S):.6g} puts rho in "
                 f"[{-2 * np.log(S):.6g}, {-np.log(S):.6g}]: the proof's step 'Q^G is non-negative' fails "
                 f"(largest Q^G measured: {steps['paper']['max_QG']:.6g})",
                 f"with the corrected shift +log|S| = {nonnegativity_shift(S):.6g} the bound "
                 f"{held_word(by_shift['corrected']['held'])} (ratio_by_t "
                 f"{by_shift['corrected']['ratio_by_t']})",
                 f"verdict for shift={shift!r} ({c:.6g} added to rho)"]
        w = chosen["worst"]
        text = (f"V^G_{w['t']} = {w['VG']:.5g} vs (1-1/e)^{2 * w['t']} V*_{w['t']} = {w['bound_times_V*']:.5g} at "
                f"b{w['belief_index']} (shift {c:.4g}" + (", values negative)" if w["V*"] < 0 else ")"))
        return self.result(model, hyps, chosen["held"], horizon=horizon, seed=seed, figures=figures,
                           witness=witness, notes=notes, conclusion_text=text, beliefs=len(B), belief_set=B)

    tolerance = {"value": 1e-10, "kind": "relative",
                 "applies_to": "V^G_t(b) - (1-1/e)^{2t} V*_t(b) >= -1e-10 max(1, |V*_t(b)|)",
                 "floor": VALUES_FLOOR_TEXT}


def bounded_check(claim, model, B, *, horizon, seed, shift, terminal, assume, budget_seconds, quiet):
    """Theorem 6 on certified intervals of V*_t and V^G_t (:func:`proofs_checks.thm4_greedy_bound.bounded_comparison`).

    The hypotheses are decided as on the tree: multi-step independence and the shift exactly, "V^π_t
    convex for all t, π" by structure or by a constructed switching policy on certified intervals
    (:func:`proofs_checks._bounded.convexity_for_all_policies`). The proof step "Q^G non-negative" is
    reported from ρ's range only (``proof_steps``); the sampled convexity of the proof's value
    functions (``convexity``) is a tree-only figure."""
    from proofs_checks._bounded import BoundedRun, convexity_for_all_policies as bounded_convexity

    run = BoundedRun(model, terminal=terminal, budget_seconds=budget_seconds, quiet=quiet,
                     n_tasks=2 * horizon * 8.0 + 8)
    c = shift_amount(model, shift)
    conv = bounded_convexity(run, model, B, horizon)
    hyps = assumed([decide_multistep_ci(model, B, reading_steps(horizon, terminal)), conv,
                    paper_shift_hypothesis(model, c, shift)], assume)
    vals = bounded_value_table(run, B, horizon)
    ratio = lambda t: (greedy_bellman_ratio(t), 0.0)  # noqa: E731
    chosen = bounded_comparison(model, B, vals, c, terminal, ratio)
    by_shift = {m: bounded_comparison(model, B, vals, shift_amount(model, m), terminal, ratio)
                for m in SHIFTS if m != "none"}
    meta = run.close()
    S = model.n_states
    floors = {m: reward_floor(model.belief_reward, S) + shift_amount(model, m) for m in ("paper", "corrected")}
    steps = {m: {"non-negative": bool(f >= -1e-12), "min_rho_shifted": fl(f)} for m, f in floors.items()}
    held = chosen["held"]
    figures = {"method": "bounded", "held_by_t": chosen["held_by_t"],
               "certified_ratio_lower_by_t": by_shift["corrected"]["ratio_lo"], "ratio_by_t_shift": "corrected",
               "shift": fl(c), "paper_shift": fl(entropy_shift(S)), "corrected_shift": fl(nonnegativity_shift(S)),
               "rho_range_paper_shift": [fl(-2 * np.log(S)), fl(-np.log(S))],
               "proof_steps": steps, "proof_step_nonnegative": {m: steps[m]["non-negative"] for m in steps},
               "by_shift": {m: {"held": v["held"], "held_by_t": v["held_by_t"], "ratio_lower_by_t": v["ratio_lo"]}
                            for m, v in by_shift.items()},
               "width_by_t": {str(t): [None if v is None else fl(float(np.max(v.width))) for v in vals[t]]
                              for t in vals},
               "convexity": "not measured with method=bounds (the sampled chords need the tree)",
               "bounds": meta, "beliefs": len(B)}
    w = chosen["worst"] or {}
    witness = None
    if held is False:
        witness = dict(w, why="V^G <= V* < 0 under this shift, so (1-1/e)^{2t} V* > V* >= V^G" if w["V*"][1] < 0
                       else "V^G below the bound for every value inside the intervals")
    text = (f"certified V^G_t vs (1-1/e)^(2t) V*_t per t: {chosen['held_by_t']} (shift {c:.4g}); "
            f"corrected shift: min V^G/V* >= {by_shift['corrected']['ratio_lo']}")
    notes = [f"V*_t and V^G_t bounded by solvers.value_bounds at {len(B)} beliefs, t = 1..{horizon}; decided only "
             "where the intervals decide it", f"verdict for shift={shift!r} ({c:.6g} added to rho)"] + meta["notes"]
    return claim.result(model, hyps, held, horizon=horizon, seed=seed, figures=figures, witness=witness,
                        notes=notes, conclusion_text=text, beliefs=len(B), belief_set=B)
