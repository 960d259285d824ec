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

import numpy as np

from apverify import resources
from apverify.conventions import TIE_RTOL, TieRule, admissible_elements, first_max, greedy_rank
from apverify.errors import TreeTooLarge
from apverify.kernel import bayes_update, compile_model, framework_of, to_fraction, to_fraction_array
from apverify.maximize import greedy_chain
from apverify.policy import Decision
from apverify.resources import DEFAULT_MAX_NODES

__all__ = ["TreeTooLarge", "ModelView", "GreedyMaximizer", "exhaustive_max", "build_levels",
           "backward", "policy_values", "to_fraction", "METHODS"]

#: How a POMDP-IR's prediction actions are maximised: apart (Section 6) or jointly with A_n.
METHODS = ("decomposed", "naive")


def _fraction_array(a) -> np.ndarray:
    return to_fraction_array(a)


class ModelView:
    """What the tree needs of a problem, over its :class:`apverify.kernel.Kernel` (``compiled``: actions,
    kernels (T, O, R column), ρ, V_0, γ, arithmetic), plus the tree's own concerns: how a
    POMDP-IR's predictions are maximised, which beliefs are one node, subsets as bitmasks.

    ``problem`` is anything :func:`apverify.kernel.compile_model` reads — a model, a protocol-only
    object, or a framework view:

    * a sensor-selection model — the ground set is its elements (sensors, then movements) and
      every set with at most one movement has a kernel; reward ρ(b).
    * a flat model — the ground set is its actions, only singletons {a} are actions; reward ρ(b)
      (its belief reward, if any) + Σ_s b(s) R(s, a).
    * a ρPOMDP view — its ρ and state reward over its dynamics.
    * a POMDP-IR view — prediction actions a_p with reward Σ_s b(s) R(s, a_p):
      ``method="decomposed"`` takes max_{a_p} apart at each node (Section 6: the ρPOMDP with
      Γρ = {R(·, a_p)}), ``"naive"`` maximises jointly over A_n × A_p. Policies return pairs
      (normal action, prediction index). V_0 of ``terminal="rho"`` is max_{a_p} Σ_s b(s) R(s, a_p).

    Parameters
    ----------
    terminal : {"rho", "zero"}, callable ``B -> values`` or None
        V_0, resolved by the kernel (``None`` is "rho" with a belief reward).
    exact : bool or None
        ``None``: exact when every number is rational (a view: its own ``exact``; a model: Fraction
        entries and ρ absent or PWLC).
    decimals : int
        Beliefs equal after rounding to this many digits share one node (float mode).
    method : {"decomposed", "naive"}
        POMDP-IR only.
    """

    def __init__(self, problem, terminal=None, exact=None, decimals: int = 12, method: str = "decomposed"):
        if method not in METHODS:
            raise ValueError(f"method: expected one of {', '.join(METHODS)}, found {method!r}")
        if exact and framework_of(problem) is None:
            rho = getattr(problem, "belief_reward", None)
            if rho is not None and not rho.is_pwlc:
                raise ValueError("exact=True needs a PWLC or state reward (floats are read as decimals); "
                                 f"this model has reward {rho!r}")
        self.problem = problem
        k = self.compiled = compile_model(problem, terminal, exact=exact, views=True)
        self.model = k.base
        self.is_ir = k.framework == "ir"
        self.is_ap = k.is_sensor_model
        self.exact = k.exact
        self.has_belief_reward = k.has_belief_reward
        self.terminal = k.terminal
        self.decimals = decimals
        self.n_states = k.n_states
        self.discount = k.discount
        self.joint = None                     # (S, P) prediction rewards maximised jointly (naive IR)
        self._rho = k.belief_reward
        self._rho_vectors = k.rho_vectors
        self._pred = k.prediction_rewards
        if self.is_ir and method == "naive":
            self.joint, self._rho_vectors = self._pred, None
        self.actions = k.action_list()
        self.n_elements = k.n_elements

    @property
    def zero_terminal(self) -> bool:
        """V_0 ≡ 0 (then E_z V_0(b^{a,z}) is never computed)."""
        return self.compiled.zero_terminal

    # arithmetic ----------------------------------------------------------------------------
    def array(self, a) -> np.ndarray:
        """``a`` in this view's arithmetic (float64, or an object array of Fractions)."""
        return self.compiled.array(a)

    def zeros(self, shape) -> np.ndarray:
        return self.compiled.zeros(shape)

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
        """The belief reward earned at each belief of ``B[n, S]`` (ρ; for a decomposed POMDP-IR the
        best prediction; zeros when there is none, or when predictions are maximised jointly)."""
        if self._rho_vectors is not None:
            return (B @ self._rho_vectors.T).max(axis=-1)
        if self._rho is None:
            return self.zeros(B.shape[:-1])
        return np.asarray(self._rho.value(B), dtype=float)

    def predictions(self, B) -> np.ndarray:
        """Σ_s b(s) R(s, a_p) for every prediction a_p, shape (n, P) (a POMDP-IR only)."""
        return B @ self._pred

    def terminal_values(self, B) -> np.ndarray:
        """V_0 at each belief (the kernel's; V_0 = ρ is this view's ρ, the best prediction of a
        POMDP-IR however its predictions are maximised)."""
        if self.terminal != "rho":
            return self.compiled.terminal_values(B)
        if self.joint is not None:
            return self.predictions(B).max(axis=-1)
        return self.rho(B)

    def immediate(self, B, rhoB, action) -> np.ndarray:
        """r(b, a) = ρ(b) + Σ_s b(s) R[s, a] at each belief."""
        R = self.compiled.kernel(action)[2]
        return rhoB if R is None else rhoB + B @ R

    # actions -------------------------------------------------------------------------------
    def kernel(self, action):
        """(T, O, R column or None) of an action (a sensor tuple, or an action index)."""
        return self.compiled.kernel(action)

    def normalize_action(self, action):
        """A policy's action as (dynamics key, prediction index or None); raises ValueError when it
        is not feasible. A POMDP-IR's policy returns pairs (normal action, prediction index)."""
        pred = None
        if self.is_ir:
            try:
                action, pred = action
                pred = int(pred)
            except (TypeError, ValueError):
                raise ValueError(f"policy returned {action!r}; a POMDP-IR policy returns "
                                 "(normal action, prediction index)") from None
            P = self._pred.shape[1]
            if not 0 <= pred < P:
                raise ValueError(f"prediction action: expected an index in [0, {P}), found {pred}")
        k = self.compiled
        if self.is_ap:
            try:
                key = tuple(sorted(set(int(e) for e in action)))
            except TypeError:
                raise ValueError(f"policy returned {action!r}; expected a set of element indices") from None
            if not k.is_feasible(key):
                raise ValueError(f"policy returned {key}, which is not a feasible action of the model")
            return key, pred
        if isinstance(action, (int, np.integer)) and 0 <= int(action) < k.n_actions:
            return int(action), pred
        names = getattr(self.model, "actions", None)
        if isinstance(action, str) and isinstance(names, (list, tuple)) and action in names:
            return list(names).index(action), pred
        raise ValueError(f"policy returned {action!r}; expected an action index in [0, {k.n_actions})")

    def mask_action(self, mask: int):
        """The action key of a subset bitmask, or None when the subset has no kernel."""
        elements = tuple(i for i in range(self.n_elements) if (mask >> i) & 1)
        if self.is_ap:
            if sum(1 for e in elements if e >= self.compiled.n_sensors) > 1:
                return None
            return elements
        return elements[0] if len(elements) == 1 else None

    def mask_feasible(self, mask: int) -> bool:
        key = self.mask_action(mask)
        if key is None:
            return False
        return self.compiled.is_feasible(key) if self.is_ap else True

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
    """max_a Q(b, a) over the columns, and the first column tied with it (:mod:`apverify.conventions`).

    The value is the maximum itself; the tie tolerance only decides which column is named."""
    arg = first_max(Q, axis=1)
    return Q.max(axis=1), arg


class GreedyMaximizer:
    """Algorithm 1 of the paper over the columns of a Q matrix, vectorised over beliefs.

    From Y = ∅, ``steps`` times add the element e ∉ Y of largest marginal gain
    Δ(e | Y) = Q(b, Y ∪ {e}) − Q(b, Y); values Q(b, Y ∪ {e}) within
    ``tie_tol · max(1, max_𝔞 |Q(b, 𝔞)|)`` of the largest count as ties and go to the lowest element
    index (the rule of :mod:`apverify.conventions`, ``tie_tol = TIE_RTOL``; 0 in exact mode). The loop
    is :func:`apverify.maximize.greedy_chain`, the elements it may add
    :func:`apverify.conventions.admissible_elements`. Sensor models:
    ``steps = K`` and every step adds a sensor, so the result has exactly K sensors also when
    ``budget_mode == "at_most"`` (the paper's algorithm never stops early, and never returns ∅
    for K ≥ 1). Mobile-robot models (Section 6.4): the partition matroid "at most K sensors, at
    most one movement", ``steps = K + 1``; a set without a movement uses the model's
    ``default_movement``.

    ``actions`` lists the subsets whose Q the algorithm may consult (∅ included), in column
    order; ``masks`` their bitmasks.
    """

    def __init__(self, view: ModelView, tie_tol: float = TIE_RTOL):
        m = view.compiled
        if not view.is_ap:
            raise ValueError("greedy maximisation needs a sensor-selection model (sets of sensors)")
        self.n_elements = m.n_elements
        self.n_sensors, self.budget = m.n_sensors, m.budget
        self.has_movements = m.has_movements
        self.steps = greedy_rank(m.budget, m.has_movements)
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
        """Greedy values Q(b, 𝔞^G) and the columns of 𝔞^G, for each row of ``Q``
        (:func:`apverify.maximize.greedy_chain` over the columns, at the scale max_𝔞 |Q(b, 𝔞)|)."""
        n = len(Q)
        rows = np.arange(n)
        exact = Q.dtype == object
        ties = TieRule(0.0 if exact else self.tie_tol)
        scale = None if exact else np.abs(Q).max(axis=1)[:, None]

        last = len(self._sorted) - 1
        bits = np.int64(1) << np.arange(self.n_elements, dtype=np.int64)

        def value(rr, ee, st):        # the whole grid: a set that is no candidate reads a column it discards
            Y = st.masks[:, None] | bits[None, :]
            return Q[rr, self._order[np.minimum(np.searchsorted(self._sorted, Y), last)]]

        N = self.n_sensors
        n_sens, moved = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=bool)

        def admissible(st):           # the counts of the sets, kept up to date from the last step
            if st.step:
                e = st.order[:, st.step - 1]
                n_sens[:] += (e >= 0) & (e < N)
                moved[:] |= e >= N
            return admissible_elements(st.chosen, N, self.budget, n_sens, moved)

        st = greedy_chain(value, n, self.n_elements, self.steps, admissible=admissible, ties=ties,
                          scale=scale, dtype=Q.dtype, dense=True)
        cols = self.column(st.masks)
        return Q[rows, cols], cols


@dataclass
class Level:
    """Distinct beliefs after ``d`` decisions and their expansion under each action."""

    B: np.ndarray
    rho: np.ndarray
    children: list = field(default_factory=list)       # per action: (index into next level, probs)
    terminal_next: list | None = None                  # deepest level: E_z V_0(b^{a,z}) per action
    v0: np.ndarray | None = None                       # V_0 at B, once needed


#: Floats of one block of posteriors scored at the deepest level (rows of B × readings × states):
#: the last level is valued block by block, never held whole (``random:readings=100000`` would
#: need 894 GiB at once), and the deadline is polled between blocks.
TERMINAL_BLOCK_FLOATS = 1 << 22


def _expected_terminal(view: ModelView, B, T, O, cache=None) -> np.ndarray:
    B = np.asarray(B)
    rows = max(1, TERMINAL_BLOCK_FLOATS // max(1, O.shape[1] * view.n_states))
    if len(B) <= rows:
        post, probs = bayes_update(B, T, O, cache)
        vals = view.terminal_values(post.reshape(-1, view.n_states)).reshape(probs.shape)
        return (probs * vals).sum(axis=1)
    out = []
    for i in range(0, len(B), rows):     # cache holds B T for the whole B: each block recomputes its own
        resources.poll("the belief tree's deepest level", f"{i:,} of {len(B):,} beliefs scored")
        post, probs = bayes_update(B[i:i + rows], T, O, None)
        vals = view.terminal_values(post.reshape(-1, view.n_states)).reshape(probs.shape)
        out.append((probs * vals).sum(axis=1))
    return np.concatenate(out)


def _expected_terminals(view: ModelView, parts) -> list:
    """E_z V_0(b^{a,z}) for each (beliefs, action) of ``parts``. Exact views value each distinct
    posterior once (Fraction arithmetic costs far more than finding duplicates); float views value
    the posteriors directly."""
    shared = len({id(B) for B, _ in parts}) == 1
    cache = {} if shared else None
    if not view.exact:
        out = []
        for i, (B, a) in enumerate(parts):
            resources.poll("the belief tree's deepest level", f"{i} of {len(parts)} actions scored")
            out.append(_expected_terminal(view, B, *view.kernel(a)[:2], cache))
        return out
    posts, layout = [], []
    for B, a in parts:
        resources.poll("the belief tree's deepest level (exact)")
        post, probs = bayes_update(B, *view.kernel(a)[:2], cache)
        live = (probs > 0).astype(bool)
        posts.append(post[live])
        layout.append((live, probs))
    kids, inv = view.unique(np.concatenate(posts)) if posts else (None, None)
    v0 = view.terminal_values(kids) if kids is not None and len(kids) else view.zeros(0)
    out, off = [], 0
    for live, probs in layout:
        cnt = int(live.sum())
        vals = view.zeros(probs.shape)
        vals[live] = v0[inv[off:off + cnt]]
        off += cnt
        out.append((probs * vals).sum(axis=1))
    return out


def _expand(view: ModelView, B, actions, max_nodes: int, depth: int = 0):
    """Children of every belief under every action, deduplicated (:meth:`apverify.kernel.Kernel.expand`).

    Raises :class:`TreeTooLarge` with ``depth`` = the levels that fit (horizons up to ``depth``
    need no larger level: the deepest level is valued on the fly)."""
    return view.compiled.expand(B, actions, max_nodes=max_nodes, unique=view.unique, depth=depth,
                                poll=resources.poll, max_bytes=resources.current().max_memory)


def build_levels(view: ModelView, roots, depth: int, actions, max_nodes: int = DEFAULT_MAX_NODES) -> list[Level]:
    """Levels ``0..depth-1`` of the belief tree below ``roots`` under ``actions``."""
    levels: list[Level] = []
    B = roots
    for d in range(depth):
        L = Level(B=B, rho=view.rho(B))
        if d < depth - 1:
            B, L.children = _expand(view, B, actions, max_nodes, d + 1)
        elif not view.zero_terminal:
            L.terminal_next = _expected_terminals(view, [(B, a) for a in actions])
        levels.append(L)
    return levels


def _continuation(probs, idx, V) -> np.ndarray:
    return (probs * V[idx]).sum(axis=1) if len(V) else probs.sum(axis=1) * 0


def _joint(view: ModelView, B, Q) -> np.ndarray:
    """Q over A_n × A_p (normal-major) from Q over A_n: Q(b, ⟨a_n, a_p⟩) = Q(b, a_n) + Σ_s b(s) R(s, a_p)."""
    pr = view.predictions(B)
    return (Q[:, :, None] + pr[:, None, :]).reshape(len(B), -1)


def backward(view: ModelView, levels: list[Level], t: int, actions, maximizer, roots=None):
    """V_t at the beliefs of level 0 of ``levels`` (built to a depth >= t).

    Returns ``(V, Q, choice)``: V_t at level 0, the matrix Q_t(b, a) over ``actions`` at level
    0 (over A_n × A_p for a POMDP-IR maximised jointly) and the maximising column (``Q`` and
    ``choice`` are None for t = 0).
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
            if k % 64 == 0:
                resources.poll(f"the belief tree's backup at level {d}", f"levels {t - 1}..{d + 1} backed up")
            r = view.immediate(L.B, L.rho, a)
            if d < t - 1:
                cont = _continuation(*L.children[k][::-1], V)
            elif view.zero_terminal:
                cont = None
            elif t == depth:
                cont = L.terminal_next[k]
            else:
                nxt = levels[t]
                if nxt.v0 is None:
                    nxt.v0 = view.terminal_values(nxt.B)
                cont = _continuation(*L.children[k][::-1], nxt.v0)
            cols.append(r if cont is None else r + view.discount * cont)
        Q = np.stack(cols, axis=1)
        if view.joint is not None:
            Q = _joint(view, L.B, Q)
        V, choice = maximizer(Q)
    return V, Q, choice


# -- policies ------------------------------------------------------------------------------------

def _policy_level(view, B, togo, policy, hist, roots, depth, record):
    """The policy's actions at a level, grouped: {(dynamics key, prediction): rows}, and r(b, π(b))."""
    if policy.uses_history:
        raw = policy.batch(B, togo, hist)
    else:
        raw = policy.batch(B, togo)
    groups: dict = {}
    for i, a in enumerate(raw):
        groups.setdefault(view.normalize_action(a), []).append(i)
    if record is not None:
        record.extend(Decision(int(roots[i]), depth, B[i], hist[i], raw[i]) for i in range(len(B)))
    rhoB = view.rho(B)
    r = view.zeros(len(B))
    for (key, pred), rows in groups.items():
        rows = np.array(rows)
        r[rows] = view.immediate(B[rows], rhoB[rows], key)
        if pred is not None:
            r[rows] = r[rows] + view.predictions(B[rows])[:, pred]
    return groups, r


def _policy_tree(view, roots, depth: int, policy, togo, max_nodes: int, merge: bool, record):
    """Levels 0..depth-1 of the tree the policy visits (``togo(d)`` the steps to go at depth d)."""
    levels = []
    B = roots
    hist = [()] * len(roots)
    root = np.arange(len(roots))
    for d in range(depth):
        resources.poll(f"the policy tree: level {d}", f"{d} level(s) built")
        groups, r = _policy_level(view, B, togo(d), policy, hist, root, d, record)
        entry = {"B": B, "r": r}
        if d == depth - 1:
            cont = view.zeros(len(B))
            if not view.zero_terminal:
                rows_of = [np.array(rows) for rows in groups.values()]
                conts = _expected_terminals(view, [(B[rows], key) for (key, _), rows in zip(groups, rows_of)])
                for rows, c in zip(rows_of, conts):
                    cont[rows] = c
            entry["cont"] = cont
        else:
            keys = [key for key, _ in groups]
            rows_of = [np.array(rows) for rows in groups.values()]
            B, kids = view.compiled.expand(B, keys, rows=rows_of, max_nodes=max_nodes,
                                         unique=view.unique if merge else None, what="policy tree",
                                         depth=d + 1, stop_early=False, poll=resources.poll,
                                         max_bytes=resources.current().max_memory)
            if not merge:
                nh, nroot = [], []
                for key, rows, (idx, _) in zip(keys, rows_of, kids):
                    p_idx, z_idx = np.nonzero(idx >= 0)
                    nh.extend(hist[rows[i]] + ((key, int(z)),) for i, z in zip(p_idx, z_idx))
                    nroot.append(root[rows[p_idx]])
                hist, root = nh, np.concatenate(nroot)
            entry["kids"] = [(rows, idx, probs) for rows, (idx, probs) in zip(rows_of, kids)]
        levels.append(entry)
    return levels


def _policy_backward(view, levels, t: int):
    """V^π_t at level 0 of a policy tree built to a depth >= t."""
    V = None
    for d in range(t - 1, -1, -1):
        e = levels[d]
        if d == len(levels) - 1:
            cont = e["cont"]
        else:
            nxt = V if d < t - 1 else view.terminal_values(levels[d + 1]["B"])
            cont = view.zeros(len(e["B"]))
            for rows, idx, probs in e["kids"]:
                cont[rows] = _continuation(probs, idx, nxt)
        V = e["r"] + view.discount * cont
    return V


def policy_values(view: ModelView, roots, horizons, policy, max_nodes: int = DEFAULT_MAX_NODES,
                  record: list | None = None) -> dict:
    """V^π_t at each root for every t of ``horizons``: ``{t: values}``.

    V^π_k(b) = r(b, π(b, k)) + γ Σ_z Pr(z | b, π(b, k)) V^π_{k-1}(b^{π(b,k), z}), V^π_0 = V_0, where
    π(b, k) is ``policy.action(b, k, history)`` (:class:`apverify.policy.Policy`). Nodes with equal
    beliefs are merged unless the policy reads the history or ``record`` is given (it receives a
    :class:`~apverify.policy.Decision` per node visited). A policy that does not read t is
    evaluated for every horizon on one tree; one that does gets one tree per horizon (t at the
    root).
    """
    hs = sorted(set(int(t) for t in horizons))
    out = {}
    merge = not policy.uses_history and record is None
    if 0 in hs:
        out[0] = view.terminal_values(roots)
    rest = [t for t in hs if t > 0]
    if not rest:
        return out
    if policy.uses_t:
        for t in rest:
            levels = _policy_tree(view, roots, t, policy, lambda d, t=t: t - d, max_nodes, merge, record)
            out[t] = _policy_backward(view, levels, t)
    else:
        H = rest[-1]
        levels = _policy_tree(view, roots, H, policy, lambda d: None, max_nodes, merge, record)
        for t in rest:
            out[t] = _policy_backward(view, levels, t)
    return out
