"""The policies the Section 7 experiments compare, built on :mod:`solvers` and :mod:`apverify`.

* **POMDP-IR** (non-myopic): PBVI (:class:`solvers.pbvi.PBVISolver`) with the prediction actions
  of the paper's experiments as Γρ — one per cell, α_i(s) = [feature(s) = i], reward +1 for a
  correct prediction (:func:`prediction_vectors`) — planned for ``horizon`` steps and used at
  every step (receding horizon, :func:`pomdp_ir_policy`: one-step lookahead on V_{h−1}, or the
  α-vector actions of :func:`solvers.baselines.policy_from_result`), or as a non-stationary
  finite-horizon policy (:class:`FiniteHorizonPolicy`).
* **Myopic** POMDP-IR (h = 1): the exact one-step lookahead argmax_𝔞 E_𝐳[ρ̃(b^{𝔞,𝐳})] on
  V_0 = ρ̃ (:func:`myopic_policy`), exhaustive or greedy (Algorithm 1).
* **Coverage** (Spaan 2008, 2009): the POMDP that rewards observing the person
  (:func:`solvers.baselines.coverage_pomdp`) solved by the same PBVI, and acted on by a one-step
  lookahead on its V_{h−1} including the immediate coverage reward (:class:`CoverageLookahead`),
  which also sums over persons for the multi-person models.
* **Rotate**: :class:`solvers.baselines.RotatePolicy`.
"""

from __future__ import annotations

import time

import numpy as np

from apverify.errors import UsageError
from apverify.results import AlphaVectorPolicy
from solvers.baselines import LookaheadPolicy, RotatePolicy, coverage_pomdp, policy_from_result
from solvers.pbvi import PBVISolver

__all__ = ["ACTS", "prediction_vectors", "solve_pomdp_ir", "pomdp_ir_policy", "myopic_policy", "CoverageLookahead",
           "solve_coverage", "FiniteHorizonPolicy", "RotatePolicy", "policy_from_result", "single"]


def single(model):
    """The single-person model of a multi-person model (the model itself otherwise)."""
    return getattr(model, "base", model)


def prediction_vectors(model) -> np.ndarray:
    """Γρ of the paper's experiments: α_i(s) = [feature(s) = i], one prediction per feature value.

    The feature is ``model.feature_of_state`` when the model has one (person cell of the robot
    and budget models), the state otherwise. A model whose belief reward is already PWLC (the
    important-cells model) keeps its own vectors.
    """
    m = single(model)
    rho = getattr(m, "belief_reward", None)
    if getattr(rho, "is_pwlc", False):
        return np.asarray(rho.vectors, float)
    f = np.asarray(getattr(m, "feature_of_state", np.arange(m.n_states)), int)
    return np.eye(int(f.max()) + 1)[:, f]


def solve_pomdp_ir(model, *, horizon: int, n_beliefs: int, seed: int, tangents=None,
                   maximizer: str = "exhaustive", decomposed: bool = True, expansion: str = "reachable"):
    """PBVI on the single-person model with Γρ = ``tangents`` (prediction vectors by default).

    Returns ``(result, seconds)``.
    """
    G = prediction_vectors(model) if tangents is None else tangents
    solver = PBVISolver(horizon=horizon, maximizer=maximizer, n_beliefs=n_beliefs, tangents=G,
                        seed=seed, decomposed=decomposed, expansion=expansion)
    t0 = time.perf_counter()
    res = solver.solve(single(model))
    return res, time.perf_counter() - t0


#: How a PBVI solution acts: one-step lookahead on V_{h−1}, or the action of the best α of V_h.
ACTS = ("lookahead", "vectors")


def pomdp_ir_policy(model, result, act: str = "lookahead", horizon: int | None = None):
    """The non-myopic POMDP-IR policy of a PBVI solution, used at every step (receding horizon).

    ``act="lookahead"``: argmax_𝔞 Σ_𝐳 Pr(𝐳 | b, 𝔞) V_{h−1}(b^{𝔞,𝐳}) — Q_h computed exactly at the
    current belief from PBVI's V_{h−1} (for several persons the factored Σ_i Q). ``"vectors"``:
    the action of the maximising α-vector of V_h (:func:`solvers.baselines.policy_from_result`),
    which at beliefs far from the belief set B may be the action of another belief.
    """
    h = result.horizon if horizon is None else int(horizon)
    if act not in ACTS:
        raise UsageError(f"act: expected one of {', '.join(ACTS)}, found {act!r}")
    if act == "vectors" or h == 0:
        return policy_from_result(model, result, horizon=h)
    pol = LookaheadPolicy(model, value=result.policies[h - 1])
    pol.label = "pomdp-ir"
    return pol


def myopic_policy(model, tangents=None, maximizer: str = "exhaustive") -> LookaheadPolicy:
    """The myopic POMDP-IR policy (h = 1): argmax_𝔞 Σ_𝐳 Pr(𝐳 | b, 𝔞) ρ̃(b^{𝔞,𝐳}), exactly.

    ρ̃(b) = max_{α∈Γρ} b·α with Γρ = ``tangents`` (prediction vectors by default). For a factored
    multi-person belief the persons' scores are summed.
    """
    G = prediction_vectors(model) if tangents is None else np.asarray(tangents, float)
    pol = LookaheadPolicy(model, value=AlphaVectorPolicy(G, [None] * len(G)), maximizer=maximizer)
    pol.label = f"myopic-{maximizer}"
    return pol


class CoverageLookahead(LookaheadPolicy):
    """argmax_𝔞 [b·R_𝔞 + γ Σ_𝐳 Pr(𝐳 | b, 𝔞) V_{h−1}(b^{𝔞,𝐳})] on the solved coverage POMDP.

    ``R`` is the coverage reward R[s, 𝔞] = Σ_s' T(s, s') C[s', 𝔞] (expected detections at the
    next step), V_{h−1} the PBVI value of the coverage POMDP. With h = 1 (V_0 = 0) it is the
    one-step coverage rule of :class:`solvers.baselines.CoveragePolicy`. Scores are summed over
    persons for a factored belief (P, S).
    """

    label = "coverage"

    def __init__(self, model, value: AlphaVectorPolicy, R: np.ndarray, discount: float):
        super().__init__(model, value=value)
        self.R = np.asarray(R, float)
        self.gamma = float(discount)

    def scores(self, X) -> np.ndarray:
        return X @ self.R + self.gamma * super().scores(X)


class _IndexedActions:
    """An α-vector policy over the flat coverage POMDP, answering with ``model``'s actions."""

    label = "coverage"

    def __init__(self, policy: AlphaVectorPolicy, actions: list):
        self.policy, self.actions = policy, actions

    def batch(self, B) -> list:
        return [self.actions[self.policy.actions[i]] for i in self.policy.best(np.asarray(B, float))]

    def __call__(self, b):
        return self.batch(np.asarray(b, float)[None])[0]


def solve_coverage(model, *, horizon: int, n_beliefs: int, seed: int, expansion: str = "reachable",
                   act: str = "lookahead"):
    """The paper's coverage baseline: PBVI on :func:`solvers.baselines.coverage_pomdp` (V_0 = 0).

    Returns ``(policy, seconds)``; the policy acts on ``model`` (single or multi-person) by the
    lookahead of :class:`CoverageLookahead`, or (``act="vectors"``, single person only) by the
    action of the maximising α-vector of V_h.
    """
    m = single(model)
    cp = coverage_pomdp(m)
    t0 = time.perf_counter()
    res = PBVISolver(horizon=horizon, n_beliefs=n_beliefs, seed=seed, terminal="zero",
                     expansion=expansion).solve(cp)
    seconds = time.perf_counter() - t0
    if act == "vectors" and getattr(model, "people", None) is None:
        return _IndexedActions(res.policies[res.horizon], m.action_list()), seconds
    value = res.policies[max(res.horizon - 1, 0)]
    return CoverageLookahead(model, value, cp.R, float(cp.discount)), seconds


class FiniteHorizonPolicy:
    """The non-stationary policy of a finite-horizon solution over an episode of ``steps`` steps.

    Step t (t = 0..steps−1) acts with V_{steps−t} (``result.policies[min(h, steps − t)]``, as
    :func:`pomdp_ir_policy` with ``act``):
    the policy knows how many steps are left, as the budget experiment needs (15 camera uses
    over 50 steps). With h ≥ steps it is the optimal finite-horizon policy at the belief set.
    """

    label = "finite-horizon"

    def __init__(self, model, result, steps: int, act: str = "lookahead"):
        self.model, self.result, self.steps, self.act, self.t = model, result, int(steps), act, 0
        self._policies: dict[int, object] = {}

    def reset(self, rng=None) -> None:
        self.t = 0

    def __call__(self, b):
        h = min(self.result.horizon, max(self.steps - self.t, 1))
        self.t += 1
        if h not in self._policies:
            self._policies[h] = pomdp_ir_policy(self.model, self.result, self.act, horizon=h)
        return self._policies[h](np.asarray(b, float))
