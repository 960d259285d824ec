r"""Building the cases of a claim check: belief sets, the set-up of a check, Q tables as cases, shifts.

* **Belief sets** (:func:`belief_set`): the model's initial belief plus ``n`` beliefs reached by
  random walks of at most ``depth`` decisions (:func:`apverify.beliefs.sample_reachable`), seeded.
* **Set-up of a check** (:func:`reject_options`, :func:`beliefs_and_policies`, :func:`assumed`).
* **Cases** (:func:`q_cases`): one Q function :math:`Q_t(b, \cdot)` over the sensor lattice per
  (horizon t, belief b, value function, movement), from the exhaustive tree solver
  (:func:`solvers.tree.q_table`).
* **Shifts** (:func:`shift_amount`): a constant c added to ρ adds :math:`c\sum_{k=0}^{t}\gamma^k` to
  :math:`V_t` and to every :math:`Q_t` and changes no maximiser (:func:`shift_weight`).
"""


from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np

from apverify import setfun
from apverify.beliefs import sample_reachable
from apverify.claims import Hypothesis
from apverify.errors import UsageError
from apverify.rewards import NegativeEntropy, PWLCReward
from proofs_checks._format import fl, parse_choice
from proofs_checks._policies import PolicySpec, family_option, policy_set
from solvers.tree import q_table, values as tree_values


# --------------------------------------------------------------------------- beliefs

#: Walks drawn at most per requested belief (a model with few reachable beliefs stops early).
BELIEF_WALKS_PER_BELIEF = 8


def belief_stream_seed(seed) -> int:
    """The integer that names a belief stream: ``seed`` itself, or one draw from a ``Generator``."""
    if isinstance(seed, np.random.Generator):
        return int(seed.integers(2**63))
    if seed is None:
        return int(np.random.SeedSequence().entropy % 2**63)
    return int(seed)


def belief_set(model, n: int, depth: int, seed=0) -> np.ndarray:
    """The initial belief, then up to ``n`` distinct beliefs reachable in ≤ ``depth`` decisions.

    **Nested** (issue 26): the beliefs are the first distinct ones of one fixed stream per ``seed`` —
    element j is the end of one random walk (:func:`apverify.beliefs.sample_reachable`) seeded by
    ``(seed, j)`` alone — so the first m + 1 rows of ``belief_set(model, n, depth, seed)`` are
    ``belief_set(model, m, depth, seed)`` for every m ≤ n: asking for more beliefs never removes one.
    At most :data:`BELIEF_WALKS_PER_BELIEF` · n walks are drawn (fewer distinct beliefs may exist).
    """
    b0 = np.asarray(model.initial_belief, float)
    out, seen = [b0], {tuple(np.round(b0, 12))}
    n, depth = max(int(n), 0), max(int(depth), 0)
    base = belief_stream_seed(seed) if n > 0 else 0
    for j in range(BELIEF_WALKS_PER_BELIEF * n):
        if len(out) > n:
            break
        b = sample_reachable(model, 1, depth, seed=np.random.default_rng(np.random.SeedSequence([base, j])))[0]
        key = tuple(np.round(b, 12))
        if key not in seen:
            seen.add(key)
            out.append(b)
    return np.array(out)

# --------------------------------------------------------------------------- set-up of a check

def reject_options(options: dict) -> None:
    """Raise the TypeError of an unexpected keyword for the first of a check's leftover ``**options``."""
    if options:
        raise TypeError(f"check() got an unexpected keyword argument {next(iter(options))!r}")


def beliefs_and_policies(model, horizon: int, seed, *, beliefs: int, policies, n_open_loop: int,
                         n_adaptive: int, policy_model=None) -> tuple[np.ndarray, list[PolicySpec]]:
    """``(B, specs)`` of a check: the :func:`belief_set` of ``model`` (``beliefs`` reachable in at
    most ``horizon`` decisions) and the :func:`policy_set` of the families named by ``policies``
    (:func:`family_option`) on ``policy_model`` (default ``model``), both seeded by ``seed``, the
    beliefs drawn first."""
    B = belief_set(model, beliefs, horizon, seed)
    specs = policy_set(model if policy_model is None else policy_model, horizon, seed,
                       families=family_option(policies), n_open_loop=n_open_loop, n_adaptive=n_adaptive)
    return B, specs


def assumed(hypotheses: Iterable[Hypothesis], assume: Iterable[str]) -> list[Hypothesis]:
    """``hypotheses`` with those named in ``assume`` taken as holding, method ``assumed``; the tool's
    own measurement is kept in the reason and in the scope (``measured``: its status, ``measured_reason``,
    ``measured_method``), so that a result shows it next to the assumption
    (:func:`apverify.claims.assumption_text`)."""
    assume = set(assume)
    return [Hypothesis(h.name, True, f"assumed by the caller (measured: {h.reason})", "assumed",
                       dict(h.scope, measured=h.status, measured_method=h.method, measured_reason=h.reason))
            if h.name in assume else h for h in hypotheses]


# --------------------------------------------------------------------------- Q tables as cases

@dataclass
class Case:
    """One set function :math:`\\mathfrak a \\mapsto Q_t(b, \\mathfrak a)` over the sensor lattice."""

    t: int
    index: int
    belief: np.ndarray
    policy: PolicySpec
    values: np.ndarray
    movement: int | None = None
    extra: dict = field(default_factory=dict)
    #: the proven rounding of the tree's values (:func:`proofs_checks._rounding.tree_rounding`), or None
    rounding: object = None

    @property
    def label(self) -> str:
        mv = "" if self.movement is None else f", movement {self.movement}"
        return f"{self.policy.q_label}_{self.t}(b{self.index}{mv})"

def q_rows(model, beliefs, t: int, spec: PolicySpec, *, terminal=None, inject=None, name: str = "Q"):
    """Q_t(b, ·) over every subset at each belief (float array (n, 2^n_elements); NaN = undefined)."""
    tab = q_table(model, beliefs, t, spec.kind, policy=spec.fn, terminal=terminal)
    vals = np.asarray(tab.values, dtype=float)
    if inject is not None:
        vals = np.asarray(inject(name, t, spec.name, vals), dtype=float)
    return vals, np.asarray(tab.feasible, bool)


def sensor_lattices(model, row):
    """``(movement, values over the 2^N sensor subsets)``: the row itself for a sensor model, one
    restriction per movement (sensor set ∪ {movement}) for a mobile-robot model."""
    if not getattr(model, "has_movements", False):
        yield None, row
        return
    N = model.n_sensors
    masks = np.arange(1 << N)
    for m in range(model.n_movements):
        yield m, row[masks | (1 << (N + m))]


def q_cases(model, beliefs, horizon: int, policies: Sequence[PolicySpec], *, terminal=None, inject=None,
            name: str = "Q", t_values=None) -> list[Case]:
    """Every case (t = 1..horizon, belief, policy, movement) of Q_t on the sensor lattice."""
    from proofs_checks._rounding import tree_rounding

    cases = []
    for t in (range(1, horizon + 1) if t_values is None else t_values):
        rounding = tree_rounding(model, t, terminal=terminal)
        for spec in policies:
            rows, _ = q_rows(model, beliefs, t, spec, terminal=terminal, inject=inject, name=name)
            for i, row in enumerate(rows):
                for m, vals in sensor_lattices(model, row):
                    cases.append(Case(t, i, np.asarray(beliefs[i], float), spec, vals, m, rounding=rounding))
    return cases


def policy_values(model, beliefs, t: int, spec: PolicySpec, *, terminal=None) -> np.ndarray:
    """V_t at each belief for the value function of ``spec``."""
    return np.asarray(tree_values(model, beliefs, t, spec.kind, policy=spec.fn, terminal=terminal), float)


# --------------------------------------------------------------------------- shifts

#: How ρ may be shifted before a check (the ``shift`` option): none, Theorem 6's, or the smallest making ρ ≥ 0.
SHIFTS = ("none", "paper", "corrected")

def shift_weight(model, t: int, terminal=None) -> float:
    r""":math:`\sum_k \gamma^k` over the rewards of :math:`V_t`: t + 1 of them with V_0 = ρ
    (``DESIGN.md`` §2), t with V_0 = 0. A shift c of ρ adds c times this to V_t and to Q_t."""
    g = float(model.discount)
    n = t if terminal == "zero" else t + 1
    return float(sum(g ** k for k in range(n)))


def reward_floor(reward, n_states: int) -> float:
    r""":math:`\min_{b \in \Delta(S)} \rho(b)`: :math:`\text{offset} - \log|S|` for :math:`-H`,
    a linear program for a PWLC ρ, ``offset - log F`` for the negative entropy of F features."""
    from scipy.optimize import linprog

    if isinstance(reward, NegativeEntropy):
        return reward.offset - math.log(n_states)
    if isinstance(reward, PWLCReward):
        V = np.asarray(reward.vectors, float)
        m, S = V.shape
        # min τ  s.t.  V b − τ ≤ 0,  Σ b = 1,  b ≥ 0
        c = np.r_[np.zeros(S), 1.0]
        A = np.hstack([V, -np.ones((m, 1))])
        res = linprog(c, A_ub=A, b_ub=np.zeros(m), A_eq=np.r_[np.ones(S), 0.0][None], b_eq=[1.0],
                      bounds=[(0, None)] * S + [(None, None)], method="highs")
        if not res.success:  # pragma: no cover - a bounded feasible LP
            raise RuntimeError(f"reward floor LP failed: {res.message}")
        return float(res.fun)
    if hasattr(reward, "n_features") and hasattr(reward, "offset"):
        return float(reward.offset) - math.log(reward.n_features)
    raise UsageError(f"shift: cannot compute the minimum of {type(reward).__name__} on the simplex")


def shift_amount(model, mode) -> float:
    """The constant added to the model's ρ by shift ``mode`` (module docstring)."""
    mode = parse_choice("shift", mode, SHIFTS)
    if isinstance(mode, float):
        return mode
    if mode == "none":
        return 0.0
    S = model.n_states
    rho = model.belief_reward
    if mode == "paper":
        base = rho.offset if isinstance(rho, NegativeEntropy) else 0.0
        return math.log(1.0 / S) - base
    return -reward_floor(rho, S)


def paper_shift_hypothesis(model, shift_added: float, user_shift=None) -> Hypothesis:
    r"""Theorem 6's hypothesis :math:`\rho(b) = -H_b(s) + \log(1/|S|)`, decided on the reward the check
    measures: the model's ρ plus ``shift_added``. It holds (exact: −H is structural, the offset
    compared within the rounding of one log and one addition) iff ρ is the negative entropy and its
    offset plus the shift is :math:`\log(1/|S|)`; any other shift (``"none"``, ``"corrected"``, a
    number) makes the row vacuous as a claim of the paper, its conclusion still measured. The scope
    names the paper's shift, the corrected one and the user's."""
    S = model.n_states
    rho = model.belief_reward
    paper = math.log(1.0 / S)
    scope = {"beliefs": "every belief", "paper_shift": fl(paper), "corrected_shift": fl(math.log(S)),
             "user_shift": user_shift if isinstance(user_shift, str) else fl(shift_added)}
    name = "rho = -H + log(1/|S|)"
    if not isinstance(rho, NegativeEntropy):
        return Hypothesis(name, "fails", f"belief reward is {rho!r}, not the negative entropy", "exact", scope)
    offset = float(rho.offset) + float(shift_added)
    scope["offset_measured"] = fl(offset)
    ok = abs(offset - paper) <= 4 * setfun.UNIT_ROUNDOFF * max(1.0, abs(paper), abs(float(rho.offset)))
    if ok:
        return Hypothesis(name, "holds", f"rho = -H with offset {offset:.6g} = log(1/{S}) after the check's shift "
                          f"{float(shift_added):.6g}", "exact", scope)
    return Hypothesis(name, "fails", f"rho = -H + {offset:.6g} (the model's offset {float(rho.offset):.6g} plus the "
                      f"shift {user_shift!r} = {float(shift_added):.6g}), not the paper's -H + log(1/{S}) = -H + "
                      f"{paper:.6g}: the row measures another statement (a diagnostic), not Theorem 6", "exact", scope)
