"""Conventions every solver, check and command shares, defined once.

Horizons and decisions
----------------------
A horizon ``h`` counts **decisions**. V_t is the value with t decisions to go; V_0 is the terminal
value. A policy's ``action(belief, t)`` receives t = the decisions to go (t = h at the root, 1 at
the last decision), as value iteration indexes its alpha-vector sets. :func:`check_horizon` and
:func:`as_horizons` validate them.

Terminal value
--------------
``terminal="rho"``: V_0(b) = ρ(b), the paper's Section 6 convention for belief rewards (so horizon t
means t decisions and t + 1 rewards; for a POMDP-IR, V_0(b) = max_{a_p} Σ_s b(s) R(s, a_p), which is
the ρ of the reduction). ``terminal="zero"``: V_0 = 0, pomdp-solve's state-reward convention.
``None`` resolves to "rho" when the model has a belief reward and to "zero" otherwise
(:func:`resolve_terminal`, the one resolver every solver and command calls); "rho" on a model without a
belief reward is refused there (a one-line ``UsageError``), so every solver refuses it alike.

Budget
------
An active-perception action has |𝔞 ∩ sensors| ≤ K (``budget_mode="at_most"``, the paper's
A = {𝔞 : |𝔞| ≤ K}) or = K (``"exactly"``): :func:`feasible_sizes` lists the sizes allowed and
:func:`feasible_set_count` counts the sets. With movements (Section 6.4) an action holds one movement
besides its sensors; greedy maximization then works under the partition matroid "≤ K sensors, ≤ 1
movement" (:func:`within_budget`): :func:`greedy_rank` steps, each adding an element that
:func:`admissible_elements` admits. These three functions are the one statement of that rule.

Tie-breaking
------------
Greedy maximization is Algorithm 1 of the paper with ties to the lowest index, so results are
deterministic. In floating point two scores that are equal in exact arithmetic (e.g. the cameras of a
symmetric ring at the uniform belief) differ by rounding noise; they count as tied when

    q_i ≥ max_j q_j − TIE_RTOL · max(1, |max_j q_j|),

and then the lowest index among the tied wins. ``TIE_RTOL = 1e-9`` sits far above the rounding noise
of the sums apverify forms (a few ulps times the number of terms, ~1e-13 relative for the trees and
backups here) and far below the gaps that decide anything reported (the checks' tolerances are 1e-7 or
larger). In exact (Fraction) arithmetic the tolerance is zero. :class:`TieRule` is this rule as an
object: every maximizer (:mod:`apverify.maximize`, the tree's, PBVI's batched kernels) owns one and
calls nothing else to break a tie.

Experiment sizes
----------------
The Section 7 experiments run at one of :data:`EXPERIMENT_SIZES`; the parameters named in
:data:`POSITIVE_COUNTS` count something of which at least one is needed (the command line and
:mod:`proofs_checks.experiments` refuse 0 alike).
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb

import numpy as np

__all__ = ["ConventionError", "TIE_RTOL", "tie_tolerance", "first_max", "TieRule", "TIE_RULE", "EXACT_TIES", "TERMINALS",
           "resolve_terminal", "BUDGET_MODES", "feasible_sizes", "feasible_set_count", "within_budget", "greedy_rank",
           "admissible_elements", "check_horizon", "as_horizons", "EXPERIMENT_SIZES", "POSITIVE_COUNTS"]

#: The sizes of the Section 7 experiments (``apverify experiment --size``).
EXPERIMENT_SIZES = ("tiny", "quick", "full")

#: Experiment parameters that count something of which at least one is needed (checked by the command
#: line before an experiment is loaded, and again by ``Experiment.params``).
POSITIVE_COUNTS = frozenset({"episodes", "steps", "beliefs", "repeats", "n_beliefs", "horizon"})

class ConventionError(ValueError):
    """A request that breaks a convention (e.g. V_0 = ρ without a belief reward): bad input, exit 2
    (listed in :data:`apverify.errors.INPUT_ERRORS`; defined here so that this module imports nothing)."""


#: The terminal conventions (V_0 = ρ or V_0 = 0).
TERMINALS = ("rho", "zero")

#: The budget modes of an active-perception POMDP.
BUDGET_MODES = ("at_most", "exactly")


def resolve_terminal(terminal, has_belief_reward: bool) -> str:
    """The terminal convention in force: ``terminal`` itself ("rho" or "zero"), or for ``None``
    "rho" when the model has a belief reward (ρ, or a POMDP-IR's prediction reward), else "zero"."""
    if terminal is None:
        return "rho" if has_belief_reward else "zero"
    if terminal == "rho" and not has_belief_reward:
        raise ConventionError("terminal 'rho' (V_0 = rho) needs a belief reward, and this model has none (a state-reward "
                         "POMDP): use terminal 'zero' (V_0 = 0) or omit it")
    if isinstance(terminal, str) and terminal in TERMINALS:
        return terminal
    raise ValueError(f"terminal: expected one of {', '.join(map(repr, TERMINALS))} or None, found {terminal!r}")


def feasible_sizes(budget: int, mode: str = "at_most") -> range:
    """The numbers of sensors an action may hold: 0..K (``"at_most"``) or K alone (``"exactly"``)."""
    if mode not in BUDGET_MODES:
        raise ValueError(f"budget_mode: expected one of {', '.join(map(repr, BUDGET_MODES))}, found {mode!r}")
    K = int(budget)
    return range(K, K + 1) if mode == "exactly" else range(K + 1)


def feasible_set_count(n: int, budget: int, mode: str = "at_most") -> int:
    """|{𝔞 ⊆ {0..n−1} : |𝔞| ∈ feasible_sizes(budget, mode)}| = Σ_j C(n, j), exactly (never listed)."""
    return sum(comb(int(n), j) for j in feasible_sizes(budget, mode) if j <= n)


def within_budget(n_sensors, n_movements, budget: int):
    """The partition matroid of Section 6.4: a set is independent iff it holds at most ``budget``
    sensors and at most one movement (element-wise on arrays of counts)."""
    return (np.asarray(n_sensors) <= budget) & (np.asarray(n_movements) <= 1)


def greedy_rank(budget: int, has_movements: bool) -> int:
    """Steps of greedy maximization (Algorithm 1): K sensors, plus one movement with movements (the
    rank of the partition matroid, Section 6.4)."""
    return int(budget) + (1 if has_movements else 0)


def admissible_elements(chosen, n_sensors: int, budget: int, sensors_chosen=None, moved=None) -> np.ndarray:
    """Which elements greedy may add to each row's set: not chosen yet, and the set stays independent
    (:func:`within_budget`). ``chosen`` is a boolean (rows, elements) membership matrix, elements
    ``< n_sensors`` sensors and the rest movements; ``sensors_chosen`` / ``moved`` are the counts a
    caller already keeps (derived from ``chosen`` otherwise)."""
    chosen = np.asarray(chosen, bool)
    N = int(n_sensors)
    if sensors_chosen is None:
        sensors_chosen = chosen[:, :N].sum(axis=1)
    if moved is None:
        moved = chosen[:, N:].any(axis=1)
    ok = ~chosen
    ok[:, :N] &= within_budget(np.asarray(sensors_chosen) + 1, 0, budget)[:, None]
    if chosen.shape[1] > N:
        ok[:, N:] &= within_budget(0, np.asarray(moved).astype(np.int64) + 1, budget)[:, None]
    return ok


def check_horizon(h, name: str = "horizon") -> int:
    """``h`` as an int after checking that it is an integer >= 0 (decisions; bools refused)."""
    if isinstance(h, bool) or not isinstance(h, (int, np.integer)) or h < 0:
        raise ValueError(f"{name}: expected an integer >= 0, found {h!r}")
    return int(h)


def as_horizons(horizons) -> list[int]:
    """Sorted distinct horizons (an int or an iterable of ints, each >= 0)."""
    hs = [horizons] if isinstance(horizons, (int, np.integer)) else list(horizons)
    out = sorted({check_horizon(h, "horizons") for h in hs})
    if not out:
        raise ValueError("horizons: expected at least one horizon")
    return out

#: Relative tolerance under which two floating-point scores tie (the lower index then wins).
TIE_RTOL = 1e-9


def tie_tolerance(top, rtol: float = TIE_RTOL):
    """Absolute tie tolerance ``rtol · max(1, |top|)`` for a maximum ``top`` (array or scalar).

    Non-finite maxima (−inf for an all-infeasible row, NaN) get the floor ``rtol``. Marginal gains
    are compared on the scale of the values they are differences of: pass that scale as ``top``.
    """
    top = np.asarray(top, dtype=float)
    finite = np.where(np.isfinite(top), np.abs(top), 0.0)
    return rtol * np.maximum(1.0, finite)


def first_max(scores, axis: int = -1, rtol: float = TIE_RTOL, scale=None) -> np.ndarray:
    """Index of the first score within the tie tolerance of the maximum along ``axis``.

    The tolerance is ``tie_tolerance(scale)``, ``scale`` defaulting to the maximum itself (give the
    scale of the underlying values when the scores are marginal gains; broadcast against the
    maximum with ``keepdims``). Exact (``Fraction``, object) scores are compared exactly. NaN never
    wins (it is read as −inf). For a 1-D input the result is a 0-d integer array.
    """
    q = np.asarray(scores)
    if q.dtype == object:
        q = np.where(np.vectorize(lambda v: v != v, otypes=[bool])(q), -np.inf, q) if q.size else q
        top = q.max(axis=axis, keepdims=True)
        return np.argmax(q == top, axis=axis)
    q = q.astype(float, copy=False)
    top = q.max(axis=axis, keepdims=True)      # NaN propagates into the maximum of its row
    if np.isnan(top).any():
        q = np.where(np.isnan(q), -np.inf, q)
        top = q.max(axis=axis, keepdims=True)
    tol = tie_tolerance(top if scale is None else scale, rtol)
    return (q >= top - tol).argmax(axis=axis)


@dataclass(frozen=True)
class TieRule:
    """The tie-breaking convention (module docstring) as the object a maximizer owns: scores within
    ``rtol · max(1, |scale|)`` of the best tie, ``scale`` defaulting to the best score itself, and the
    lowest index among them wins; exact scores tie only when equal."""

    rtol: float = TIE_RTOL

    def first(self, scores, axis: int = -1, scale=None) -> np.ndarray:
        """Index of the winning score along ``axis`` (:func:`first_max` with this rule's ``rtol``)."""
        return first_max(scores, axis=axis, rtol=self.rtol, scale=scale)

    def tolerance(self, top) -> np.ndarray:
        """The absolute tolerance at the scale ``top`` (:func:`tie_tolerance`)."""
        return tie_tolerance(top, self.rtol)


#: The convention's rule (``TIE_RTOL``): for a maximizer naming a set or an action, where rounding noise of
#: a symmetric instance must not decide.
TIE_RULE = TieRule()

#: Ties only between exactly equal scores (the first wins, as ``numpy.argmax``): for a choice whose
#: score is itself a term of a later value (the prediction a_p of a POMDP-IR, whose reward enters
#: V^π), so that the value is the maximum, not a score within the tolerance of it.
EXACT_TIES = TieRule(0.0)
