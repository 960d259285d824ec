r"""Convexity and the "for all π" hypotheses of the claim checks: Jensen chords, midpoint convexity,
ρ convex, convexity of V^π for every policy, the switching-policy monotonicity, Lemma 4's structure."""


from __future__ import annotations

import numpy as np

from apverify.beliefs import as_rng, update
from apverify.claims import Hypothesis
from apverify.rewards import NegativeEntropy, PWLCReward
from proofs_checks._cases import policy_values
from proofs_checks._format import element_names, fl
from apverify.setfun import UNIT_ROUNDOFF, gamma_n
from proofs_checks._rounding import (at_most, difference_error, mixture_rounding, tree_rounding, value_error,
                                     worst_status)
from solvers.tree import q_table


# --------------------------------------------------------------------------- convexity

def jensen_chord(model, belief, X, e: int, value_fn, movement: int | None = None, tol: float = 1e-9,
                 rounding=None) -> dict:
    r"""The chord the proof of Lemma ``lem:mono`` uses: for each reading :math:`\mathbf z_X` of the
    sensors X, the posterior :math:`b^{X,\mathbf z_X}` is the average of the posteriors
    :math:`b^{X+e,(\mathbf z_X, z_e)}` weighted by :math:`\Pr(z_e \mid \mathbf z_X)`; convexity of
    V requires :math:`V(b^{X,\mathbf z_X}) \le \sum_{z_e} \Pr(z_e|\mathbf z_X)\, V(b^{X+e,\cdot})`.

    ``value_fn(B)`` evaluates V at beliefs ``B``. Returns ``holds`` and the largest gap (a positive
    gap refutes convexity of V exactly where a failure of monotonicity of Q at (b, X, X+e) needs it).
    ``rounding`` (:class:`~proofs_checks._rounding.TreeRounding` of V at the posteriors, e.g.
    :func:`~proofs_checks._rounding.mixture_rounding`: one update more than V's decisions): each gap's
    floor is at least its proven rounding — V's errors at the mixture and at the points, the weights'
    (:math:`\Pr(z_e|\mathbf z_X)`, a quotient of two sums: :math:`\gamma_{2|S|+N+Z+3}` relative, within one
    decision's count) and the dot product's (:math:`\gamma_m`, m points) relative errors times
    :math:`\sum w|V|`, and the subtraction; without it setfun's default.
    """
    extra = () if movement is None else (model.n_sensors + movement,)
    aX, aN = tuple(sorted(X)) + extra, tuple(sorted(set(X) | {e})) + extra
    b = np.asarray(belief, float)[None]
    post_X, pX = update(b, np.asarray(model.transition(aX), float), np.asarray(model.observation_matrix(aX), float))
    post_N, pN = update(b, np.asarray(model.transition(aN), float), np.asarray(model.observation_matrix(aN), float))
    sensors_N = [i for i in aN if i < model.n_sensors]
    pos = sensors_N.index(e)
    labels_X = {lab: j for j, lab in enumerate(model.observation_labels(aX))}
    groups: dict = {}
    for j, lab in enumerate(model.observation_labels(aN)):
        groups.setdefault(labels_X[lab[:pos] + lab[pos + 1:]], []).append(j)
    pts, mix, wts, owner = [], [], [], []
    for jx, members in groups.items():
        if pX[0, jx] <= 0:
            continue
        w = pN[0, members] / pX[0, jx]
        keep = w > 0
        pts.append(post_N[0, members][keep])
        wts.append(w[keep])
        mix.append(post_X[0, jx])
        owner.append(len(pts) - 1)
    if not pts:
        return {"holds": True, "status": "holds", "max_gap": 0.0}
    allp = np.vstack(pts + [np.array(mix)])
    V = np.asarray(value_fn(allp), float)
    off, gaps, errs = 0, [], []
    n_dec = 2 * model.n_states + model.n_sensors + 3 + int(np.asarray(model.observation_matrix(aN)).shape[1])
    for k, P in enumerate(pts):
        vm, vp = V[len(allp) - len(mix) + k], V[off:off + len(P)]
        chord = float(wts[k] @ vp)
        gaps.append(float(vm - chord))
        if rounding is not None:
            e_p = value_error(rounding, vp)
            e_chord = float(wts[k] @ e_p) + gamma_n(n_dec + len(P)) * float(wts[k] @ np.abs(vp))
            errs.append(float(difference_error(value_error(rounding, vm), e_chord, vm, chord)))
        off += len(P)
    status, k = worst_status(gaps, float(np.max(np.abs(V))), errs if rounding is not None else None, tol=tol)
    return {"holds": status != "fails", "status": status, "max_gap": fl(gaps[k]), "points": int(len(pts[k])),
            "mixture": [fl(x) for x in mix[k]], "weights": [fl(x) for x in wts[k]],
            "V(mixture)": fl(V[len(allp) - len(mix) + k]), "chord": fl(V[len(allp) - len(mix) + k] - gaps[k])}


def midpoint_convexity(value_fn, pool, n_pairs: int, seed=0, tol: float = 1e-9, rounding=None) -> dict:
    r"""Sampled test of convexity: :math:`V(\lambda b_1 + (1-\lambda) b_2) \le \lambda V(b_1) +
    (1-\lambda) V(b_2)` on ``n_pairs`` random pairs of ``pool`` ∪ Dirichlet(1) beliefs.

    A failure refutes convexity; success only fails to refute it. Returns ``holds`` (not refuted),
    ``status`` (``fails`` when the largest gap exceeds the band above ``tol`` of
    :func:`apverify.setfun.decide_at_most`, ``undecided`` within it, ``holds`` below it — a sample
    never proves convexity, callers record at most ``undecided``), the largest gap (positive =
    non-convex) and the worst pair. ``rounding`` (:class:`~proofs_checks._rounding.TreeRounding` of V at
    a float mixture of beliefs, :func:`~proofs_checks._rounding.mixture_rounding`): each pair's floor is
    at least its proven rounding — V's errors at the three beliefs, λ's and 1 − λ's products, the sum and
    the subtraction; without it setfun's default.
    """
    rng = as_rng(seed)
    pool = np.asarray(pool, float)
    S = pool.shape[1]
    P = np.vstack([pool, rng.dirichlet(np.ones(S), size=max(n_pairs, 1))])
    i = rng.integers(len(P), size=n_pairs)
    j = (i + 1 + rng.integers(len(P) - 1, size=n_pairs)) % len(P)  # j != i
    lam = rng.uniform(0.1, 0.9, size=n_pairs)
    B1, B2 = P[i], P[j]
    M = lam[:, None] * B1 + (1 - lam[:, None]) * B2
    V = np.asarray(value_fn(np.vstack([B1, B2, M])), float)
    v1, v2, vm = V[:n_pairs], V[n_pairs:2 * n_pairs], V[2 * n_pairs:]
    chord = lam * v1 + (1 - lam) * v2
    gap = vm - chord
    errs = None
    if rounding is not None:
        e_chord = (lam * value_error(rounding, v1) + (1 - lam) * value_error(rounding, v2)
                   + 2 * UNIT_ROUNDOFF * (np.abs(lam * v1) + np.abs((1 - lam) * v2)) + UNIT_ROUNDOFF * np.abs(chord))
        errs = difference_error(value_error(rounding, vm), e_chord, vm, chord)
    status, k = worst_status(gap, float(np.max(np.abs(V))), errs, tol=tol)
    return {"holds": status != "fails", "status": status, "max_gap": fl(gap[k]), "pairs": int(n_pairs),
            "worst": {"b1": [fl(x) for x in B1[k]], "b2": [fl(x) for x in B2[k]], "lambda": fl(lam[k]),
                      "V(b1)": fl(v1[k]), "V(b2)": fl(v2[k]), "V(mix)": fl(vm[k]),
                      "chord": fl(lam[k] * v1[k] + (1 - lam[k]) * v2[k])}}


# --------------------------------------------------------------------------- "for all pi" hypotheses

def rho_convex(model) -> tuple[str, str]:
    """``(status, reason)`` of "ρ convex on the simplex": exact for −H (plus a constant) and PWLC ρ."""
    rho = model.belief_reward
    if isinstance(rho, NegativeEntropy):
        return "holds", "rho = -H (+ constant) is convex"
    if isinstance(rho, PWLCReward):
        return "holds", "rho is PWLC (a max of linear functions), hence convex"
    return "undecided", f"convexity of {type(rho).__name__} is not decided here"


def convexity_for_all_policies(model, beliefs, horizon: int, *, terminal=None, tol: float = 1e-9) -> Hypothesis:
    r"""Decide "V^π_t convex over the belief space for all t, π" (Theorems 6 and 7) as stated.

    * One feasible sensor set: every policy is the one open-loop policy, and
      :math:`V_t(b) = \rho(b) + \gamma\sum_z \Pr(z|b) V_{t-1}(b^z)` is convex when :math:`V_{t-1}` is:
      each term is the perspective :math:`x \mapsto \mathbf 1^\top x\, V_{t-1}(x / \mathbf 1^\top x)` of a
      convex function at the unnormalised posterior :math:`x = (bT)\odot O_z`, linear in b. By
      induction from a convex ρ: **holds, exact** (structural), every belief and t.
    * Otherwise a policy is constructed whose value is not convex: at t steps to go it takes the
      best sensor set at the midpoint :math:`b_m` of two beliefs and the worst at both ends (then
      acts optimally), so :math:`V^\pi_t(b_m) = \max_a Q^*_t(b_m, a)` against the chord
      :math:`\tfrac12[\min_a Q^*_t(b_1, a) + \min_a Q^*_t(b_2, a)]`; for nearby beliefs the gap tends to
      :math:`\max_a Q^*_t - \min_a Q^*_t > 0`. The three values come from the exhaustive tree: **fails,
      exact** when the gap exceeds the band above ``tol`` (relative to the largest |Q|,
      :func:`apverify.setfun.decide_at_most`, never finer than the gap's proven rounding: Q_t at beliefs that are
      float mixtures, :func:`~proofs_checks._rounding.mixture_rounding`, and the chord's one addition); a gap within the band is **undecided**. A policy is any map from beliefs to feasible
      sensor sets, as in the paper's "for all π"; the value functions its proofs use (V*, V^G) are
      reported separately.
    * If every feasible set ties at every belief tried: **undecided**.
    """
    status, why = rho_convex(model)
    steps = range(1, horizon + 1)
    if status != "holds":
        return Hypothesis("V^pi_t convex for all t, pi", "undecided", why, "exact", {"policies": "every policy"})
    acts = model.action_list()
    if len(acts) == 1:
        return Hypothesis("V^pi_t convex for all t, pi", "holds",
                          f"one feasible sensor set, so every policy is the same open-loop policy; its V_t is convex "
                          f"by induction ({why}; each E_z V_(t-1)(b^z) is a perspective of a convex function at a "
                          "linear image of b)", "exact",
                          {"policies": "every policy", "beliefs": "every belief", "t": f"0..{horizon}"})
    B = np.asarray(beliefs, float)
    S = B.shape[1]
    u = np.full(S, 1.0 / S)
    best, near = None, -np.inf
    for t in steps:
        rq = mixture_rounding(model, t, terminal=terminal)   # c and b_m: 5 roundings per component <= 2|S|+N+Z+3
        for i, b in enumerate(B):
            for eps in (0.5, 0.1, 0.01):
                for target in (u, *np.eye(S)):
                    c = (1 - eps) * b + eps * target
                    if np.allclose(c, b):
                        continue
                    pts = np.vstack([b, c, (b + c) / 2])
                    tab = q_table(model, pts, t, "optimal", terminal=terminal)
                    vals = np.asarray(tab.values, float)
                    feas = np.asarray(tab.feasible, bool)
                    vals = np.where(feas, vals, np.nan)
                    hi = float(np.nanmax(vals[2]))
                    chord = 0.5 * (float(np.nanmin(vals[0])) + float(np.nanmin(vals[1])))
                    gap = hi - chord
                    # its floor: Q_t at float mixtures (mixture_rounding), the chord's sum; 0.5 is exact
                    e_q = rq.error + UNIT_ROUNDOFF * abs(hi) if rq is not None else None
                    err = None if rq is None else float(difference_error(
                        e_q, rq.error + UNIT_ROUNDOFF * 0.5 * (abs(float(np.nanmin(vals[0]))) + abs(float(np.nanmin(vals[1]))))
                        + UNIT_ROUNDOFF * abs(chord), hi, chord))
                    st = at_most(gap, 0.0, float(np.nanmax(np.abs(vals))), err, tol=tol)
                    if st == "undecided":
                        near = max(near, gap)
                    if st == "fails" and (best is None or gap > best[0]):
                        best = (gap, t, i, eps, pts, "the uniform belief" if target is u else
                                f"the vertex {model.states[int(np.argmax(target))]}")
                if best is not None:
                    break
            if best is not None:
                break
        if best is not None:
            break
    if best is not None:
        gap, t, i, eps, pts, d = best
        return Hypothesis(
            "V^pi_t convex for all t, pi", "fails",
            f"a policy that takes the best sensor set at b_m = (b{i} + c)/2 and the worst at b{i} and at c = "
            f"{1 - eps:g} b{i} + {eps:g} d, d {d} (then optimal) has V^pi_{t}(b_m) {gap:.4g} above its chord (values by the "
            "exhaustive tree)", "exact",
            {"policies": "a constructed belief policy", "beliefs": f"b{i} and c = {[fl(x, 6) for x in pts[1]]}",
             "t": str(t)})
    if near > -np.inf:
        return Hypothesis("V^pi_t convex for all t, pi", "undecided",
                          f"the switching policy's largest gap above its chord, {near:.3g}, lies within the band around "
                          f"the tolerance {tol:g} (apverify.setfun): rounding cannot be told from non-convexity",
                          "exact", {"policies": "every policy"})
    return Hypothesis("V^pi_t convex for all t, pi", "undecided",
                      "every feasible sensor set ties at every belief tried, so no switching policy shows non-convexity; "
                      "'for all pi' cannot be enumerated", "exact", {"policies": "every policy"})


def switching_policy_monotonicity(model, beliefs, horizon: int, *, terminal=None, tol: float = 1e-9):
    r"""Refute "Q^π_t(b, ·) monotone for all π" (Theorem 4's hypothesis) with a constructed policy, or ``None``.

    For t ≥ 2, a belief b and feasible sets X ⊂ X + e, the policy π takes, with t − 1 steps to go, the best
    sensor set at every posterior :math:`b^{X,\mathbf z}` and the worst at every posterior
    :math:`b^{X+e,\mathbf z'}` (then acts optimally); it is a map from beliefs to feasible sets — the paper's
    "for all π" — when the two sets of posteriors are disjoint. Then

    .. math:: Q^\pi_t(b, X) - Q^\pi_t(b, X + e) = \gamma\Big[\sum_{\mathbf z} \Pr(\mathbf z|b, X)
              \max_{\mathfrak a} Q^*_{t-1}(b^{X,\mathbf z}, \mathfrak a) - \sum_{\mathbf z'}
              \Pr(\mathbf z'|b, X+e) \min_{\mathfrak a} Q^*_{t-1}(b^{X+e,\mathbf z'}, \mathfrak a)\Big],

    and a positive difference (beyond the band of :func:`apverify.setfun.decide_at_most`) is a failure of
    monotonicity: **fails, exact** (values from the exhaustive tree; the floor is at least the proven rounding
    of the two terms, each the tree's backup of t decisions from b without ρ, so within
    :func:`~proofs_checks._rounding.tree_rounding`'s :math:`E_t`). ``None`` when no pair refutes it
    (t = 1, where Q^π_1 does not depend on π, is never refuted this way), or for a mobile-robot model.
    """
    if getattr(model, "has_movements", False) or horizon < 2:
        return None
    acts = model.action_list()
    N = model.n_sensors
    B = np.asarray(beliefs, float)
    g = float(model.discount)
    best = None
    for t in range(2, horizon + 1):
        r_t = tree_rounding(model, t, terminal=terminal)
        for i, b in enumerate(B):
            post = {}
            for a in acts:
                P, pr = update(b[None], np.asarray(model.transition(a), float), np.asarray(model.observation(a), float))
                keep = pr[0] > 0
                post[a] = (P[0][keep], pr[0][keep])
            pts = np.vstack([post[a][0] for a in acts])
            tab = q_table(model, pts, t - 1, "optimal", terminal=terminal)
            vals = np.where(np.asarray(tab.feasible, bool), np.asarray(tab.values, float), np.nan)
            hi, lo = np.nanmax(vals, axis=1), np.nanmin(vals, axis=1)
            off, rows = 0, {}
            for a in acts:
                n = len(post[a][1])
                rows[a] = (off, off + n)
                off += n
            for X in acts:
                for e in range(N):
                    if e in X:
                        continue
                    Y = tuple(sorted(X + (e,)))
                    if Y not in rows:
                        continue
                    PX, PY = post[X][0], post[Y][0]
                    if np.any(np.all(np.abs(PX[:, None, :] - PY[None, :, :]) <= 1e-12, axis=2)):
                        continue  # a shared posterior: no policy can take both the best and the worst there
                    (x0, x1), (y0, y1) = rows[X], rows[Y]
                    gx, gy = g * float(post[X][1] @ hi[x0:x1]), g * float(post[Y][1] @ lo[y0:y1])
                    gap = gx - gy
                    scale = float(np.nanmax(np.abs(vals)))
                    # each term is the tree's backup of t decisions from b without rho: E_t bounds its error
                    err = None if r_t is None else float(difference_error(r_t.error, r_t.error, gx, gy))
                    if at_most(gap, 0.0, scale, err, tol=tol) == "fails" and (best is None or gap > best[0]):
                        best = (gap, t, i, X, e)
        if best is not None:
            break
    if best is None:
        return None
    gap, t, i, X, e = best
    names = element_names(model)
    Xn = "{" + ", ".join(names[k] for k in X) + "}"
    return Hypothesis(
        "monotone", "fails",
        f"a policy that, with {t - 1} steps to go, takes the best sensor set at every posterior of {Xn} and the worst at "
        f"every posterior of {Xn} + {names[e]} (then acts optimally) has Q^pi_{t}(b{i}, {Xn}) {gap:.4g} above "
        f"Q^pi_{t}(b{i}, {Xn} + {names[e]}) (values by the exhaustive tree): 'monotone for all pi' is false", "exact",
        {"policies": "a constructed belief policy", "beliefs": f"b{i}", "t": str(t),
         "belief": [fl(x) for x in B[i]], "X": [names[k] for k in X], "e": names[e], "gap": fl(gap)})


def lemma4_structure(model, horizon: int, terminal=None) -> list:
    r""""Q^π_t monotone" and "Q^π_t submodular" for all π, decided by structure where a lemma proves them: at
    horizon 1 with sensors conditionally independent given the state (eq. 16, exact) and ρ = −H (+ a constant),
    :math:`Q^\pi_1(b, \mathfrak a) = \rho(b) + \gamma(c - H(s' \mid \mathbf z_{\mathfrak a}))` for every π;
    it is submodular in 𝔞 by Lemma 4 (supermodularity of :math:`H(s' \mid \mathbf z_{\mathfrak a})`) and
    monotone because conditioning never increases entropy — **holds, exact**, every π, every belief. With
    V_0 = 0, :math:`Q_1 = \rho(b)` does not depend on 𝔞 (modular). ``[]`` otherwise (a movement, correlated
    sensors, another ρ, or horizon ≥ 2, where no lemma decides them)."""
    from apverify.independence import per_step_ci_exact

    if horizon != 1 or getattr(model, "has_movements", False) or not isinstance(model.belief_reward, NegativeEntropy):
        return []
    ci, why = per_step_ci_exact(model)
    if not ci:
        return []
    scope = {"policies": "every policy", "beliefs": "every belief", "t": "1"}
    if terminal == "zero":
        reason = "V_0 = 0: Q_1(b, a) = rho(b) for every set a and policy (modular)"
        return [Hypothesis(n, "holds", reason, "exact", scope) for n in ("monotone", "submodular")]
    base = f"Q^pi_1(b, a) = rho(b) + gamma (c - H(s'|z_a)) for every pi ({why}; rho = -H + const)"
    return [Hypothesis("monotone", "holds", base + ": conditioning never increases entropy", "exact", scope),
            Hypothesis("submodular", "holds", base + ": H(s'|z_a) is supermodular (Lemma 4)", "exact", scope)]


def decide_by_structure(hypotheses: list, structural: list) -> list:
    """``hypotheses`` with each one that is not decided (``undecided``) replaced by the structural decision of
    the same name (:func:`lemma4_structure`); a measured failure is kept (it would contradict the lemma)."""
    by_name = {h.name: h for h in structural}
    return [by_name[h.name] if (h.name in by_name and h.status == "undecided") else h for h in hypotheses]


def refute_by_construction(hypotheses: list, constructed) -> list:
    """``hypotheses`` with the one named like ``constructed`` replaced by it when ``constructed`` fails and the
    measured one does not already fail (a constructed policy refutes a "for all π" the sample left open)."""
    if constructed is None or not constructed.fails:
        return list(hypotheses)
    return [constructed if (h.name == constructed.name and not h.fails) else h for h in hypotheses]


def proof_class_convexity(model, beliefs, horizon: int, specs, *, n_pairs: int, seed, terminal=None) -> dict:
    """Per value function of ``specs`` and t: convexity of V_t decided where it can be — V* and open-loop
    V^π exactly (structure, when ρ is convex), others by sampled chords (which can only refute)."""
    status, why = rho_convex(model)
    out = {}
    for spec in specs:
        for t in range(0, horizon + 1):
            key = f"{spec.v_label}_{t}"
            if status == "holds" and (t == 0 or spec.family in ("optimal", "open-loop")):
                out[key] = {"status": "holds", "method": "exact",
                            "reason": "rho" if t == 0 else ("a max of convex functions" if spec.family == "optimal"
                                                            else "perspective argument (open-loop)")}
                continue
            r = midpoint_convexity(lambda X, t=t, spec=spec: policy_values(model, X, t, spec, terminal=terminal),
                                   beliefs, n_pairs, seed=(seed or 0) + 7919 * t,
                                   rounding=mixture_rounding(model, t, terminal=terminal))
            out[key] = {"status": "fails" if r["status"] == "fails" else "undecided", "method": "sampled",
                        "max_gap": r["max_gap"], "pairs": r["pairs"]}
    return out
