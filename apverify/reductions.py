r"""The reductions of Section 5 between ρPOMDP and POMDP-IR, for models and for policies.

* :func:`reduce_rho_to_ir` (REDUCE-POMDP-ρ-IR): one prediction action per α ∈ Γρ,
  R_IR(s, a_p) = α^{a_p}(s); :func:`reduce_policy_rho_to_ir`:
  π_IR(b) = ⟨π_ρ(b), argmax_{a_p} Σ_s b(s) R(s, a_p)⟩ (ties to the lowest index).
* :func:`reduce_ir_to_rho` (REDUCE-POMDP-IR-ρ): Γρ = {R(·, a_p) : a_p ∈ A_p}, so
  ρ(b) = max_{a_p} Σ_s b(s) R(s, a_p); :func:`reduce_policy_ir_to_rho`: π_ρ(b) = π^n_IR(b).

Theorems 1 and 2 (the value of the reduced policy on the reduced model equals the value of the
given one) are checked by ``proofs_checks.thm1_rho_to_ir`` and ``proofs_checks.thm2_ir_to_rho``.
The frameworks themselves are :mod:`apverify.frameworks`.
"""

from __future__ import annotations

import numpy as np

from apverify.policy import FunctionPolicy, as_policy
from apverify.frameworks import POMDPIR, RhoPOMDP
from apverify.rewards import PWLCReward

__all__ = ["reduce_rho_to_ir", "reduce_ir_to_rho", "reduce_policy_rho_to_ir", "reduce_policy_ir_to_rho"]


def reduce_rho_to_ir(rho_pomdp: RhoPOMDP) -> POMDPIR:
    """REDUCE-POMDP-ρ-IR: states, observations, b0, h and dynamics unchanged, A_n = A_ρ, one
    prediction action per α^{a_p} ∈ Γρ with R_IR(s, a_p) = α^{a_p}(s); a hybrid state reward
    becomes R(s, 𝐚_n). Raises ``ValueError`` when ρ is not PWLC."""
    gamma = rho_pomdp.gamma_rho
    return POMDPIR(rho_pomdp.model, gamma.T, rho_pomdp.state_reward, numeric=rho_pomdp.numeric)


def reduce_ir_to_rho(ir: POMDPIR) -> RhoPOMDP:
    """REDUCE-POMDP-IR-ρ: A_ρ = A_n, Γρ = {R(·, a_p) : a_p ∈ A_p}, so
    ρ(b) = max_{a_p} Σ_s b(s) R(s, a_p); R(s, 𝐚_n) stays as the state reward."""
    return RhoPOMDP(ir.model, PWLCReward(ir.prediction_rewards.T), ir.normal_rewards, numeric=ir.numeric)


def reduce_policy_rho_to_ir(policy, ir: POMDPIR):
    """REDUCE-POLICY-ρ-IR: π_IR(b) = ⟨π_ρ(b), argmax_{a_p} Σ_s b(s) R(s, a_p)⟩, ties to the
    lowest index. ``policy`` is anything :func:`apverify.policy.as_policy` accepts; the result
    reads t and the history exactly when ``policy`` does."""
    pol = as_policy(policy)
    return FunctionPolicy(lambda b, t, h: (pol.action(b, t, h), int(ir.best_prediction(np.asarray(b)))),
                          ("belief", "t", "history"), f"reduce-policy-rho-IR({pol.description})",
                          uses_history=pol.uses_history, uses_t=pol.uses_t)


def reduce_policy_ir_to_rho(policy):
    """REDUCE-POLICY-IR-ρ: π_ρ(b) = π^n_IR(b), the normal action of the pair."""
    pol = as_policy(policy)
    return FunctionPolicy(lambda b, t, h: pol.action(b, t, h)[0], ("belief", "t", "history"),
                          f"reduce-policy-IR-rho({pol.description})",
                          uses_history=pol.uses_history, uses_t=pol.uses_t)
