"""The engine behind :mod:`solvers.tree`: a model view, level-by-level belief expansion with
memoisation, and backward passes for the optimal, greedy and policy value functions.

Layout of a computation of V_t at root beliefs ``B_0``. Level ``d`` holds the distinct beliefs
reached after ``d`` decisions (``d = 0..t-1``); distinct means equal after rounding to
``decimals`` digits (floats) or exactly equal (``Fraction`` beliefs), so a belief reached along
several paths is valued once per level. Every belief of a level is expanded under every action
with one batched :func:`apverify.beliefs.update` per action, which yields all observations at
once; the children of all actions are deduplicated together. The deepest level is never stored:
its terminal value E_z[V_0(b^{𝔞,𝐳})] is computed on the fly. The backward pass is then

    Q_d(b, a) = r(b, a) + γ Σ_z Pr(z | b, a) V_{d+1}(b^{a,z}),    V_d(b) = max_a Q_d(b, a),

vectorised over the beliefs of a level (a Python loop runs over actions only), with ``max``
replaced by Algorithm 1 of the paper for the greedy value function. Exact models (``Fraction``
entries, PWLC or state reward) are evaluated with ``Fraction`` beliefs and values throughout.

This module is private; :mod:`solvers.tree` is the public interface.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from apverify.beliefs import update
from apverify.errors import TreeTooLarge
from apverify.model import ActivePerceptionPOMDP

__all__ = ["TreeTooLarge", "ModelView", "GreedyMaximizer", "exhaustive_max", "build_levels",
           "backward", "policy_values", "to_fraction"]

TERMINALS = ("rho", "zero")


def to_fraction(x) -> Fraction:
    """A number as a Fraction; floats are read as their shortest decimal (0.99 → 99/100)."""
    if isinstance(x, Fraction):
        return x
    if isinstance(x, (int, np.integer)):
        return Fraction(int(x))
    return Fraction(repr(float(x)))


def _fraction_array(a) -> np.ndarray:
    a = np.asarray(a)
    out = np.empty(a.shape, dtype=object)
    out.reshape(-1)[:] = [to_fraction(v) for v in a.reshape(-1)]
    return out


class ModelView:
    """What the tree needs of a model: actions, kernels (T, O, R column), ρ, γ, arithmetic.

    For an :class:`~apverify.model.ActivePerceptionPOMDP` the ground set is its elements
    (sensors, then movements) and every set with at most one movement has a kernel; for a
    :class:`~apverify.model.POMDP` the ground set is its actions and only singletons {a} are
    actions.

    Parameters
    ----------
    model : POMDP or ActivePerceptionPOMDP
    terminal : {"rho", "zero"} or None
        V_0 = ρ or V_0 = 0; ``None`` picks "rho" when the model has a belief reward, else "zero".
    exact : bool or None
        ``None``: exact when the model has ``Fraction`` entries and its ρ is absent or PWLC.
    decimals : int
        Beliefs equal after rounding to this many digits share one node (float mode).
    """

    def __init__(self, model, terminal=None, exact=None, decimals: int = 12):
        self.model = model
        self.is_ap = isinstance(model, ActivePerceptionPOMDP)
        rho = model.belief_reward
        can_exact = bool(model.exact) and (rho is None or rho.is_pwlc)
        if exact is None:
            exact = can_exact
        elif exact and not can_exact:
            raise ValueError("exact=True needs a model with Fraction entries and a PWLC or state "
                             f"reward; this model has exact={model.exact}, reward {rho!r}")
        self.exact = bool(exact)
        if terminal is None:
            terminal = "rho" if rho is not None else "zero"
        if terminal not in TERMINALS:
            raise ValueError(f"terminal: expected 'rho' or 'zero', found {terminal!r}")
        self.terminal = terminal
        self.decimals = decimals
        self.n_states = model.n_states
        self.discount = to_fraction(model.discount) if self.exact else float(model.discount)
        self._rho = rho
        self._rho_vectors = None
        if rho is not None and self.exact:
            self._rho_vectors = _fraction_array(rho.vectors)
        self.actions = list(model.action_list())
        self.n_elements = model.n_elements if self.is_ap else model.n_actions
        self._kernels: dict = {}

    # arithmetic ----------------------------------------------------------------------------
    def array(self, a) -> np.ndarray:
        """``a`` in this view's arithmetic (float64, or an object array of Fractions)."""
        return _fraction_array(a) if self.exact else np.asarray(a, dtype=float)

    def zeros(self, shape) -> np.ndarray:
        if self.exact:
            out = np.empty(shape, dtype=object)
            out.reshape(-1)[:] = [Fraction(0)] * out.size
            return out
        return np.zeros(shape)

    def belief(self, b) -> np.ndarray:
        """Validate a belief (shape (S,), non-negative, sums to 1 within the model's ``atol``);
        exact views convert to Fractions and renormalise."""
        arr = np.asarray(b)
        if arr.shape != (self.n_states,):
            raise ValueError(f"belief: expected {self.n_states} entries, found shape {arr.shape}")
        if self.exact:
            arr = _fraction_array(arr)
            total = arr.sum()
            if any(v < 0 for v in arr) or total <= 0:
                raise ValueError(f"belief: expected a distribution, found {arr.tolist()}")
            return arr / total
        arr = arr.astype(float)
        # model files carry ~6 decimals: accept the model's own tolerance, do not renormalise
        tol = max(1e-9, float(getattr(self.model, "atol", 1e-9)))
        if np.any(arr < 0) or abs(arr.sum() - 1.0) > tol:
            raise ValueError(f"belief: expected a distribution (non-negative, sum 1), found sum {arr.sum():g}")
        return arr

    # rewards -------------------------------------------------------------------------------
    def rho(self, B) -> np.ndarray:
        """ρ at each belief of ``B[n, S]`` (zeros when the model has no belief reward)."""
        if self._rho is None:
            return self.zeros(B.shape[:-1])
        if self._rho_vectors is not None:
            return (B @ self._rho_vectors.T).max(axis=-1)
        return np.asarray(self._rho.value(B), dtype=float)

    def terminal_values(self, B) -> np.ndarray:
        """V_0 at each belief."""
        return self.rho(B) if self.terminal == "rho" else self.zeros(B.shape[:-1])

    def immediate(self, B, rhoB, action) -> np.ndarray:
        """r(b, a) = ρ(b) + Σ_s b(s) R[s, a] at each belief."""
        R = self.kernel(action)[2]
        return rhoB if R is None else rhoB + B @ R

    # actions -------------------------------------------------------------------------------
    def kernel(self, action):
        """(T, O, R column or None) of an action (a sensor tuple, or a POMDP action index)."""
        key = action if self.is_ap else int(action)
        out = self._kernels.get(key)
        if out is None:
            m = self.model
            if self.is_ap:
                out = (self.array(m.transition(key)), self.array(m.observation_matrix(key)), None)
            else:
                R = self.array(m.R[:, key])
                nonzero = any(v != 0 for v in R) if self.exact else bool(np.any(R != 0))
                out = (self.array(m.T[key]), self.array(m.O[key]), R if nonzero else None)
            self._kernels[key] = out
        return out

    def normalize_action(self, action):
        """A policy's action as this view's key; raises ValueError when it is not feasible."""
        if self.is_ap:
            try:
                key = tuple(sorted(set(int(e) for e in action)))
            except TypeError:
                raise ValueError(f"policy returned {action!r}; expected a set of element indices") from None
            if not self.model.is_feasible(key):
                raise ValueError(f"policy returned {key}, which is not a feasible action of the model")
            return key
        if isinstance(action, (int, np.integer)) and 0 <= int(action) < self.model.n_actions:
            return int(action)
        raise ValueError(f"policy returned {action!r}; expected an action index in [0, {self.model.n_actions})")

    def mask_action(self, mask: int):
        """The action key of a subset bitmask, or None when the subset has no kernel."""
        elements = tuple(i for i in range(self.n_elements) if (mask >> i) & 1)
        if self.is_ap:
            if sum(1 for e in elements if e >= self.model.n_sensors) > 1:
                return None
            return elements
        return elements[0] if len(elements) == 1 else None

    def mask_feasible(self, mask: int) -> bool:
        key = self.mask_action(mask)
        if key is None:
            return False
        return self.model.is_feasible(key) if self.is_ap else True

    # belief sets ---------------------------------------------------------------------------
    def unique(self, B) -> tuple[np.ndarray, np.ndarray]:
        """Distinct beliefs of ``B`` and, for each row, the index of its distinct belief."""
        if len(B) == 0:
            return B, np.zeros(0, dtype=np.intp)
        if self.exact:
            seen: dict = {}
            inv = np.empty(len(B), dtype=np.intp)
            for i, row in enumerate(B):
                inv[i] = seen.setdefault(tuple(row), len(seen))
            first = np.empty(len(seen), dtype=np.intp)
            first[inv[::-1]] = np.arange(len(B))[::-1]
            return B[first], inv
        keys = np.round(B, self.decimals) + 0.0
        _, first, inv = np.unique(keys, axis=0, return_index=True, return_inverse=True)
        return B[first], inv.reshape(-1)


def exhaustive_max(Q) -> tuple[np.ndarray, np.ndarray]:
    """max_a Q(b, a) over the columns and the maximising column (ties to the lowest)."""
    arg = np.argmax(Q, axis=1)
    return Q[np.arange(len(Q)), arg], arg


class GreedyMaximizer:
    """Algorithm 1 of the paper over the columns of a Q matrix, vectorised over beliefs.

    From Y = ∅, ``steps`` times add the element e ∉ Y of largest marginal gain
    Δ(e | Y) = Q(b, Y ∪ {e}) − Q(b, Y); gains within ``tie_tol · max(1, max_𝔞 |Q(b, 𝔞)|)`` of
    the largest count as ties and go to the lowest element index (``tie_tol = 0`` in exact
    mode). Sensor models: ``steps = K`` and every step adds a sensor, so the result has exactly K
    sensors also when ``budget_mode == "at_most"`` (the paper's algorithm never stops early, and
    never returns ∅ for K ≥ 1). Mobile-robot models (Section 6.4): the partition matroid "at
    most K sensors, at most one movement", ``steps = K + 1``; a set without a movement uses the
    model's ``default_movement``.

    ``actions`` lists the subsets whose Q the algorithm may consult (∅ included), in column
    order; ``masks`` their bitmasks.
    """

    def __init__(self, view: ModelView, tie_tol: float = 1e-12):
        m = view.model
        if not view.is_ap:
            raise ValueError("greedy maximisation needs an ActivePerceptionPOMDP (sets of sensors)")
        self.n_elements = m.n_elements
        self.n_sensors, self.budget = m.n_sensors, m.budget
        self.has_movements = m.has_movements
        self.steps = m.budget + (1 if m.has_movements else 0)
        self.tie_tol = 0 if view.exact else float(tie_tol)
        sensors, moves = range(m.n_sensors), range(m.n_sensors, m.n_elements)
        sets = [c for k in range(m.budget + 1) for c in itertools.combinations(sensors, k)]
        if m.has_movements:
            sets = sets + [c + (e,) for e in moves for c in sets]
        self.actions = sets
        self.masks = np.array([sum(1 << e for e in c) for c in sets], dtype=np.int64)
        self._order = np.argsort(self.masks)
        self._sorted = self.masks[self._order]

    def column(self, Y) -> np.ndarray:
        """Column of each subset bitmask of ``Y`` (every mask must be a candidate)."""
        return self._order[np.searchsorted(self._sorted, Y)]

    def __call__(self, Q) -> tuple[np.ndarray, np.ndarray]:
        """Greedy values Q(b, 𝔞^G) and the columns of 𝔞^G, for each row of ``Q``."""
        n = len(Q)
        rows = np.arange(n)
        Y = np.zeros(n, dtype=np.int64)
        n_sens = np.zeros(n, dtype=np.int64)
        moved = np.zeros(n, dtype=bool)
        exact = Q.dtype == object
        if not exact and self.tie_tol:
            scale = np.maximum(1.0, np.abs(Q).max(axis=1)) * self.tie_tol
        for _ in range(self.steps):
            base = Q[rows, self.column(Y)]
            G = np.full((n, self.n_elements), -np.inf, dtype=Q.dtype)
            for e in range(self.n_elements):
                ok = (Y >> e) & 1 == 0
                ok &= (n_sens < self.budget) if e < self.n_sensors else ~moved
                if ok.any():
                    r = rows[ok]
                    G[r, e] = Q[r, self.column(Y[r] | (1 << e))] - base[r]
            best = G.max(axis=1)
            if exact or not self.tie_tol:
                choice = np.argmax(G == best[:, None], axis=1)
            else:
                choice = np.argmax(G >= (best - scale)[:, None], axis=1)
            Y |= np.int64(1) << choice.astype(np.int64)
            is_sensor = choice < self.n_sensors
            n_sens += is_sensor
            moved |= ~is_sensor
        cols = self.column(Y)
        return Q[rows, cols], cols


@dataclass
class Level:
    """Distinct beliefs after ``d`` decisions and their expansion under each action."""

    B: np.ndarray
    rho: np.ndarray
    children: list = field(default_factory=list)       # per action: (index into next level, probs)
    terminal_next: list | None = None                  # deepest level: E_z V_0(b^{a,z}) per action


def _expected_terminal(view: ModelView, B, T, O) -> np.ndarray:
    post, probs = update(B, T, O)
    vals = view.terminal_values(post.reshape(-1, view.n_states)).reshape(probs.shape)
    return (probs * vals).sum(axis=1)


def _expand(view: ModelView, B, actions, max_nodes: int):
    """Children of every belief under every action, deduplicated (one update per action)."""
    parts, layout, total = [], [], 0
    for a in actions:
        T, O, _ = view.kernel(a)
        post, probs = update(B, T, O)
        live = (probs > 0).astype(bool)
        parts.append(post[live])
        layout.append((live, probs))
        total += len(parts[-1])
        if total > max_nodes:   # stop as soon as the level is known to be too large
            break
    if total > max_nodes:
        raise TreeTooLarge(f"belief tree: a level would hold at least {total} nodes before deduplication "
                           f"(max_nodes={max_nodes}); use a shorter horizon or raise max_nodes")
    kids, inv = view.unique(np.concatenate(parts) if parts else B[:0])
    out, off = [], 0
    for live, probs in layout:
        idx = np.full(probs.shape, -1, dtype=np.intp)
        cnt = int(live.sum())
        idx[live] = inv[off:off + cnt]
        off += cnt
        out.append((idx, probs))
    return kids, out


def build_levels(view: ModelView, roots, depth: int, actions, max_nodes: int = 5_000_000) -> list[Level]:
    """Levels ``0..depth-1`` of the belief tree below ``roots`` under ``actions``."""
    levels: list[Level] = []
    B = roots
    for d in range(depth):
        L = Level(B=B, rho=view.rho(B))
        if d < depth - 1:
            B, L.children = _expand(view, B, actions, max_nodes)
        elif view.terminal == "rho":
            L.terminal_next = [_expected_terminal(view, B, *view.kernel(a)[:2]) for a in actions]
        levels.append(L)
    return levels


def _continuation(probs, idx, V) -> np.ndarray:
    return (probs * V[idx]).sum(axis=1) if len(V) else probs.sum(axis=1) * 0


def backward(view: ModelView, levels: list[Level], t: int, actions, maximizer, roots=None):
    """V_t at the beliefs of level 0 of ``levels`` (built to a depth >= t).

    Returns ``(V, Q, choice)``: V_t at level 0, the matrix Q_t(b, a) over ``actions`` at level
    0 and the maximising column (``Q`` and ``choice`` are None for t = 0).
    """
    if t == 0:
        B0 = levels[0].B if levels else roots
        return view.terminal_values(B0), None, None
    depth = len(levels)
    V = None
    for d in range(t - 1, -1, -1):
        L = levels[d]
        cols = []
        for k, a in enumerate(actions):
            r = view.immediate(L.B, L.rho, a)
            if d < t - 1:
                cont = _continuation(*L.children[k][::-1], V)
            elif view.terminal == "zero":
                cont = None
            elif t == depth:
                cont = L.terminal_next[k]
            else:
                nxt = levels[t]
                cont = _continuation(*L.children[k][::-1], nxt.rho)
            cols.append(r if cont is None else r + view.discount * cont)
        Q = np.stack(cols, axis=1)
        V, choice = maximizer(Q)
    return V, Q, choice


def policy_values(view: ModelView, roots, t: int, policy, max_nodes: int = 5_000_000) -> np.ndarray:
    """V^π_t at each root: the policy's action at belief b with k steps to go is ``policy(b, k)``.

    V^π_k(b) = r(b, π(b, k)) + γ Σ_z Pr(z | b, π(b, k)) V^π_{k-1}(b^{π(b,k), z}), V^π_0 = V_0.
    """
    if t == 0:
        return view.terminal_values(roots)
    levels = []
    B = roots
    for d in range(t):
        togo = t - d
        acts = [view.normalize_action(policy(b, togo)) for b in B]
        groups: dict = {}
        for i, a in enumerate(acts):
            groups.setdefault(a, []).append(i)
        rhoB = view.rho(B)
        r = view.zeros(len(B))
        for a, rows in groups.items():
            rows = np.array(rows)
            r[rows] = view.immediate(B[rows], rhoB[rows], a)
        entry = {"B": B, "r": r}
        if d == t - 1:
            cont = view.zeros(len(B))
            if view.terminal == "rho":
                for a, rows in groups.items():
                    rows = np.array(rows)
                    cont[rows] = _expected_terminal(view, B[rows], *view.kernel(a)[:2])
            entry["cont"] = cont
        else:
            parts, layout = [], []
            for a, rows in groups.items():
                rows = np.array(rows)
                post, probs = update(B[rows], *view.kernel(a)[:2])
                live = (probs > 0).astype(bool)
                parts.append(post[live])
                layout.append((rows, live, probs))
            total = sum(len(p) for p in parts)
            if total > max_nodes:
                raise TreeTooLarge(f"policy tree: a level would hold {total} nodes (max_nodes={max_nodes})")
            B, inv = view.unique(np.concatenate(parts))
            entry["kids"], off = [], 0
            for rows, live, probs in layout:
                idx = np.full(probs.shape, -1, dtype=np.intp)
                cnt = int(live.sum())
                idx[live] = inv[off:off + cnt]
                off += cnt
                entry["kids"].append((rows, idx, probs))
        levels.append(entry)
    V = None
    for d in range(t - 1, -1, -1):
        e = levels[d]
        if d == t - 1:
            cont = e["cont"]
        else:
            cont = view.zeros(len(e["B"]))
            for rows, idx, probs in e["kids"]:
                cont[rows] = _continuation(probs, idx, V)
        V = e["r"] + view.discount * cont
    return V
