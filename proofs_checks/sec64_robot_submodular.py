r"""Section 6.4: "the submodularity of such POMDPs still holds under the conditions mentioned in Section 6.2".

    *Assuming that the reward function is still defined as the negative belief entropy, the
    submodularity of such POMDPs still holds under the conditions mentioned in Section 6.2.*

"Such POMDPs" are the mobile-robot active perception POMDPs of Section 6.4, whose action is a set of
at most K sensors plus (at most) one movement — the independent sets of a partition matroid, over which
the paper's greedy runs K + 1 iterations. The conditions of Section 6.2 are Theorem 5's: the readings
:math:`\mathfrak z^{t:k}` conditionally independent given :math:`s^k`
(:func:`apverify.independence.decide_multistep_ci`, per movement held fixed: structural when every
movement's transition matrix is a permutation, e.g. a static person and a deterministic robot) and
ρ = −H. The conclusion, as Theorem 5 states submodularity, is diminishing returns

.. math:: Q_t(b, \mathfrak a_M \cup \{e\}) - Q_t(b, \mathfrak a_M) \ \ge\
          Q_t(b, \mathfrak a_N \cup \{e\}) - Q_t(b, \mathfrak a_N),
          \qquad \mathfrak a_M \subseteq \mathfrak a_N,\ e \notin \mathfrak a_N,

over every quadruple of *independent* sets, the element e a sensor or a movement (Q is undefined on
two movements); a set without a movement uses the model's default movement, as the greedy passes
through such sets. Measured exhaustively for V*, V^G and sampled open-loop and adaptive π at each
belief and t = 1..h. ``matroid-greedy`` (a diagnostic) measures Fisher et al.'s 1/2 instead.

Found: on ``robot:cells=3,k=2,stay=1.0`` at t = 1, where both hypotheses hold exactly, the gain of a
movement depends on whether the robot's own sensor is selected (moving changes what that sensor
sees, and nothing else), so the gain of ``forward`` is larger on {robot} than on ∅ — a
counterexample to the sentence as written.
"""

from __future__ import annotations

import numpy as np

from apverify.claims import Claim, Hypothesis
from apverify.independence import decide_multistep_ci, reading_steps
from apverify.rewards import NegativeEntropy
from proofs_checks._rounding import FLOOR_TEXT, tree_rounding
from proofs_checks._common import (beliefs_and_policies, element_names, fl, lattice_check, q_rows, reject_options,
                                   sensor_lattices)
from proofs_checks.matroid_greedy import matroid_blocks

__all__ = ["RobotSubmodular"]


class RobotSubmodular(Claim):
    """Section 6.4: under Section 6.2's conditions, Q_t of a mobile-robot POMDP is submodular on its action sets."""

    id = "sec64-robot-submodular"
    #: a statement the paper makes (Section 6.4, last sentence before Section 7)
    source = "paper"
    title = "Submodularity still holds for a mobile robot under Section 6.2's conditions (Section 6.4)"
    statement = ("Assuming rho = -H and the conditions of Section 6.2 (z^{t:k} conditionally independent given s^k), "
                 "Q^pi_t(b, a) of a mobile-robot active perception POMDP (a = at most K sensors plus one movement, a "
                 "partition matroid) is submodular: Q(b, a_M + e) - Q(b, a_M) >= Q(b, a_N + e) - Q(b, a_N) for "
                 "independent a_M ⊆ a_N, e ∉ a_N (Section 6.4)")
    reference = "Section 6.4 (General Active Perception POMDPs), last paragraph; Section 6.2, Theorem 5"
    tolerance = {"value": 1e-10, "kind": "relative",
                 "applies_to": "each submodularity inequality over independent sets, scaled by max |Q|",
                 "floor": FLOOR_TEXT}

    def default_instances(self):
        return ["robot:cells=3,k=2,stay=1.0", "robot:cells=3,k=1,stay=1.0", "robot:cells=3,k=2"]

    def check(self, model, *, horizon=2, seed=0, beliefs=3, policies="all", n_open_loop=2, n_adaptive=2,
              tol=None, terminal=None, **options):
        """Submodularity of every Q_t(b, ·) over the partition matroid's independent sets, t = 1..horizon."""
        reject_options(options)
        if not getattr(model, "has_movements", False):
            hyp = Hypothesis("the model has movement actions", "fails",
                             "no movement action: the sentence is about mobile-robot POMDPs (Section 6.4); on sensor "
                             "selection alone it is Theorem 5 (thm5-submodular), not measured again here", "exact",
                             {"model": "the whole model"})
            return self.result(model, [hyp], None, horizon=horizon, seed=seed,
                               notes=["not measured: see thm5-submodular for sensor-selection models"])
        rho = model.belief_reward
        is_h = isinstance(rho, NegativeEntropy)
        B, specs = beliefs_and_policies(model, horizon, seed, beliefs=beliefs, policies=policies,
                                        n_open_loop=n_open_loop, n_adaptive=n_adaptive)
        hyps = [decide_multistep_ci(model, B, reading_steps(horizon, terminal)),
                Hypothesis("rho = -H", is_h, f"belief reward is {rho!r}", "exact", {"beliefs": "every belief"})]
        _, _, indep = matroid_blocks(model)
        names = element_names(model, full=True)
        n_cases, n_bad, n_near, worst, witness = 0, 0, 0, 0.0, None
        fixed_worst, fixed_bad = 0.0, 0   # the same Q with the movement held fixed (sensor lattices only)
        for t in range(1, horizon + 1):
            rounding = tree_rounding(model, t, terminal=terminal)
            for spec in specs:
                rows, _ = q_rows(model, B, t, spec, terminal=terminal)
                for i, row in enumerate(rows):
                    fam = indep & ~np.isnan(row)
                    for _, vals in sensor_lattices(model, row):
                        rf = lattice_check(vals, "submodular", tol=tol, rounding=rounding)
                        fixed_bad += rf.verdict == "violated"
                        fixed_worst = max(fixed_worst, float(rf.figures.get("max_violation", 0.0)))
                    r = lattice_check(row, "submodular", tol=tol, family=fam, rounding=rounding)
                    n_cases += 1
                    n_near += r.verdict == "undecided"
                    if r.verdict != "violated":
                        continue
                    n_bad += 1
                    v = float(r.figures["max_violation"])
                    if witness is None or v > worst:
                        wt = r.witness
                        worst = v
                        witness = {"t": t, "belief_index": i, "belief": [fl(x) for x in B[i]], "q": spec.q_label,
                                   "policy": spec.description, "X": [names[e] for e in wt.X],
                                   "Y": [names[e] for e in wt.Y], "e": names[wt.e], "violation": fl(v),
                                   **{k: fl(x) for k, x in wt.numbers.items()}}
        conclusion = False if n_bad else (None if n_near else True)
        figures = {"max_violation": fl(worst), "n_cases": n_cases, "n_violating_cases": n_bad,
                   "n_undecided_cases": n_near, "independent_sets": int(indep.sum()),
                   "movement_fixed": {"max_violation": fl(fixed_worst), "n_violating_lattices": int(fixed_bad)},
                   "beliefs": len(B), "policies": [s.name for s in specs]}
        text = (f"{witness['q']}_{witness['t']}(b{witness['belief_index']}) not submodular by {worst:.4g}: gain of "
                f"{witness['e']} on {{{', '.join(witness['X'])}}} below its gain on {{{', '.join(witness['Y'])}}}; "
                f"{n_bad}/{n_cases} cases" if witness else
                f"every Q_t(b, ·) submodular on the independent sets ({n_cases} cases)")
        default = model.movement_names[model.default_movement] if getattr(model, "has_movements", False) else "-"
        notes = [f"ground set: {', '.join(names)}; sets without a movement use the default movement {default}",
                 "movement_fixed: the same Q tables with the movement held fixed (Theorem 5's sensor lattice per "
                 "movement), to tell a failure through the movement element from one among the sensors",
                 "inequalities over independent sets only (<= K sensors, <= 1 movement)"]
        return self.result(model, hyps, conclusion, horizon=horizon, seed=seed, figures=figures, witness=witness,
                           notes=notes, conclusion_text=text, beliefs=len(B), belief_set=B,
                           tolerance=dict(self.tolerance, value=1e-10 if tol is None else tol))
