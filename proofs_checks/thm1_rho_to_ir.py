r"""Theorem 1 (``th:equiv1``): a ρPOMDP and its reduced POMDP-IR have equal value functions.

The paper (Section 5): let M_ρ be a ρPOMDP, π_ρ an arbitrary policy, M_IR =
REDUCE-POMDP-ρ-IR(M_ρ) and π_IR = REDUCE-POLICY-ρ-IR(π_ρ), i.e.
π_IR(b) = ⟨π_ρ(b), argmax_{a_p} Σ_s b(s) R(s, a_p)⟩. Then for all b,

.. math:: V^{IR}_t(b) = V^{\rho}_t(b).

The check measures both sides exactly on the belief tree (:mod:`solvers.tree`), for the
optimal values (max over normal actions; the POMDP-IR maximises jointly over A_n × A_p) and for
random fixed policies (deterministic functions of the history drawn from ``seed``), at t = 1..h,
from the initial belief and optionally sampled beliefs. ``exact=True`` decides equality with
``Fraction`` arithmetic. The reduction is a parameter (``reduction=``) so that a broken one can be
shown to be caught.

Entropy ρ = −H is not PWLC, so the theorem is vacuous for it; with ``tangents="per-state:K"``
the check runs the theorem on the tangent set ρ̃ and also measures the gap between the entropy
ρPOMDP and the tangent POMDP-IR against |V^ρ_t − V^IR_t| ≤ η Σ_{k=0}^{t} γ^k (t + 1 rewards
with ``terminal="rho"``, each off by at most η = sup_b |ρ(b) − ρ̃(b)|).

The helpers at the bottom (roots, policies, comparisons) are shared with the Theorem 2 and
decomposed-maximisation checks.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from apverify import setfun
from apverify.claims import Claim, Hypothesis
from apverify.errors import TreeTooLarge, UsageError
from apverify.policy import random_history_policy
from apverify.frameworks import RhoPOMDP, approximation_error, tangent_set_from_spec
from apverify.reductions import reduce_policy_rho_to_ir, reduce_rho_to_ir
from solvers.tree import optimal_values, policy_values

__all__ = ["Theorem1", "root_beliefs", "random_policies", "values_up_to", "compare", "summarize",
           "attains_max"]


class Theorem1(Claim):
    id = "thm1-rho-to-ir"
    #: a statement the paper makes (docs/claims.md, "Which checks are claims of the paper")
    source = "paper"
    title = "ρPOMDP → POMDP-IR: equal values under the reduction"
    statement = ("Theorem 1 (th:equiv1): for M_IR = reduce-pomdp-rho-IR(M_rho) and "
                 "pi_IR(b) = <pi_rho(b), argmax_{a_p} sum_s b(s) R(s, a_p)>, "
                 "V^IR_t(b) = V^rho_t(b) for all b and t")
    reference = "Section 5, Theorem 1 and its proof in the appendix (eqs. base-case1, ind-step1)"
    requires_sensors = False

    def _pwlc_reward(self, rp, tangents, exact, hyps, notes):
        """(ρPOMDP with a PWLC ρ, the entropy model or None): ρ itself when PWLC, else its tangent set
        ``tangents`` (default per-state:1); appends the ``rho-pwlc`` hypothesis and notes."""
        if rp.is_pwlc:
            if tangents:
                notes.append(f"tangents={tangents!r} ignored: rho is already PWLC")
            m = rp.gamma_rho.shape[0]
            hyps.append(Hypothesis("rho-pwlc", True, f"rho is PWLC with |Gamma_rho| = {m} vectors"))
            return rp, None
        spec = tangents or "per-state:1"
        try:
            gamma = tangent_set_from_spec(spec, rp.n_states, exact=exact)
        except ValueError as exc:
            raise UsageError(f"{self.id}: {exc}") from None
        if tangents:
            hyps.append(Hypothesis("rho-pwlc", True, f"rho = {rp.rho!r} is not PWLC; replaced by the "
                                   f"tangent set {spec}, PWLC with {gamma.n_vectors} vectors"))
        else:
            hyps.append(Hypothesis("rho-pwlc", False, f"rho = {rp.rho!r} is not PWLC (no finite Gamma_rho); "
                                   f"measured against the POMDP-IR of the tangent set {spec} "
                                   "(give -o tangents=per-state:K to check the tangent approximation)"))
        return rp.with_reward(gamma), rp

    def check(self, model, *, horizon: int = 2, seed: int | None = 0, exact: bool = False,
              policies: int = 3, beliefs: int = 0, tol: float = 1e-9, tangents: str | None = None,
              terminal: str = "rho", max_nodes: int = 200_000, reduction=None,
              policy_reduction=None):
        """Measure Theorem 1 on ``model`` at t = 1..``horizon``.

        Parameters
        ----------
        model : POMDP, ActivePerceptionPOMDP or RhoPOMDP
        exact : bool
            Fraction arithmetic; the model must be rational (floats are read as decimals).
        policies : int
            Number of random fixed history policies π_ρ (seeds drawn from ``seed``).
        beliefs : int
            Sampled root beliefs in addition to b0 (rational in exact mode).
        tol : float
            Float mode: |V^IR − V^ρ| ≤ tol counts as equal (1e-9: both sides sum at most h + 1
            rewards over identical beliefs, so rounding stays near 1e-15 × the reward scale).
        tangents : str, optional
            ``"per-state:K"`` to replace a non-PWLC ρ by K tangents per state.
        terminal : {"rho", "zero"}
        reduction : callable, optional
            RhoPOMDP → POMDPIR (default :func:`~apverify.reductions.reduce_rho_to_ir`).
        policy_reduction : callable, optional
            (π_ρ, M_IR) → π_IR (default :func:`~apverify.reductions.reduce_policy_rho_to_ir`).
        """
        rp = model if isinstance(model, RhoPOMDP) else RhoPOMDP(model)
        base = rp.model
        reduction = reduction or reduce_rho_to_ir
        policy_reduction = policy_reduction or reduce_policy_rho_to_ir
        notes, hyps = [], []
        rt, entropy = self._pwlc_reward(rp, tangents, exact, hyps, notes)
        rt = _numeric_view(rt, exact, self.id)
        ir = reduction(rt)
        horizons = list(range(1, int(horizon) + 1))
        roots = root_beliefs(rt, beliefs, seed, exact)
        pols = random_policies(rt.action_list(), policies, seed)
        left, right, reached, decisions = _measure(rt, ir, pols, policy_reduction, horizons, roots, terminal,
                                                   max_nodes, horizon)
        hyps.append(_translation_hypothesis(ir, decisions, tol))
        rows = compare(left, right, roots, ("rho", "ir"))
        figures, worst = summarize(rows, rt.exact, tol)
        figures.update(_structure(rt, ir), policies=[p.description for p in pols], terminal=terminal)
        figures["measured_to_horizon"] = reached  # every kind of value measured for t <= this
        equal = worst is None or worst["equal"]
        ok, witness = equal, worst
        if entropy is not None:
            ok_gap, gap_fig, gap_worst = _entropy_gap(entropy, rt, right, pols, roots, terminal, seed, tol)
            figures["tangent_approximation"] = gap_fig
            notes.append(f"eta: {gap_fig['eta_source']}")
            if tangents:  # the theorem on the tangent set, and the entropy gap within its bound
                ok = False if (equal is False or ok_gap is False) else (None if None in (equal, ok_gap) else True)
                witness = worst if not equal else gap_worst
            else:  # vacuous: the conclusion measured is V^rho(-H) = V^IR(tangents)
                ok, witness = _equal(gap_fig["max_gap"], False, tol), gap_worst
        conclusion = ok if reached >= horizon or ok is False else None
        if reached < horizon:
            notes.append(f"belief tree too large beyond t = {reached} (max_nodes={max_nodes}); "
                         f"measured t = 1..{reached}")
        notes.append(f"{len(rows)} comparisons: optimal values and {len(pols)} random history policies, "
                     f"{len(roots)} root beliefs, t = 1..{reached}, {'exact Fractions' if rt.exact else f'floats, tol {tol:g}'}")
        domain = (f"t = 1..{reached}; {len(roots)} root belief(s) (b0 and {len(roots) - 1} drawn with seed {seed}); "
                  f"the optimal values and {len(pols)} random history policies")
        return self.result(base, hyps, conclusion, horizon=horizon, seed=seed, figures=figures, domain=domain,
                           witness=witness, notes=notes, exact=rt.exact, terminal=terminal, rho=repr(rt.rho),
                           tangents=tangents if entropy is not None else None,
                           prediction_actions=ir.n_predictions, beliefs=len(roots))


def _measure(rt, ir, pols, policy_reduction, horizons, roots, terminal, max_nodes, horizon):
    """V* and V^π of each random history policy on both sides (the ρPOMDP ``rt`` and its POMDP-IR
    ``ir``, π_IR the reduction of π_ρ), the horizon every value reached, and the IR's decision nodes."""
    left, right, reached = {}, {}, horizon
    left["optimal"], r1 = values_up_to(optimal_values, rt, horizons, roots, terminal, max_nodes)
    right["optimal"], r2 = values_up_to(optimal_values, ir, horizons, roots, terminal, max_nodes,
                                        method="naive")
    reached = min(reached, r1, r2)
    decisions = []
    for pi_rho in pols:
        pi_ir = policy_reduction(pi_rho, ir)
        left[pi_rho.description], r1 = values_up_to(policy_values, rt, horizons, roots, terminal,
                                                     max_nodes, policy=pi_rho)
        rec: list = []
        right[pi_rho.description], r2 = values_up_to(policy_values, ir, horizons, roots, terminal,
                                                      max_nodes, policy=pi_ir, record=rec)
        decisions += [(pi_rho, d) for d in rec]
        reached = min(reached, r1, r2)
    return left, right, reached, decisions


def _translation_hypothesis(ir, decisions, tol) -> Hypothesis:
    """π_IR(b) = ⟨π_ρ(b), argmax_{a_p} b·R(·, a_p)⟩ at every decision node the evaluation visited."""
    bad = [(pi, d) for pi, d in decisions
           if d.action[0] != pi(d.belief, d.history) or not attains_max(ir.prediction_reward(d.belief), d.action[1], tol)]
    return Hypothesis("policy-translation", not bad,
                      f"pi_IR(b) = <pi_rho(b), argmax_a_p b.R(., a_p)> at all {len(decisions)} decision nodes"
                      if not bad else f"pi_IR differs from the translation of pi_rho at {len(bad)} of "
                      f"{len(decisions)} decision nodes, e.g. history {bad[0][1].history}")


def _numeric_view(prob, exact, claim_id):
    if not exact:
        return prob.as_float()
    try:
        return prob if prob.exact else prob.as_exact()
    except ValueError as exc:
        raise UsageError(f"{claim_id}: exact=true needs a rational model: {exc}") from None


def _structure(rp, ir) -> dict:
    same = all(np.array_equal(np.asarray(rp.transition(a)), np.asarray(ir.transition(a)))
               and np.array_equal(np.asarray(rp.observation(a)), np.asarray(ir.observation(a)))
               for a in rp.action_list())
    return {"normal_actions": len(ir.action_list()), "prediction_actions": ir.n_predictions,
            "joint_actions": len(ir.action_list()) * ir.n_predictions, "dynamics_preserved": same}


def _entropy_gap(entropy, rt, ir_values, pols, roots, terminal, seed, tol):
    """|V^ρ_t − V^IR_t| for the entropy ρPOMDP against the bound η Σ_k γ^k."""
    ent = entropy.as_float()
    gamma = float(ent.discount)
    eta, source = approximation_error(ent.rho, rt.rho, seed=seed)
    roots_f = np.asarray(roots, dtype=float)
    horizons = sorted(ir_values["optimal"])
    left = {"optimal": optimal_values(ent, horizons, beliefs=roots_f, terminal=terminal)}
    for pi in pols:
        if pi.description in ir_values:
            left[pi.description] = policy_values(ent, pi, sorted(ir_values[pi.description]),
                                                 beliefs=roots_f, terminal=terminal)
    n_terms = (lambda t: t + 1) if terminal == "rho" else (lambda t: t)
    bound = {t: eta * sum(gamma ** k for k in range(n_terms(t))) for t in horizons}
    rows = compare(left, {k: {t: np.asarray(v, float) for t, v in d.items()} for k, d in ir_values.items()},
                   roots_f, ("rho_entropy", "ir_tangent"))
    worst_ratio, worst = 0.0, None
    by_t = {t: 0.0 for t in horizons}
    for r in rows:
        by_t[r["horizon"]] = max(by_t[r["horizon"]], float(r["difference"]))
        b = bound[r["horizon"]]
        ratio = float(r["difference"]) / b if b > 0 else (float("inf") if r["difference"] > tol else 0.0)
        if worst is None or ratio > worst_ratio:
            worst_ratio, worst = ratio, dict(r, bound=bound[r["horizon"]])
    st = {setfun.decide_at_most(by_t[t], bound[t], 1.0, tol=tol) for t in horizons}
    ok = False if "fails" in st else (None if "undecided" in st else True)
    fig = {"tangents": rt.rho.n_vectors, "eta": eta, "eta_source": source, "max_gap": max(by_t.values()),
           "gap_by_horizon": by_t, "bound_by_horizon": bound, "worst_gap_to_bound": worst_ratio,
           "within_bound": ok}
    return ok, fig, worst


# -- shared helpers ------------------------------------------------------------------------------

def root_beliefs(prob, n: int, seed, exact: bool) -> np.ndarray:
    """b0 and ``n`` beliefs sampled with ``seed`` (rational — integer weights 1..9 — in exact mode)."""
    rng = np.random.default_rng(seed)
    b0 = np.asarray(prob.initial_belief)
    rows = [b0]
    for _ in range(int(n)):
        if exact:
            w = rng.integers(1, 10, size=prob.n_states)
            rows.append(np.array([Fraction(int(x), int(w.sum())) for x in w], dtype=object))
        else:
            rows.append(rng.dirichlet(np.ones(prob.n_states)))
    return np.array(rows, dtype=object if exact else float)


def random_policies(actions, n: int, seed) -> list:
    """``n`` random fixed history policies whose seeds are drawn from ``seed``."""
    seeds = np.random.default_rng(seed).integers(0, 2 ** 31 - 1, size=int(n))
    return [random_history_policy(actions, int(s)) for s in seeds]


def values_up_to(fn, prob, horizons, roots, terminal, max_nodes, **kw) -> tuple[dict, int]:
    """``fn(prob, horizons, ...)`` for as many horizons as ``max_nodes`` allows; (values, reached).
    A ρPOMDP view of a plain POMDP has ρ ≡ 0, so its V_0 = ρ is V_0 = 0: ``terminal="rho"`` is passed as
    ``"zero"`` there (the solvers refuse "rho" without a belief reward)."""
    if terminal == "rho" and isinstance(prob, RhoPOMDP) and prob.rho is None:
        terminal = "zero"
    hs = list(horizons)
    args = (prob, kw.pop("policy")) if "policy" in kw else (prob,)
    while hs:
        try:
            return fn(*args, hs, beliefs=roots, terminal=terminal, max_nodes=max_nodes, **kw), hs[-1]
        except TreeTooLarge as exc:
            hs = [t for t in hs if t <= exc.depth]
    return {}, 0


def compare(left: dict, right: dict, roots, names=("left", "right")) -> list[dict]:
    """One row per (value kind, horizon, root) present on both sides."""
    rows = []
    for kind in left:
        for t in sorted(set(left[kind]) & set(right.get(kind, {}))):
            for i, (a, b) in enumerate(zip(left[kind][t], right[kind][t])):
                rows.append({"kind": "optimal" if kind == "optimal" else "policy",
                             "policy": None if kind == "optimal" else kind, "horizon": t,
                             "belief_index": i, "belief": list(roots[i]), names[0]: a, names[1]: b,
                             "difference": abs(a - b)})
    return rows


def summarize(rows: list[dict], exact: bool, tol: float) -> tuple[dict, dict | None]:
    """Figures (largest difference overall, by horizon and by kind) and the worst row."""
    worst = max(rows, key=lambda r: r["difference"], default=None)
    by_t: dict = {}
    by_kind = {"optimal": 0.0, "policy": 0.0}
    for r in rows:
        d = float(r["difference"])
        by_t[r["horizon"]] = max(by_t.get(r["horizon"], 0.0), d)
        by_kind[r["kind"]] = max(by_kind[r["kind"]], d)
    figs = {"max_abs_difference": 0.0 if worst is None else float(worst["difference"]),
            "max_difference_by_horizon": by_t, "optimal_max_difference": by_kind["optimal"],
            "policy_max_difference": by_kind["policy"], "comparisons": len(rows), "exact": exact,
            "tol": None if exact else tol, "horizons_measured": sorted(by_t)}
    if exact and worst is not None:
        figs["max_abs_difference_exact"] = worst["difference"]
    if worst is not None:
        worst = dict(worst, equal=_equal(worst["difference"], exact, tol))
    return figs, worst


def _equal(difference, exact: bool, tol: float):
    """|V^IR − V^ρ| = 0: exactly for Fractions; in floats ``True`` at most ``tol``/100, ``False`` above
    100 ``tol``, ``None`` (undecided) in between (:func:`apverify.setfun.decide_at_most`)."""
    if exact:
        return bool(difference == 0)
    return {"holds": True, "fails": False, "undecided": None}[
        setfun.decide_at_most(float(difference), 0.0, 1.0, tol=tol)]


def attains_max(values, chosen: int, tol: float) -> bool:
    """Whether ``values[chosen]`` is the maximum (exactly for Fractions, within ``tol`` for floats)."""
    values = np.asarray(values)
    top = values.max()
    if values.dtype == object:
        return bool(values[int(chosen)] == top)
    return bool(values[int(chosen)] >= top - tol)
