r"""Section 6.4 (general active perception POMDPs): greedy under a partition matroid.

    The greedy algorithm runs K + 1 iterations, each adding a sensor (if fewer than K are selected)
    or a movement action (if none is selected yet); "the action space of a POMDP involving a mobile
    robot can be modeled as a partition matroid and greedy maximization subject to matroid
    constraints (Fisher et al. 1978) can be used to maximize the value function approximately."

The guarantee cited (Fisher, Nemhauser & Wolsey 1978): for non-negative monotone submodular f and a
matroid :math:`\mathcal I`, the greedy basis :math:`\mathfrak a^G` satisfies

.. math:: f(\mathfrak a^G) \ \ge\ \tfrac12 \max_{\mathfrak a \in \mathcal I} f(\mathfrak a).

Here :math:`\mathcal I` = {at most K sensors, at most one movement} over the ground set of sensors
and movements, and f = :math:`Q_t(b,\cdot)` (V*, V^G, open-loop and adaptive π; each belief; t =
1..h) from the tree solver; a set without a movement uses the model's default movement. The
hypotheses are decided on the independent sets only — Q is undefined on sets with two movements,
so the "monotone submodular on the ground set" of Fisher et al. cannot even be posed; this is a
gap of Section 6.4 that the check records. Models without movements reduce to the uniform matroid
(|𝔞| ≤ K). The ``robot`` generator (:mod:`apverify.variants`) gives mobile-robot instances.
"""

from __future__ import annotations

import numpy as np

from apverify import maximize, setfun
from apverify.conventions import within_budget
from apverify.bounds import partition_matroid_ratio
from apverify.claims import Claim
from proofs_checks._rounding import at_most, ratio_error, sign_status, tree_rounding
from proofs_checks._common import (Record, beliefs_and_policies, conclusion_of, element_names, fl, lattice_check,
                                   lattice_status, per_case_verdict, q_rows, reject_options, shift_amount, shift_weight)

__all__ = ["MatroidGreedy", "HYPOTHESES", "matroid_blocks"]

HYPOTHESES = ("non-negative", "monotone on independent sets", "submodular on independent sets")


def matroid_blocks(model) -> tuple[list[int], list[int], np.ndarray]:
    """(blocks, capacities, independent-set mask over 2^n_elements) of the partition matroid."""
    N, M = model.n_sensors, getattr(model, "n_movements", 0)
    blocks = [0] * N + [1] * M
    caps = [model.budget] + ([1] if M else [])
    masks = np.arange(1 << (N + M))
    n_sens = setfun.popcounts(N)[masks & ((1 << N) - 1)]
    n_move = setfun.popcounts(M)[masks >> N] if M else np.zeros_like(masks)
    return blocks, caps, within_budget(n_sens, n_move, model.budget)


class MatroidGreedy(Claim):
    """Section 6.4: greedy under the partition matroid reaches half of the optimum (Fisher et al. 1978)."""

    id = "matroid-greedy"
    #: apverify's statement about the paper, not one the paper makes (docs/claims.md)
    source = "diagnostic"
    title = "Greedy under the partition matroid 'K sensors + one movement' (Section 6.4)"
    statement = ("If Q_t(b, .) is non-negative, monotone and submodular, greedy maximisation under the "
                 "partition matroid (<= K sensors, <= 1 movement; K + 1 iterations) returns a^G with "
                 "Q_t(b, a^G) >= 1/2 max_{a independent} Q_t(b, a) (Section 6.4; Fisher, Nemhauser & Wolsey 1978)")
    reference = "Section 6.4 (General Active Perception POMDPs); Fisher, Nemhauser & Wolsey (1978)"

    def default_instances(self):
        return ["robot:cells=3,k=1", "robot:cells=3,k=2"]

    def check(self, model, *, horizon=2, seed=0, beliefs=3, policies="all", n_open_loop=2, n_adaptive=2,
              shift="corrected", tol=None, terminal=None, assume=(), inject=None, **options):
        """Measure Fisher et al.'s 1/2 on every case of Q_t over the independent sets.

        Parameters
        ----------
        shift : {"corrected", "none", "paper"} or float
            Constant added to ρ (default: the smallest making ρ ≥ 0).
        assume, inject
            As in the other checks (``inject(name, t, policy, Q) -> Q`` on full tables).
        """
        reject_options(options)
        c = shift_amount(model, shift)
        blocks, caps, indep = matroid_blocks(model)
        names = element_names(model, full=True)
        ratio = partition_matroid_ratio()
        greedy = maximize.PartitionMatroidGreedy(blocks, caps)
        B, specs = beliefs_and_policies(model, horizon, seed, beliefs=beliefs, policies=policies,
                                        n_open_loop=n_open_loop, n_adaptive=n_adaptive)
        records, ratios = [], []
        for t in range(1, horizon + 1):
            rounding = tree_rounding(model, t, terminal=terminal)
            for spec in specs:
                rows, _ = q_rows(model, B, t, spec, terminal=terminal, inject=inject)
                for i, row in enumerate(rows):
                    vals = row + c * shift_weight(model, t, terminal)
                    fam = indep & ~np.isnan(vals)
                    scale = float(np.nanmax(np.abs(vals[fam])))
                    mono = lattice_check(vals, "monotone", tol=tol, family=fam, rounding=rounding)
                    sub = lattice_check(vals, "submodular", tol=tol, family=fam, rounding=rounding)
                    f = setfun.SetFunction(np.where(fam, vals, 0.0))
                    g = greedy.maximize(f)
                    best = int(np.flatnonzero(fam)[int(np.argmax(vals[fam]))])
                    gval, oval = float(g.value), float(vals[best])
                    margin = gval - ratio * oval
                    if oval > 0:
                        ratios.append(gval / oval)
                    w = {"t": t, "belief_index": i, "belief": [fl(x) for x in B[i]], "q": spec.q_label,
                         "policy": spec.description,
                         "greedy_set": [names[e] for e in g.selected], "greedy_order": [names[e] for e in g.order],
                         "greedy_value": fl(gval), "optimal_set": [names[e] for e in setfun.mask_to_set(best)],
                         "optimal_value": fl(oval), "bound": fl(ratio * oval), "shift": fl(c),
                         "monotone": mono.verdict, "submodular": sub.verdict}
                    if mono.witness is not None:
                        w["monotone_witness"] = {"X": [names[e] for e in mono.witness.X], "e": names[mono.witness.e],
                                                 **{k: fl(v) for k, v in mono.witness.numbers.items()}}
                    # floors from the derived rounding (proofs_checks._rounding): Q's sign, r Q(a*) - Q(a^G), r = 1/2 exact
                    s_t = c * shift_weight(model, t, terminal)
                    hyp = {HYPOTHESES[0]: sign_status(rounding, t, float(np.nanmin(vals[fam])), s_t, scale, tol=tol),
                           HYPOTHESES[1]: lattice_status(mono), HYPOTHESES[2]: lattice_status(sub)}
                    err = ratio_error(rounding, t, oval, gval, s_t, ratio, 0.0)
                    ok = conclusion_of(at_most(ratio * oval, gval, scale, err, tol=tol))
                    records.append(Record(hyp, ok, margin, w, spec.family))
        hyps, conclusion, witness, figs = per_case_verdict(records, HYPOTHESES, assume=assume)
        figures = {"worst_ratio_all_cases": fl(min(ratios)) if ratios else None, "bound": ratio,
                   "worst_ratio_judged": fl(min((r.witness["greedy_value"] / r.witness["optimal_value"]
                                                 for r in records if r.witness["optimal_value"] > 0
                                                 and all(r.hypotheses[k] == "holds" or k in assume
                                                         for k in HYPOTHESES)),
                                                default=None)),
                   "matroid": {"blocks": {"sensors": model.budget, **({"movements": 1} if len(caps) > 1 else {})},
                               "independent_sets": int(indep.sum())},
                   "shift": fl(c), **figs, "beliefs": len(B), "policies": [s.name for s in specs]}
        notes = [f"ground set: {', '.join(names)}; sets without a movement use the default movement "
                 f"{model.movement_names[model.default_movement] if getattr(model, 'has_movements', False) else '-'}",
                 "hypotheses decided on the independent sets (Q is undefined on sets with two movements)"]
        return self.result(model, hyps, conclusion, horizon=horizon, seed=seed, figures=figures,
                           witness=witness, notes=notes, beliefs=len(B), belief_set=B)
