r"""Exhaustive expectimax over the reachable belief tree: V*, V^G, V^π and Q tables, for any ρ.

The one exact engine of the toolkit: every exact finite-horizon value (checks, reductions,
experiments, ``apverify value``/``qtable``) comes from here, for plain POMDPs, active-perception
POMDPs and the ρPOMDP and POMDP-IR views of :mod:`apverify.frameworks` (naive or decomposed
maximisation of the predictions), in float or Fraction arithmetic. For a model with belief reward ρ (absent → 0) and state
reward R (absent → 0), with r(b, 𝔞) = ρ(b) + Σ_s b(s) R[s, 𝔞],

.. math::

    V^*_t(b) = \max_{𝔞 \in A} \Big[ r(b, 𝔞) + γ \sum_{𝐳} \Pr(𝐳 \mid b, 𝔞)\, V^*_{t-1}(b^{𝔞,𝐳}) \Big]

(the paper's Bellman optimality equation, eq. ``boe``, with discount), and the terminal value
V_0 is a parameter: ``terminal="rho"``, V_0 = ρ (the paper: horizon t means t decisions and t + 1
rewards), or ``terminal="zero"``, V_0 = 0 (Cassandra's pomdp-solve), or a callable ``B -> V_0``.
The default is "rho" for models with a belief reward and "zero" for state-reward POMDPs
(:func:`apverify.conventions.resolve_terminal`). Horizons count decisions (:mod:`apverify.conventions`).

* :math:`V^G_t = \mathfrak{B}^G V^G_{t-1}` (Section 6.1): the max is replaced by Algorithm 1,
  ``greedy-argmax(Q^G_t(b, ·), A^+, K)`` with Q^G_t(b, 𝔞) = r(b, 𝔞) + γ E V^G_{t-1}: K steps from
  ∅, each adding the sensor of largest marginal gain, ties to the lowest index; with movements
  (Section 6.4) K + 1 steps under the partition matroid "≤ K sensors, ≤ 1 movement". Greedy
  always ends with K sensors, also when ``budget_mode="at_most"`` makes smaller sets (∅
  included) actions; so V^G ≤ V*, with equality for K = 1 only when no set smaller than K is
  strictly better. For a plain POMDP greedy is the exhaustive max.
* :math:`V^π_t(b) = r(b, π(b, t)) + γ \sum_𝐳 \Pr(𝐳 \mid b, π(b, t)) V^π_{t-1}(b^{π(b,t),𝐳})`.
  **Policy protocol**: :class:`apverify.policy.Policy`, ``action(belief, t, history)`` with t the
  decisions to go (an action of ``model.action_list()``: a sorted tuple of elements, or an
  action index; for a POMDP-IR the pair (normal action, prediction index)), or anything
  :func:`apverify.policy.as_policy` accepts (a callable of the belief or of (belief, t), an
  :class:`~apverify.policy.AlphaVectorPolicy`, ``SolveResult.policies``). Nodes with equal
  beliefs are merged unless the policy reads the history (``uses_history``).
* Q tables Q_t(b, 𝔞) for **every** subset 𝔞 of the ground set (bitmask m: bit i ⇔ element i),
  not only actions: for a sensor model all 2^N subsets; for a mobile-robot model every subset
  with at most one movement (which includes every independent set of the partition matroid;
  sets with two movements are NaN); for a plain POMDP the singletons {a} (others NaN).
  Q*_t = r + γ E V*_{t-1}, Q^G_t = r + γ E V^G_{t-1}, Q^π_t = r + γ E V^π_{t-1}.

Exact mode: when the model has ``Fraction`` entries and ρ is absent or PWLC, beliefs and values
are ``Fraction`` (object arrays) and equalities are decided without tolerance; the plain
functions then return Fractions. Floats (γ, PWLC vectors) are read as their shortest decimal.

Cost: a level holds the distinct beliefs reached after d decisions (memoisation: beliefs equal to
``decimals`` digits share a node); each is expanded with one batched belief update per action.
Without coincidences the tree has (Σ_𝔞 |Z_𝔞|)^t leaves; ``max_nodes`` bounds a level and
:class:`TreeTooLarge` says so.
"""

from __future__ import annotations

import time

import numpy as np

from apverify.conventions import TIE_RTOL, as_horizons, check_horizon
from apverify.horizon import bind, missing_horizon, split
from apverify.resources import DEFAULT_MAX_NODES
from apverify.kernel import framework_of
from apverify.policy import as_policy
from apverify.results import QTable, SolveResult, ValueTable
from solvers._tree_core import (GreedyMaximizer, ModelView, TreeTooLarge, backward, build_levels,
                                exhaustive_max, policy_values as _policy_values, _expand)

__all__ = ["TreeSolver", "TreeTooLarge", "optimal_value", "greedy_value", "policy_value",
           "values", "values_by_horizon", "optimal_values", "policy_values", "q_table", "ModelView",
           "KINDS", "MAX_QTABLE_ELEMENTS"]

KINDS = ("optimal", "greedy", "policy")
#: Largest ground set for which a Q table over all 2^n subsets is built.
MAX_QTABLE_ELEMENTS = 16


def _maximizer(view: ModelView, kind: str, tie_tol: float):
    if kind == "greedy" and view.is_ap:
        if view.joint is not None:
            raise ValueError("greedy maximisation of a POMDP-IR needs method='decomposed'")
        g = GreedyMaximizer(view, tie_tol)
        return g.actions, g
    return view.actions, exhaustive_max


def _roots(view: ModelView, beliefs) -> np.ndarray:
    if beliefs is None:
        beliefs = view.problem.initial_belief
    arr = np.asarray(beliefs)
    if arr.ndim == 1:
        arr = arr[None]
    return np.stack([view.belief(b) for b in arr])


def _check_kind(kind):
    if kind not in KINDS:
        raise ValueError(f"kind: expected one of {', '.join(KINDS)}, found {kind!r}")


def _view(problem, kind, terminal, exact, decimals, method):
    # a POMDP-IR policy names its prediction: its rewards are the pairs', never max_{a_p}
    naive = kind == "policy" and framework_of(problem) == "ir"
    return ModelView(problem, terminal, exact, decimals, "naive" if naive else method)


def values_by_horizon(problem, horizons, kind: str = "optimal", policy=None, *, beliefs=None,
                      terminal=None, exact=None, tie_tol: float = TIE_RTOL,
                      max_nodes: int = DEFAULT_MAX_NODES, decimals: int = 12, method: str = "decomposed",
                      record: list | None = None) -> dict:
    """``{t: V_t at each belief}`` for every t of ``horizons``, from one tree.

    ``problem``: a POMDP, an ActivePerceptionPOMDP, or a framework view (RhoPOMDP, POMDPIR;
    :class:`~solvers._tree_core.ModelView`). ``kind``: "optimal" (V*), "greedy" (V^G) or "policy"
    (V^π of ``policy``, anything :func:`apverify.policy.as_policy` accepts; ``record`` receives a
    :class:`~apverify.policy.Decision` per node). ``method`` ("decomposed" or "naive") maximises a
    POMDP-IR's predictions apart or jointly. ``beliefs``: shape (n, S) or (S,), the initial belief
    by default. Values are float arrays, or object arrays of Fractions in exact mode.
    """
    _check_kind(kind)
    hs = as_horizons(horizons)
    view = _view(problem, kind, terminal, exact, decimals, method)
    roots = _roots(view, beliefs)
    if kind == "policy":
        return _policy_values(view, roots, hs, as_policy(policy), max_nodes, record)
    actions, maximizer = _maximizer(view, kind, tie_tol)
    levels = build_levels(view, roots, hs[-1], actions, max_nodes)
    return {t: backward(view, levels, t, actions, maximizer, roots)[0] for t in hs}


def values(model, beliefs=None, t: int = 1, kind: str = "optimal", policy=None, *, terminal=None,
           exact=None, tie_tol: float = TIE_RTOL, max_nodes: int = DEFAULT_MAX_NODES,
           decimals: int = 12, method: str = "decomposed") -> np.ndarray:
    """V_t at each belief of ``beliefs`` (shape (n, S) or (S,); the initial belief by default).

    ``kind`` is "optimal" (V*), "greedy" (V^G) or "policy" (V^π of ``policy``). Returns a float
    array, or an object array of Fractions in exact mode. See :func:`values_by_horizon`.
    """
    t = check_horizon(t, "t")
    return values_by_horizon(model, [t], kind, policy, beliefs=beliefs, terminal=terminal, exact=exact,
                             tie_tol=tie_tol, max_nodes=max_nodes, decimals=decimals, method=method)[t]


def optimal_values(problem, horizons, *, beliefs=None, terminal=None, exact=None,
                   method: str = "decomposed", max_nodes: int = DEFAULT_MAX_NODES, decimals: int = 12) -> dict:
    """``{t: V*_t at each belief}`` (:func:`values_by_horizon` with ``kind="optimal"``)."""
    return values_by_horizon(problem, horizons, "optimal", beliefs=beliefs, terminal=terminal, exact=exact,
                             max_nodes=max_nodes, decimals=decimals, method=method)


def policy_values(problem, policy, horizons, *, beliefs=None, terminal=None, exact=None,
                  max_nodes: int = DEFAULT_MAX_NODES, decimals: int = 12, record: list | None = None) -> dict:
    """``{t: V^π_t at each belief}`` (:func:`values_by_horizon` with ``kind="policy"``)."""
    return values_by_horizon(problem, horizons, "policy", policy, beliefs=beliefs, terminal=terminal,
                             exact=exact, max_nodes=max_nodes, decimals=decimals, record=record)


def optimal_value(model, b=None, t: int = 1, **kw):
    """V*_t(b) (the model's initial belief by default); a Fraction in exact mode."""
    return values(model, b, t, "optimal", **kw)[0]


def greedy_value(model, b=None, t: int = 1, **kw):
    """V^G_t(b), the greedy Bellman equation's value (paper Section 6.1)."""
    return values(model, b, t, "greedy", **kw)[0]


def policy_value(model, policy, b=None, t: int = 1, **kw):
    """V^π_t(b) of ``policy`` (see the module docstring for the policy protocol)."""
    return values(model, b, t, "policy", policy=policy, **kw)[0]


def _q_masks(view: ModelView) -> int:
    n = view.n_elements
    if n > MAX_QTABLE_ELEMENTS:
        raise ValueError(f"Q table over 2^{n} subsets: ground set larger than {MAX_QTABLE_ELEMENTS} elements")
    return 1 << n


def _q_from_view(view, roots, t, kind, policy, tie_tol, max_nodes, label=""):
    if t < 1:
        raise ValueError(f"t: a Q table needs t >= 1, found {t}")
    if view.joint is not None:
        raise ValueError("a Q table over sensor subsets needs a model or a decomposed view")
    n_masks = _q_masks(view)
    keys = [view.mask_action(m) for m in range(n_masks)]
    defined = [m for m in range(n_masks) if keys[m] is not None]
    acts = [keys[m] for m in defined]
    kids, children = _expand(view, roots, acts, max_nodes)
    if kind == "policy":
        Vk = _policy_values(view, kids, [t - 1], as_policy(policy), max_nodes)[t - 1]
    else:
        a2, mx = _maximizer(view, kind, tie_tol)
        levels = build_levels(view, kids, t - 1, a2, max_nodes)
        Vk = backward(view, levels, t - 1, a2, mx, kids)[0]
    rhoB = view.rho(roots)
    Q = np.full((len(roots), n_masks), np.nan, dtype=object if view.exact else float)
    for m, a, (idx, probs) in zip(defined, acts, children):
        Q[:, m] = view.immediate(roots, rhoB, a) + view.discount * (probs * Vk[idx]).sum(axis=1)
    feasible = np.array([view.mask_feasible(m) for m in range(n_masks)])
    return QTable(beliefs=roots, values=Q, n_elements=view.n_elements, horizon=t,
                  feasible=feasible, label=label)


def q_table(model, beliefs=None, t: int = 1, kind: str = "optimal", policy=None, *, terminal=None,
            exact=None, tie_tol: float = TIE_RTOL, max_nodes: int = DEFAULT_MAX_NODES,
            decimals: int = 12) -> QTable:
    """Q_t(b, 𝔞) = r(b, 𝔞) + γ Σ_𝐳 Pr(𝐳 | b, 𝔞) V_{t-1}(b^{𝔞,𝐳}) for every subset 𝔞.

    V_{t-1} is V* (``kind="optimal"``), V^G ("greedy") or V^π ("policy"). Subsets without a
    kernel (two movements; non-singletons of a plain POMDP) are NaN. ``feasible`` marks actions.
    """
    _check_kind(kind)
    view = ModelView(model, terminal, exact, decimals)
    label = {"optimal": "Q*", "greedy": "QG", "policy": "Qpi"}[kind] + f"_{t}"
    return _q_from_view(view, _roots(view, beliefs), t, kind, policy, tie_tol, max_nodes, label)


class TreeSolver:
    """Exhaustive expectimax over the reachable belief tree (reference values, no approximation).

    Parameters
    ----------
    horizon : int or None
        h, the number of decisions. None: the model gives it (:func:`apverify.horizon.fixhorizon`,
        the primary form: ``TreeSolver().solve(fixhorizon(model, h, terminal=...))``); the
        parameter is the backward-compatible path, and one that conflicts with the wrapper's is
        refused.
    terminal : {"rho", "zero"}, None, α-vectors (m, S) or callable
        V_0 = ρ (paper) or V_0 = 0 (pomdp-solve); None: the wrapper's, else "rho" with a belief
        reward, else "zero".
    maximizer : {"exhaustive", "greedy"}
        V* (max over the feasible actions) or V^G (Algorithm 1 in every backup).
    exact : bool or None
        Fraction arithmetic; None: when the model allows it (module docstring).
    q_tables : bool
        Also store Q_t(b0, ·) over every subset for t = 1..h (``tables["Q*_t"]`` / ``"QG_t"``).
    max_nodes : int
        Largest level (before deduplication); beyond it :class:`TreeTooLarge` is raised.
    tie_tol : float
        Greedy ties: gains within ``tie_tol · max(1, |Q|)`` of the best go to the lowest index
        (0 in exact mode; :data:`apverify.conventions.TIE_RTOL` by default). Rounding noise of
        1e-16 must not decide between symmetric sensors.
    decimals : int
        Beliefs equal to this many decimals are one node (float mode).

    ``solve(model)`` returns a :class:`~apverify.results.SolveResult` with ``tables["V*"]`` (or
    ``"VG"``), a :class:`~apverify.results.ValueTable` of V_t(b0), t = 0..h, optional Q tables,
    and a ``value_fn`` so that ``result.value(b, t)`` evaluates any belief and horizon.
    """

    name = "tree"

    def __init__(self, horizon: int | None = None, terminal: str | None = None, maximizer: str = "exhaustive",
                 exact: bool | None = None, q_tables: bool = True,
                 max_nodes: int = DEFAULT_MAX_NODES, tie_tol: float = TIE_RTOL, decimals: int = 12):
        self.horizon = horizon
        self.terminal = terminal
        self.maximizer = maximizer
        self.exact = exact
        self.q_tables = q_tables
        self.max_nodes = max_nodes
        self.tie_tol = tie_tol
        self.decimals = decimals
        self._validate(model_given=False)

    def _validate(self, model_given: bool = True):
        if self.horizon is not None or model_given:
            missing_horizon(self.horizon)
        if self.maximizer not in ("exhaustive", "greedy"):
            raise ValueError(f"maximizer: expected 'exhaustive' or 'greedy', found {self.maximizer!r}")

    @property
    def kind(self) -> str:
        return "greedy" if self.maximizer == "greedy" else "optimal"

    def _view(self, model) -> ModelView:
        return ModelView(model, self.terminal, self.exact, self.decimals)

    def solve(self, model) -> SolveResult:
        bound = bind(self, model)                # fixhorizon(model, h, terminal): the wrapper's h and V_0
        if bound is not None:
            return bound[0].solve(bound[1])
        self._validate()
        start = time.perf_counter()
        view = self._view(model)
        h, kind = int(self.horizon), self.kind
        roots = _roots(view, None)
        actions, maximizer = _maximizer(view, kind, self.tie_tol)
        levels = build_levels(view, roots, h, actions, self.max_nodes)
        vals = [backward(view, levels, t, actions, maximizer, roots)[0] for t in range(h + 1)]
        key = "VG" if kind == "greedy" else "V*"
        tables = {key: ValueTable(beliefs=roots, values=vals, label=key)}
        stats = {"nodes_per_level": [len(L.B) for L in levels], "actions": len(actions),
                 "exact": view.exact}
        stats["time_values_s"] = time.perf_counter() - start
        if self.q_tables and h >= 1 and view.n_elements <= MAX_QTABLE_ELEMENTS:
            qkey = "QG" if kind == "greedy" else "Q*"
            for t in range(1, h + 1):
                tables[f"{qkey}_{t}"] = _q_from_view(view, roots, t, kind, None, self.tie_tol,
                                                     self.max_nodes, f"{qkey}_{t}")
        stats["time_s"] = time.perf_counter() - start
        cache: dict = {}

        def value_fn(b, t):
            bb = view.belief(b)
            k = (tuple(bb) if view.exact else tuple(np.round(bb, self.decimals)), int(t))
            if k not in cache:
                lv = build_levels(view, bb[None], int(t), actions, self.max_nodes)
                cache[k] = backward(view, lv, int(t), actions, maximizer, bb[None])[0][0]
            return cache[k]

        params = {"horizon": h, "terminal": view.terminal, "maximizer": self.maximizer,
                  "exact": view.exact, "max_nodes": self.max_nodes, "tie_tol": self.tie_tol,
                  "decimals": self.decimals}
        return SolveResult(solver=self.name, params=params, tables=tables, stats=stats,
                           seed=None, value_fn=value_fn)

    def q_table(self, model, beliefs=None, t: int | None = None, kind: str | None = None,
                policy=None) -> QTable:
        """Q_t over every subset at ``beliefs`` (this solver's horizon and kind by default)."""
        model, horizon, terminal = split(model, self.horizon, self.terminal)
        return q_table(model, beliefs, missing_horizon(horizon) if t is None else t, kind or self.kind, policy,
                       terminal=terminal, exact=self.exact, tie_tol=self.tie_tol,
                       max_nodes=self.max_nodes, decimals=self.decimals)

    def evaluate(self, model, policy, beliefs=None, t: int | None = None) -> np.ndarray:
        """V^π_t of ``policy`` (anything :func:`apverify.policy.as_policy` accepts) at ``beliefs``
        (the initial belief by default), t = this solver's horizon by default."""
        model, horizon, terminal = split(model, self.horizon, self.terminal)
        t = missing_horizon(horizon) if t is None else t
        return values(model, beliefs, t, "policy", policy, terminal=terminal, exact=self.exact,
                      max_nodes=self.max_nodes, decimals=self.decimals)

    def __repr__(self) -> str:
        return (f"TreeSolver(horizon={self.horizon}, terminal={self.terminal!r}, "
                f"maximizer={self.maximizer!r})")

