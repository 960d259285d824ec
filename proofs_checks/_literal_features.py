r"""Theorem 5's hypothesis under the paper's *literal* features: :math:`\mathfrak z^{t:k}` as the
observation features of Section 7 — one per sensor and step, the sensor's reading when the policy
selected it and ∅ otherwise — conditionally independent given :math:`s^k`.

The verdict of ``thm5-submodular`` is decided on the sensor model (:data:`apverify.independence.READING`:
the readings each sensor *would* give, independent given :math:`s^k` whatever is selected), because the
proof applies Lemma 4 to fixed sets of readings. This module measures the other reading as a figure:
for a policy π, the joint law of every pair of features :math:`(f_{i,j}, f_{k,l})` (sensor i at step j,
sensor k at step l, values a reading or ∅) and the state :math:`s_m` at the last reading step m, from
the belief b, with the first set π(b, h) and π's choices after it. Under an adaptive π the selection at
step 2 depends on the readings of step 1, so a feature that is ∅ exactly when an earlier reading had
some value is dependent on that reading given the state (e.g. π\* on a static ring: Pr(z = 1, f = ∅ | s)
= 0.9 against Pr(z = 1 | s) Pr(f = ∅ | s) = 0.81); an open-loop π selects the same sets on every
history, so in a static world its features are independent.

Histories are enumerated exactly (floats): one branch per joint observation of the selected set, the
unnormalised :math:`\Pr(h, s_j)` carried forward, so the numbers are exact up to rounding.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from apverify import maximize, setfun
from apverify.maximize import Exhaustive
from proofs_checks._format import element_names, fl
from solvers.tree import q_table

__all__ = ["literal_feature_dependence", "policy_action", "MAX_HISTORIES"]

EMPTY = -1
#: Histories enumerated at most per policy (the largest joint observation count to the power of the steps);
#: beyond it the figure says so instead of being computed.
MAX_HISTORIES = 4096


def policy_action(model, spec, belief, steps_to_go: int, cache: dict, history: tuple = ()):
    r"""π(b, k) for a :class:`~proofs_checks._policies.PolicySpec`: π\* the feasible set of largest
    Q\*_k(b, ·) (the exhaustive maximizer's tie rule), π^G Algorithm 1 on Q^G_k(b, ·), else the policy's own
    (:func:`apverify.policy.as_policy`, asked ``action(belief, k, history)``; ``history`` is the tuple of
    (sensor set, joint observation index) pairs from the root)."""
    from apverify.policy import as_policy

    b = np.asarray(belief, float)
    pol = as_policy(spec.fn) if spec.kind == "policy" else None
    key = (spec.name, int(steps_to_go), tuple(np.round(b, 12)),
           history if getattr(pol, "uses_history", False) else None)
    if key in cache:
        return cache[key]
    if pol is not None:
        a = pol.action(b, steps_to_go, history)
        if isinstance(a, (int, np.integer)):
            a = model.action_list()[int(a)]
    else:
        row = np.asarray(q_table(model, b[None], steps_to_go, spec.kind).values, float)[0]
        if spec.kind == "greedy":
            a = tuple(maximize.greedy_argmax(setfun.SetFunction(row), model.budget).selected)
        else:
            acts = model.action_list()
            vals = np.array([[row[setfun.set_to_mask(x)] for x in acts]])
            a = acts[int(Exhaustive().ties.first(vals, axis=1)[0])]
    a = tuple(sorted(int(e) for e in a))
    cache[key] = a
    return a


def _histories(model, spec, belief, horizon: int, steps: int, cache):
    """``[(Pr(h, s_m) over S, {(sensor, step): reading or EMPTY}, h)]`` for every history h of ``steps`` readings."""
    N = model.n_sensors
    branches = [(np.asarray(belief, float), {}, ())]
    for j in range(1, steps + 1):
        nxt = []
        for alpha, feats, hist in branches:
            mass = float(alpha.sum())
            a = policy_action(model, spec, alpha / mass, horizon - j + 1, cache, hist)
            pred = alpha @ np.asarray(model.transition(a), float)
            O = np.asarray(model.observation_matrix(a), float)
            labels = model.observation_labels(a)
            for z in range(O.shape[1]):
                u = pred * O[:, z]
                if u.sum() <= 0:
                    continue
                f = dict(feats)
                for i in range(N):
                    f[(i, j)] = EMPTY
                for pos, i in enumerate(a):
                    f[(i, j)] = int(labels[z][pos])
                nxt.append((u, f, hist + ((a, z),)))
        branches = nxt
    return branches


def literal_feature_dependence(model, spec, belief, horizon: int, steps: int) -> dict:
    r"""The largest :math:`|\Pr(f, f' \mid s_m) - \Pr(f \mid s_m)\Pr(f' \mid s_m)|` over pairs of literal
    features of ``steps`` reading steps under ``spec``'s policy from ``belief`` (module docstring), with
    the pair, the values (``"none"`` for ∅), the state and both probabilities."""
    cache: dict = {}
    z_max = max(int(np.asarray(model.observation_matrix(a)).shape[1]) for a in model.action_list())
    if z_max ** steps > MAX_HISTORIES:
        return {"dependence": None, "not_computed": f"up to {z_max}^{steps} histories > {MAX_HISTORIES}"}
    H = _histories(model, spec, belief, horizon, steps, cache)
    names = element_names(model)
    keys = sorted(H[0][1]) if H else []
    ps = np.sum([a for a, _, _ in H], axis=0)
    best = {"dependence": 0.0}
    for fa, fb in combinations(keys, 2):
        joint: dict = {}
        ma: dict = {}
        mb: dict = {}
        for alpha, f, _ in H:
            x, y = f[fa], f[fb]
            joint[(x, y)] = joint.get((x, y), 0.0) + alpha
            ma[x] = ma.get(x, 0.0) + alpha
            mb[y] = mb.get(y, 0.0) + alpha
        for (x, y), pj in joint.items():
            with np.errstate(divide="ignore", invalid="ignore"):
                d = np.where(ps > 0, pj / ps - (ma[x] / ps) * (mb[y] / ps), 0.0)
            s = int(np.argmax(np.abs(d)))
            if abs(d[s]) > best["dependence"] + 1e-15:
                best = {"dependence": fl(abs(d[s])), "features": [
                    {"sensor": names[fa[0]], "step": fa[1], "value": "none" if x == EMPTY else x},
                    {"sensor": names[fb[0]], "step": fb[1], "value": "none" if y == EMPTY else y}],
                    "given_state": model.states[s] if hasattr(model, "states") else s,
                    "pr_joint": fl(pj[s] / ps[s]), "pr_product": fl(ma[x][s] / ps[s] * mb[y][s] / ps[s])}
    best["histories"] = len(H)
    best["first_set"] = [names[e] for e in policy_action(model, spec, belief, horizon, cache)]
    return best
