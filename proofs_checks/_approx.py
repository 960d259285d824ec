r"""Tangent (PWLC) approximations of ρ for the Section 6.3 checks (Lemma 8, Lemma 9, Theorem 7).

:func:`approximate` replaces the model's convex ρ by :math:`\tilde\rho(b) = \max_c b\cdot\alpha_c`,
the tangents of ρ at the points of a strategy of :mod:`apverify.tangents` (``"per-state:2"``: the
paper's "2 tangents per state"), and certifies the reward error
:math:`\eta_\rho = \sup_b |\rho(b) - \tilde\rho(b)|` with :mod:`apverify.tangent_error`.

The lemmas need :math:`\|V^\pi_{t-1} - \tilde V^\pi_{t-1}\|_\infty \le \eta`, a bound on the *value*
error. :func:`eta_for` turns the reward error into the η of a mode:

``"reward"``
    :math:`\eta = \eta_\rho` — what "η from the tangents" gives; it bounds the reward error only.
``"horizon"``
    :math:`\eta = \eta_\rho \sum_{k=0}^{t-1}\gamma^k` — a proven bound on the value error of
    :math:`V_{t-1}` (t rewards with :math:`V_0 = \rho`) for a fixed policy and for V* (the max is
    non-expansive); **not** for V^G, whose greedy choices can change with the reward.
``"paper"``
    :math:`\eta = \eta_\rho / (1-\gamma)`, the paper's :math:`C\delta^\alpha/(1-\gamma)` (eq. nipseq).
"""

from __future__ import annotations

import copy

from apverify.errors import UsageError
from apverify.tangent_error import approximation_error
from apverify.tangents import STRATEGIES, strategy_points, tangent_set

__all__ = ["approximate", "with_reward", "eta_for", "ETA_MODES", "parse_tangents"]

ETA_MODES = ("reward", "horizon", "paper")


def with_reward(model, reward, suffix: str = ""):
    """A shallow copy of ``model`` whose belief reward is ``reward`` (dynamics shared)."""
    out = copy.copy(model)
    out.belief_reward = reward
    if getattr(model, "name", None):
        out.name = f"{model.name}{suffix}"
    return out


def parse_tangents(spec: str) -> tuple[str, int]:
    """``"per-state:2"`` → ("per-state", 2); ``"corners-centre"`` → ("corners-centre", 0)."""
    name, _, count = str(spec).partition(":")
    if name not in STRATEGIES:
        raise UsageError(f"option tangents: unknown strategy {name!r}; known: {', '.join(STRATEGIES)}")
    try:
        return name, int(count) if count else 2
    except ValueError:
        raise UsageError(f"option tangents: expected STRATEGY:COUNT such as per-state:2, found {spec!r}") from None


def approximate(model, tangents: str = "per-state:2", seed=0, clip: float = 1e-6):
    """(approximated model, Γρ as a PWLCReward, certified η_ρ as an EtaResult)."""
    rho = model.belief_reward
    name, count = parse_tangents(tangents)
    opts = {"model": model} if name == "reachable" else {}
    points = strategy_points(name, model.n_states, count, rho=rho, seed=seed, **opts)
    gamma = tangent_set(rho, points, clip=clip, seed=seed)
    eta = approximation_error(rho, gamma, seed=seed)
    return with_reward(model, gamma, f" [tangents {tangents}]"), gamma, eta


def eta_for(mode, eta_rho: float, discount: float, t: int) -> float:
    """η of ``mode`` (module docstring) for :math:`V_{t-1}`; a number is returned as it is."""
    if isinstance(mode, (int, float)) and not isinstance(mode, bool):
        return float(mode)
    if mode == "reward":
        return float(eta_rho)
    if mode == "horizon":
        return float(eta_rho) * sum(float(discount) ** k for k in range(t))
    if mode == "paper":
        g = float(discount)
        if g >= 1:
            raise UsageError("option eta=paper: eta_rho/(1 - gamma) needs gamma < 1")
        return float(eta_rho) / (1 - g)
    raise UsageError(f"option eta: expected one of {', '.join(ETA_MODES)} or a number, found {mode!r}")
