r"""Eq. 16 is not Theorem 5's hypothesis: per-step independence does not give :math:`\mathfrak z^{t:k}`
independent given :math:`s^k` once the target moves.

Section 6.2 introduces conditional independence as "the main condition" with a definition for one
observation set and its state (eq. 16: :math:`\Pr(z_i, z_j \mid s) = \Pr(z_i \mid s)\Pr(z_j \mid s)`),
and Theorems 5-7 then assume that the readings :math:`\mathfrak z^{t:k}` from t steps to go down to
k are conditionally independent given the *later* state :math:`s^k`. Read as "eq. 16 makes the
theorems apply", the claim is:

    *If the sensors are conditionally independent given the state they observe (eq. 16), then*
    :math:`\mathfrak z^{t:k}` *is conditionally independent given* :math:`s^k`.

Hypothesis: eq. 16, decided exactly (:func:`apverify.independence.per_step_ci_exact`). Conclusion:
the multi-step statement for spans of 1..h reading steps at the check's beliefs, decided exactly by
:func:`apverify.independence.decide_multistep_ci` (``None`` where it is undecided). In a static world
(T = I) it holds for every belief and policy; with a moving target two readings of one step are
dependent given the state a step later (on ``ring:cells=3,k=1`` and on ``parity:k=1``), so the
conclusion fails: ``violated`` here means that the sensor models of the paper's experiments
(which move, stay < 1) do not satisfy the hypothesis of Theorems 5-7, although they satisfy eq. 16.

The paper does not state this implication (it states eq. 16 as a definition and assumes the multi-step
statement in the theorems), so this check is a ``diagnostic`` (``source``): its ``violated`` says the
theorems do not apply to the model, never that they are false, and suites count it apart from the
paper's claims.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from apverify.claims import Claim, Hypothesis
from apverify.independence import NAME, decide_multistep_ci, per_step_ci_exact, reading_steps
from proofs_checks._common import belief_set, fl, reject_options

__all__ = ["MultiStepIndependence", "VIOLATED_MEANING", "cross_step_witness"]

#: The reason of a ``violated`` verdict: a diagnostic, not a counterexample to the paper.
VIOLATED_MEANING = ("eq. 16 holds but the multi-step hypothesis of Theorems 5-7 (z^{t:k} conditionally independent "
                    "given s^k) fails, so Theorems 5-7 do not apply to this model; this is not a counterexample "
                    "to them")


def cross_step_witness(model, beliefs, steps: int) -> dict:
    r"""The most dependent pair of readings of **different** steps given :math:`s^k`, the pairs a policy
    selecting one sensor per step (K = 1, the paper's experiments) can collect; the witness of
    :func:`apverify.independence.decide_multistep_ci` may pair two sensors of one step, a set of two
    sensors that K = 1 never selects. A pair (step j < step l) given :math:`s_m` is independent when
    l = m (the later reading observes :math:`s_m` itself, the earlier one only through :math:`s_j`), so a
    cross-step dependence needs m ≥ 3 reading steps: ``None`` below that. The shortest span with a
    dependence is reported; the float winner is confirmed in rational arithmetic (``exact``)."""
    from apverify.independence import frac, pair_dependence, transitions

    names, sensors = list(model.sensor_names), [np.asarray(o, float) for o in model.sensors]
    if steps < 3:
        return {"status": "none", "span": None, "reason": f"{steps} reading step(s): a cross-step pair (j < l) is "
                "independent given s_m when l = m, so a dependence needs a span of at least 3 steps"}
    B = np.asarray(beliefs, float)
    for m in range(3, steps + 1):
        best = None
        for mv, T in transitions(model):
            for bi, b in enumerate(B):
                feats = [(i, j) for j in range(1, m) for i in range(len(sensors))]
                for (i, ja), (k, jb) in combinations(feats, 2):
                    if ja == jb:
                        continue
                    d, arg = pair_dependence(b, np.asarray(T, float), sensors[i], ja, sensors[k], jb, m, False)
                    if arg is not None and abs(d) > 1e-12 and (best is None or abs(d) > abs(best[0])):
                        best = (d, arg, mv, T, bi, i, ja, k, jb)
        if best is None:
            continue
        d, arg, mv, T, bi, i, ja, k, jb = best
        dx, (x, y, s, pj, pa, pb) = pair_dependence(frac(B[bi]), frac(T), frac(model.sensors[i]), ja,
                                                     frac(model.sensors[k]), jb, m, True, only=arg[:2])
        if dx == 0:
            continue
        return {"status": "dependent", "span": m, "belief_index": bi, "belief": [fl(v) for v in B[bi]],
                "readings": [[names[i], int(x), int(ja)], [names[k], int(y), int(jb)]], "movement": mv,
                "given_state": model.states[s], "pr_joint": fl(float(pj)), "pr_product": fl(float(pa * pb)),
                "method": "exact"}
    return {"status": "none", "span": None,
            "reason": f"no pair of readings of different steps is dependent given s^k over spans 3..{steps}"}


class MultiStepIndependence(Claim):
    """Eq. 16 (per-step conditional independence) ⇒ z^{t:k} conditionally independent given s^k."""

    id = "ci-multistep"
    #: apverify's statement about the paper, not one the paper makes (docs/claims.md)
    source = "diagnostic"
    title = "Per-step conditional independence (eq. 16) gives Theorem 5's z^{t:k} independent given s^k"
    statement = ("If the sensors are conditionally independent given the state they observe (eq. 16, the "
                 "'main condition' of Section 6.2), then z^{t:k} is conditionally independent given s^k "
                 "(the hypothesis of Theorems 5, 6 and 7)")
    reference = "Section 6.2, Definition (eq. CondEntSub) and Theorems 5-7 (th:submod, th:core, th:approx-bound)"
    tolerance = {"value": 0, "kind": "exact", "applies_to": "Pr(z,z',s)Pr(s) - Pr(z,s)Pr(z',s) in rational arithmetic"}

    def default_instances(self):
        return ["ring:cells=3,k=1", "parity:k=1", "ring:cells=3,k=2,stay=1.0"]

    def check(self, model, *, horizon=2, seed=0, beliefs=3, terminal=None, **options):
        """Decide eq. 16 and the multi-step statement for 1..``horizon`` reading steps (``horizon − 1``
        with ``terminal="zero"``) at the initial belief and ``beliefs`` reachable ones."""
        reject_options(options)
        ok, why = per_step_ci_exact(model)
        hyps = [Hypothesis("eq. 16: sensors conditionally independent given the state they observe", ok, why,
                           "exact", {"beliefs": "every belief", "t": "each step"})]
        B = belief_set(model, beliefs, horizon, seed)
        steps = reading_steps(horizon, terminal)
        multi = decide_multistep_ci(model, B, steps)
        conclusion = {"holds": True, "fails": False, "undecided": None}[multi.status]
        figures = {"multistep": {"status": multi.status, "method": multi.method, "scope": multi.scope,
                                 "reason": multi.reason}, "reading_steps": steps, "beliefs": len(B)}
        if model.budget == 1 and multi.status == "fails":
            # K = 1 selects one sensor per step: name the dependence such a policy can collect (issue 26)
            figures["cross_step_witness"] = cross_step_witness(model, B, steps)
        witness = {"name": NAME, **multi.scope, "reason": multi.reason} if conclusion is False else None
        notes = []
        if "cross_step_witness" in figures:
            cw = figures["cross_step_witness"]
            notes.append("K = 1: the witness of two sensors of one step lies outside the feasible sets; cross-step "
                         + (f"witness over span {cw['span']}: {cw['readings']} given {cw['given_state']}"
                            if cw["status"] == "dependent" else f"pairs: none ({cw['reason']})"))
        notes += [f"reading steps 1..{steps} ({'V_0 = 0' if terminal == 'zero' else 'V_0 = rho'}: the last rewarded "
                 "posterior)", "exact: joint law of two readings and the later state from b, T and the sensors' "
                 "matrices, in Fraction arithmetic"]
        text = multi.reason.split(";")[0] if conclusion is False else f"{multi.status} ({multi.method})"
        reason = ""
        if conclusion is False and ok:   # the verdict is violated: say what it means, and what it does not
            reason = (f"{VIOLATED_MEANING} ({multi.method}, over {steps} reading step{'s' if steps != 1 else ''}: "
                      f"{text})")
        return self.result(model, hyps, conclusion, horizon=horizon, seed=seed, figures=figures, witness=witness,
                           notes=notes, conclusion_text=text, reason=reason, beliefs=len(B), belief_set=B)
