r"""Certified value bounds for finite horizons: L_t ≤ V_t ≤ U_t where the exhaustive tree cannot go.

For a belief b and t decisions to go, :class:`BoundsEngine` returns intervals that contain

* :math:`V^*_t(b)` (``kind="optimal"``, the paper's eq. ``boe``),
* :math:`V^G_t(b)` (``kind="greedy"``, the paper's :math:`\mathfrak B^G` recursion: Algorithm 1 in
  every backup, ties to the lowest index within :data:`apverify.conventions.TIE_RTOL`, exactly as
  :mod:`solvers.tree` decides them), and
* :math:`V^\pi_t(b)` of a given policy (``kind="policy"``),

and the Q values :math:`Q_t(b, \mathfrak a) = \rho(b) + \gamma \sum_{\mathbf z} \Pr(\mathbf z \mid b,
\mathfrak a)\, V_{t-1}(b^{\mathfrak a, \mathbf z})` of any sensor set 𝔞 (feasible or not) for each of
the three. Both terminal conventions (V_0 = ρ, V_0 = 0) are supported.

The argument, in three parts (each bound is sound on its own; intersections of sound intervals
are sound):

1. **Exact expansion near the root.** Up to ``depth`` decisions below the belief, the Bellman
   recursion is evaluated as written, with intervals in place of numbers: for V*,
   :math:`[\max_{\mathfrak a} L_Q, \max_{\mathfrak a} U_Q]` over every feasible set (max is monotone);
   for V^π the policy's own action; for V^G the greedy choice is decided from the intervals when they
   separate the candidates, and otherwise *every* candidate the intervals cannot exclude is followed:
   e is excluded only when :math:`U_Q(Y{+}e) < \max_j L_Q(Y{+}j) - \tau`, τ the tie band at its widest
   (TIE_RTOL times the largest |Q| possible), so e cannot be the best nor within the band of it. No
   candidate is excluded by its index: the interval then holds for Algorithm 1 under the tree's tie
   rule (lowest index within the band), under exact ties (lowest index among equal values) and for
   an implementation whose rounding decides near-ties. The interval is the hull over the followed
   branches, merged by the set chosen so far. If more than ``max_paths`` branches remain, the node falls back to part 2,
   which holds for every policy.
2. **Frontier, every policy (lower).** With an action-independent transition T (sensor
   selection) and a convex ρ (−H, PWLC), the posterior is a martingale, :math:`\mathbb E[b_k] = bT^k`
   whatever the policy selects, so by Jensen :math:`\mathbb E\,\rho(b_k) \ge \rho(bT^k)` and

   .. math:: V^\pi_t(b) \ \ge\ W_t(b) = \sum_{k=0}^{n_t-1} \gamma^k \rho(bT^k)

   (:math:`n_t` = t + 1 rewards with V_0 = ρ, t with V_0 = 0) for *every* π — V^G and V* included.
   Otherwise (movements, a state reward, a ρ not known convex) each future reward is bounded below
   by the minimum of ρ (and of R) over the simplex.
   At t = 1 the frontier is not bounded but computed when it is cheap: the last decision (whose
   children are terminal, V_0 known exactly) is expanded whatever the depth when its children —
   one per reading for V^π, one greedy pass for V^G, Σ_𝔞 |Z_𝔞| for V* — fit in a quarter of the
   node budget left.
3. **Frontier, V* (upper).** Every future reward is at most :math:`\max_\Delta \rho` (attained at a
   vertex for a convex ρ), so :math:`V^*_t(b) \le \rho(b) + \sum_{k \ge 1}\gamma^k \max\rho`; and
   :math:`V^*_t` is convex (a max of convex functions, by induction from a convex ρ), so
   :math:`V^*_t(b) \le \sum_s b(s)\, \bar V_t(e_s)` with :math:`\bar V_t(e_s)` an upper bound at the
   vertices (the corner interpolation of HSVI's upper bound, Smith & Simmons 2004; Fehr et al. 2018
   for ρPOMDPs), computed by this engine with one exact level above the vertices' own bounds.
   Every V^π and V^G is at most V*, so the same upper bound holds for them.

4. **Information (−H with conditionally independent sensors).** With
   :math:`\rho = -H + c`, :math:`\mathbb E\,\rho(b_k) = c - H(bT^k) + I(s_k; \mathbf z_{1:k})` for every
   policy (the marginal of :math:`s_k` does not depend on the sensors). By the chain rule, data
   processing (:math:`\mathbf z_j` depends on :math:`s_k` only through :math:`s_j`, given the past)
   and the subadditivity of mutual information over readings that are independent given the state,
   :math:`I(s_k; \mathbf z_{1:k}) \le \min\big(H(bT^k),\ \mathrm{top}_K(bT) + (k-1)\,C_K\big)`, with
   :math:`\mathrm{top}_K(p)` the sum of the K largest :math:`I_p(s; z_i)` and :math:`C_K` the sum of the K
   largest channel capacities (each bounded above by :func:`capacity_upper_bound`): an upper
   bound of every V^π, so of V*. Below: V* is at least the value of "the K most informative
   sensors at bT, then none" (a feasible policy); V^G selects exactly min(K, N) sensors, so its
   first step gains at least the K-th smallest :math:`I_{bT}(s; z_i)` (monotonicity of information).

5. **Symmetry.** When the model has transposition automorphisms (:mod:`solvers.symmetry`: sensor
   pairs (e f) with a state transposition under which T, every O_i, ρ = −H + c, V_0 and the
   feasible sets are unchanged, all checked exactly), V*_t and Q*_t are invariant under them and so
   is the set of values V^G can take over tie rules (the hull bounded in part 1). The expansion
   then (a) maps each belief of V* and V^G to its canonical image (masses sorted within a state
   component), (b) computes Q at a belief for one set per orbit of the automorphisms that fix it
   (the count of sensors of the set in each class), and (c) merges greedy branches by the orbit of
   the set chosen so far. No number is changed, only reused where it is provably equal; V^π of a
   given policy is never reduced (a policy need not be symmetric). On the static ring every
   camera is interchangeable with every other at the beliefs that give their cells one mass, so
   the tree of distinct (canonical) beliefs is small: thm5 on ``ring:cells=20,k=3,stay=1.0`` is
   exact to h = 5 for V* and V^G.

**Complete.** A refinement is *complete* when every leaf it reached is terminal (V_0, exact) or the
exact last level, and no greedy node kept branches of different values (a tie that the intervals
cannot resolve and no automorphism explains: the hull over tie rules is then a real width); only
then are its widths the rounding allowances below (``Bounds.complete``, which the checks decide
like the tree). It is never inferred from the depth alone.

**Rounding.** All arithmetic is float64. A value at a node is a sum of at most ``S + |Z| + 4``
products of numbers of magnitude ≤ ``scale`` (the largest |reward| times the number of rewards), so
its rounding error is below :math:`\gamma_m \cdot scale` with :math:`\gamma_m = m u/(1 - m u)`,
u = 2⁻⁵³ (Higham, *Accuracy and Stability of Numerical Algorithms*, §3.1). Each node widens its
interval by 16 times that bound (the factor covers the logarithms in ρ and the posterior's own
rounding, each a few ulps), so the widths carry the arithmetic's error; beliefs are merged only
when bit-identical.

Cost: a level of the expansion holds the distinct beliefs reached; V* expands every feasible set
(counted and walked in blocks, never listed at once), V^G about N·K candidate sets per followed
branch, V^π one. ``max_nodes`` bounds the beliefs created per refinement (:class:`BoundsTooLarge`), and
``deadline`` (a ``time.monotonic()`` value) stops refinement: :meth:`BoundsEngine.refine` returns the
tightest intervals completed so far (anytime).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from apverify import resources
from apverify.conventions import TIE_RTOL
from apverify.errors import ResourceLimitExceeded, UsageError
from apverify.kernel import Kernel, compile_model, readings_sum
from solvers.symmetry import SensorSymmetry, masks_of, set_of

__all__ = ["BoundsEngine", "BoundsTooLarge", "Bounds", "KINDS", "reward_range"]

KINDS = ("optimal", "greedy", "policy")
_U = 2.0 ** -53


class BoundsTooLarge(ResourceLimitExceeded):
    """The expansion needs more belief nodes than ``max_nodes`` (or time ran out before depth 1)."""


class _Stop(Exception):
    """Internal: the node budget or the deadline was reached inside one refinement."""


@dataclass
class Bounds:
    """Intervals ``lower ≤ value ≤ upper`` (arrays of one shape) and how they were obtained."""

    lower: np.ndarray
    upper: np.ndarray
    depth: int
    nodes: int
    complete: bool = True
    notes: list = field(default_factory=list)
    interrupted: bool = False

    @property
    def width(self) -> np.ndarray:
        return self.upper - self.lower


def reward_range(rho, n_states: int) -> tuple[float, float, bool]:
    """``(min, max, convex)`` of a belief reward over the simplex (None → (0, 0, True)).

    −H + c: [c − log|S|, c], convex. PWLC ρ = max_i α_i·b: max at a vertex, min by a linear
    program, convex. Other rewards: refused (their range over the simplex is not known here)."""
    from apverify.rewards import NegativeEntropy, PWLCReward

    if rho is None:
        return 0.0, 0.0, True
    if isinstance(rho, NegativeEntropy):
        return rho.offset - math.log(n_states), rho.offset, True
    if isinstance(rho, PWLCReward) or getattr(rho, "is_pwlc", False):
        from scipy.optimize import linprog

        V = np.asarray(rho.vectors, float)
        m, S = V.shape
        A = np.hstack([V, -np.ones((m, 1))])
        res = linprog(np.r_[np.zeros(S), 1.0], A_ub=A, b_ub=np.zeros(m), A_eq=np.r_[np.ones(S), 0.0][None],
                      b_eq=[1.0], bounds=[(0, None)] * S + [(None, None)], method="highs")
        lo = float(res.fun) if res.success else float(V.min())
        # the LP's answer is within its feasibility tolerance: widen it by that much times the scale
        lo -= 1e-7 * (1.0 + float(np.abs(V).max()))
        return lo, float(V.max()), True
    raise UsageError(f"bounds: the range of the belief reward {rho!r} over the simplex is not known; "
                     "use --solver tree")


def _entropy(P) -> np.ndarray:
    P = np.asarray(P, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return -np.where(P > 0, P * np.log(np.where(P > 0, P, 1.0)), 0.0).sum(axis=-1)


def sensor_information(P, O) -> np.ndarray:
    r"""I(s; z) under the prior rows of ``P[n, S]`` for one sensor ``O[s, z]``: H(PO) − Σ_s P(s) H(O_s)."""
    return _entropy(P @ O) - P @ _entropy(O)


def capacity_upper_bound(O, iterations: int = 200) -> float:
    r"""An upper bound of the capacity :math:`C = \max_p I_p(s; z)` of the channel ``O[s, z]``.

    For every output distribution r, :math:`C \le \max_s D(O_s \,\|\, r)` (the minimax form of
    the capacity, Csiszár & Körner, Thm. 8.1 / Gallager 1968, Thm. 4.5.1); r is taken from
    Blahut–Arimoto iterations, which makes the bound close to C, and the bound holds whatever r is."""
    O = np.asarray(O, float)
    S = O.shape[0]
    q = np.full(S, 1.0 / S)

    def div(r):
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(O > 0, O * (np.log(np.where(O > 0, O, 1.0)) - np.log(np.where(r > 0, r, 1.0))[None, :]), 0.0)
        bad = (O > 0) & (r[None, :] <= 0)
        d = t.sum(axis=1)
        d[bad.any(axis=1)] = np.inf
        return d

    for _ in range(iterations):
        d = div(q @ O)
        d = np.where(np.isfinite(d), d, 0.0)
        q = q * np.exp(d - d.max())
        q /= q.sum()
    bound = float(div(q @ O).max())
    return bound * (1 + 1e-9) + 1e-12


class BoundsEngine:
    """Sound intervals for V*, V^G, V^π and Q (module docstring: the argument).

    Parameters
    ----------
    model : a model satisfying :class:`apverify.model.Model`
    terminal : {"rho", "zero"} or None
        V_0 (:func:`apverify.conventions.resolve_terminal`).
    tie_tol : float
        Greedy's tie tolerance, relative (the tree's, :data:`apverify.conventions.TIE_RTOL`).
    max_nodes : int
        Beliefs (posteriors) created per refinement before it stops; a refinement of which not even
        depth 1 fits raises :class:`BoundsTooLarge`.
    max_paths : int or None
        Greedy branches (distinct sets) followed per belief before the node falls back to the
        frontier bounds; None (default): no cap — merged branches are at most C(N, k) after k
        steps, and the node budget bounds the work.
    deadline : float, optional
        ``time.monotonic()`` after which refinement stops.
    max_memory : float, optional
        Bytes (``--max-memory``): the beliefs of one refinement are kept to 40 % of it (2 GB at most).
    symmetry : bool
        Reuse values across the model's transposition automorphisms (part 5 of the module
        docstring; :mod:`solvers.symmetry`). False: every belief and set is computed.
    """

    def __init__(self, model, *, terminal=None, tie_tol: float = TIE_RTOL, max_nodes: int = 3_000_000,
                 max_paths: int | None = None, deadline: float | None = None, max_memory: float | None = None,
                 symmetry: bool = True):
        self.kernel: Kernel = compile_model(model, terminal)
        k = self.kernel
        if k.has_movements:
            raise UsageError("bounds: mobile-robot models (movement actions) are not supported by the bounds "
                             "engine yet; use method=tree")
        self.S = k.n_states
        self.gamma = k.discount
        self.rho_min, self.rho_max, self.rho_convex = reward_range(k.rho_fn, self.S)
        if k.R is not None:
            self.r_min, self.r_max = float(k.R.min()), float(k.R.max())
        else:
            self.r_min = self.r_max = 0.0
        self.tie_tol = float(tie_tol)
        # about six live copies of each belief (posteriors, products, the merge): keep the beliefs of one
        # refinement under ~2 GB (a policy's own temporaries are bounded by evaluating it in chunks)
        mem = 2e9 if max_memory is None else min(2e9, 0.4 * float(max_memory))
        self.max_nodes = int(max(1, min(max_nodes, mem / (48.0 * max(self.S, 1)))))
        self.max_paths = None if max_paths is None else int(max_paths)
        self.deadline = deadline
        self.nodes = 0
        self._node_cap = self.max_nodes
        self._corner: dict = {}
        self._policy = None
        self._raw_policy = None
        self.greedy_fallbacks = 0
        #: whether the refinement under way used a frontier bound at t ≥ 1 (not exact to the horizon)
        self._inexact = False
        #: part 5: the model's transposition automorphisms (None: none, or ``symmetry=False``)
        self.symmetry = SensorSymmetry.of(k) if symmetry else None
        mag = max(abs(self.rho_min), abs(self.rho_max)) + max(abs(self.r_min), abs(self.r_max))
        self._mag = mag
        self._sensors = self._information_sensors()
        if self._sensors is not None:
            caps = sorted(capacity_upper_bound(o) for o in self._sensors)
            self._cap_K = float(sum(caps[len(caps) - min(k.budget, len(caps)):])) if k.budget else 0.0

    def _information_sensors(self):
        """The sensors' matrices when part 4's information bounds apply (−H + c, conditionally
        independent factored sensors whose rows sum to 1 within 1e-12, no movements), else None."""
        from apverify.rewards import NegativeEntropy

        k, m = self.kernel, self.kernel.base
        if not (isinstance(k.rho_fn, NegativeEntropy) and k.is_sensor_model and k.R is None
                and not k.has_movements and getattr(m, "joint_observation", None) is None):
            return None
        sensors = getattr(m, "sensors", None)
        if not sensors:
            return None
        Os = [np.asarray(o, float) for o in sensors]
        if any(float(np.abs(o.sum(axis=1) - 1).max()) > 1e-12 for o in Os):
            return None
        return Os

    # ----------------------------------------------------------------------------- helpers
    def _scale(self, t: int) -> float:
        """An upper bound of |V_t| and |Q_t| (every reward ≤ the largest magnitude)."""
        return self._mag * sum(self.gamma ** j for j in range(self.kernel.n_rewards(t))) + 1.0

    def _margin(self, t: int, n_terms: int) -> float:
        m = self.S + n_terms + 4
        return 16.0 * (m * _U / (1.0 - m * _U)) * self._scale(t)

    def _tick(self, n: int) -> None:
        self.nodes += int(n)
        if self.nodes > self._node_cap:
            raise _Stop("nodes")
        if self.deadline is not None and time.monotonic() > self.deadline:
            raise _Stop("time")
        resources.poll("the bounds engine")        # --max-seconds: a hard stop, past the anytime budget

    @staticmethod
    def _unique(B):
        B = np.asarray(B, float) + 0.0
        if len(B) <= 1:
            return B, np.zeros(len(B), dtype=np.intp)
        u, inv = np.unique(B, axis=0, return_inverse=True)
        return u, inv.reshape(-1)

    def _children_per_belief(self) -> int:
        """Σ_𝔞 |Z_𝔞| over the feasible actions (the children of one belief under V*), computed once."""
        if getattr(self, "_cpb", None) is None:
            k = self.kernel
            if k.is_sensor_model:
                self._cpb = readings_sum(self._sensor_sizes(), k.budget, k.sizes)
            else:
                self._cpb = int(k.n_actions * np.asarray(k.base.O).shape[2])
        return self._cpb

    def _sensor_sizes(self) -> list:
        """The number of readings of each sensor (from its observation matrix: any protocol model)."""
        k = self.kernel
        return [int(k.observation((i,)).shape[1]) for i in range(k.n_sensors)]

    def _greedy_children_per_belief(self) -> int:
        """Σ_{j<K} (N − j)·z^(j+1): the children of one belief under one unbranched greedy pass."""
        k = self.kernel
        z = max(self._sensor_sizes(), default=1)
        return int(sum((k.n_sensors - j) * z ** (j + 1) for j in range(min(k.budget, k.n_sensors))))

    # ----------------------------------------------------------------------------- frontier
    def frontier(self, B, t: int, kind: str = "policy") -> tuple[np.ndarray, np.ndarray]:
        """``(L, U)``: L ≤ V^π_t for every policy π (for ``kind="optimal"``: L ≤ V*_t, which may use
        one informative step), U ≥ V*_t (parts 2–4 of the module docstring)."""
        k = self.kernel
        B = np.asarray(B, float)
        if t == 0:
            v = k.terminal_values(B)
            return v, v.copy()
        n = k.n_rewards(t)
        rho0 = k.rho(B)
        g = self.gamma
        if k.R is not None:
            r_now = B @ k.R
            lo0, hi0 = rho0 + r_now.min(axis=1), rho0 + r_now.max(axis=1)
        else:
            lo0 = hi0 = rho0
        future_hi = sum(g ** j for j in range(1, n)) * (self.rho_max + self.r_max)
        U = hi0 + future_hi
        if self.rho_convex and k.action_independent_transition and k.R is None:
            L = rho0.copy()
            preds = []
            P = B
            T = k.transition(())
            for j in range(1, n):
                resources.poll("the bounds engine's frontier")
                P = P @ T
                preds.append(P)
                L = L + g ** j * k.rho(P)
            if self._sensors is not None and n > 1:
                U = np.minimum(U, self._information_upper(B, rho0, preds, n))
                if kind == "optimal":
                    L = np.maximum(L, self._one_informative_step(B, rho0, preds, n))
                elif kind == "greedy":
                    L = L + g * self._kth_smallest_information(preds[0])
        else:
            L = lo0 + sum(g ** j for j in range(1, n)) * (self.rho_min + self.r_min)
        if self.rho_convex and k.R is None:
            c = self._corner.get(t)
            if c is not None:
                U = np.minimum(U, B @ c)
        mg = self._margin(t, n * self.S)
        return L - mg, U + mg

    def _top_information(self, P1):
        """Σ of the K largest I(s'; z_i) at the predictions ``P1`` and the K sensors attaining it."""
        I = np.stack([sensor_information(P1, o) for o in self._sensors], axis=1)
        K = min(self.kernel.budget, I.shape[1])
        if K == 0:
            return np.zeros(len(P1)), np.zeros((len(P1), 0), dtype=np.intp)
        top = np.argsort(-I, axis=1, kind="stable")[:, :K]
        return np.take_along_axis(I, top, axis=1).sum(axis=1), np.sort(top, axis=1)

    def _kth_smallest_information(self, P1):
        r"""Part 4 (lower, V^G): greedy ends with exactly min(K, N) sensors, and
        :math:`I(s'; \mathbf z_{\mathfrak a}) \ge \max_{i \in \mathfrak a} I(s'; z_i)` for every set, so its
        first step gains at least the K-th smallest single-sensor information at bT over the blind
        prediction (the later steps keep Jensen's bound)."""
        I = np.stack([sensor_information(P1, o) for o in self._sensors], axis=1)
        K = min(self.kernel.budget, I.shape[1])
        if K == 0:
            return np.zeros(len(P1))
        return np.maximum(np.sort(I, axis=1)[:, K - 1], 0.0)

    def _information_upper(self, B, rho0, preds, n):
        r"""Part 4 (upper): :math:`\mathbb E\,\rho(b_k) = c - H(bT^k) + I(s_k; \mathbf z_{1:k})` and
        :math:`I(s_k; \mathbf z_{1:k}) \le \min(H(bT^k),\ \mathrm{top}_K(bT) + (k-1) C_K)`."""
        c = self.kernel.rho_fn.offset
        top, _ = self._top_information(preds[0])
        U = rho0.copy()
        g = self.gamma
        for j, P in enumerate(preds, start=1):
            H = _entropy(P)
            info = np.minimum(H, top + (j - 1) * self._cap_K)
            U = U + g ** j * (c - H + info)
        # each information term is a difference of sums of ≤ S·|Z| logarithms: widen by their rounding
        return U + 64 * (self.S + 8) * _U * (1 + abs(c) + math.log(max(self.S, 2))) * n

    def _one_informative_step(self, B, rho0, preds, n):
        """Part 4 (lower, V* only): the value of the policy "the K most informative sensors at bT,
        then none" — a policy over feasible sets, so at most V*."""
        k = self.kernel
        if k.budget_mode == "exactly" and k.budget > k.n_sensors:
            return np.full(len(B), -np.inf)
        _, top = self._top_information(preds[0])
        g = self.gamma
        out = np.full(len(B), -np.inf)
        T = k.transition(())
        keys = [tuple(int(e) for e in row) for row in top]
        groups: dict = {}
        for i, key in enumerate(keys):
            groups.setdefault(key, []).append(i)
        for key, rows in groups.items():
            if not self.kernel.base.is_feasible(key):
                continue
            rows = np.asarray(rows, dtype=np.intp)
            resources.poll("the bounds engine's informative step")
            post, probs = k.update(B[rows], key)
            val = rho0[rows].copy()
            P = post
            for j in range(1, n):
                resources.poll("the bounds engine's informative step")
                if j > 1:
                    P = P @ T
                val = val + g ** j * (probs * k.rho(P)).sum(axis=1)
            out[rows] = val
        return out

    def corner_bounds(self, t_max: int) -> None:
        """Upper bounds of V*_t at the vertices for t = 1..t_max (part 3), bottom-up."""
        if not (self.rho_convex and self.kernel.R is None):
            return
        eye = np.eye(self.S)
        for t in range(1, t_max + 1):
            if t in self._corner:
                continue
            self.nodes = 0
            try:
                _, U = self._value(eye, t, "optimal", 1)
            except _Stop:
                return
            self._corner[t] = U

    # ----------------------------------------------------------------------------- recursion
    def _value(self, B, t: int, kind: str, depth: int) -> tuple[np.ndarray, np.ndarray]:
        if t == 0 or len(B) == 0:
            return self.frontier(B, t, kind)          # V_0: exact
        if depth <= 0:
            # the last decision of V^G or V^π is expanded whatever the depth: its children are terminal,
            # so it costs one greedy pass (about N·K sets) per belief and makes the frontier exact there
            if t != 1:
                return self._inexact_frontier(B, t, kind)
            share = (self._node_cap - self.nodes) / 4
            if self.symmetry is None or kind == "policy":
                per = {"optimal": self._children_per_belief, "greedy": self._greedy_children_per_belief,
                       "policy": lambda: 1}[kind]()
                if len(B) * per > share:
                    return self._inexact_frontier(B, t, kind)
            # optional work, capped at a quarter of the budget left (with symmetry the count of children
            # is not known before): if it overruns, the frontier stands
            saved, cap = self.nodes, self._node_cap
            self._node_cap = int(self.nodes + share)
            try:
                return self._expand(B, t, kind, 1)
            except _Stop as stop:
                if str(stop) != "nodes":
                    raise
                self.nodes = saved
                return self._inexact_frontier(B, t, kind)
            finally:
                self._node_cap = cap
        return self._expand(B, t, kind, depth)

    def _inexact_frontier(self, B, t, kind):
        """The frontier bounds at t ≥ 1 (parts 2–4): the refinement is then not exact to the horizon."""
        self._inexact = True
        return self.frontier(B, t, kind)

    def _expand(self, B, t: int, kind: str, depth: int) -> tuple[np.ndarray, np.ndarray]:
        if self.symmetry is not None and kind != "policy":
            B = self.symmetry.canonical_beliefs(B)      # part 5: V* and the V^G hull are invariant
        U_, inv = self._unique(B)
        self._tick(0)
        if kind == "optimal":
            L, U = self._optimal(U_, t, depth)
        elif kind == "greedy":
            L, U = self._greedy(U_, t, depth)
        else:
            L, U = self._follow_policy(U_, t, depth)
        return L[inv], U[inv]

    def _q_groups(self, B, groups, t: int, kind: str, depth: int):
        """Q intervals for ``groups`` = [(sensor set or action, rows of B)]: a list of (L, U) arrays."""
        k = self.kernel
        g = self.gamma
        rhoB = k.rho(B)
        parts, meta = [], []
        total = 0
        for action, rows in groups:
            # the budget is charged before the posteriors exist, so a refused level costs nothing
            self._tick(len(rows) * k.observation(action).shape[1])
            post, probs = k.update(B[rows], action)
            keep = probs > 0
            ri, zi = np.nonzero(keep)
            parts.append(post[ri, zi])
            meta.append((action, rows, probs, ri, zi, probs.shape[1]))
            total += len(ri)
        kids = np.concatenate(parts) if parts else np.zeros((0, self.S))
        Lc, Uc = self._value(kids, t - 1, kind, depth - 1)
        out, off = [], 0
        for action, rows, probs, ri, zi, Z in meta:
            m = len(ri)
            EL = np.zeros(len(rows))
            EU = np.zeros(len(rows))
            w = probs[ri, zi]
            np.add.at(EL, ri, w * Lc[off:off + m])
            np.add.at(EU, ri, w * Uc[off:off + m])
            off += m
            r = rhoB[rows]
            if k.R is not None:
                r = r + B[rows] @ k.R[:, int(action)]
            mg = self._margin(t, Z)
            out.append((r + g * EL - mg, r + g * EU + mg))
        return out

    def _optimal(self, B, t, depth):
        n = len(B)
        L = np.full(n, -np.inf)
        U = np.full(n, -np.inf)
        if self.symmetry is not None:
            return self._optimal_orbits(B, t, depth, L, U)
        rows = np.arange(n)
        for block in self.kernel.feasible_blocks(block=512):
            for (lq, uq) in self._q_groups(B, [(a, rows) for a in block], t, "optimal", depth):
                np.maximum(L, lq, out=L)
                np.maximum(U, uq, out=U)
        return L, U

    def _orbit_groups(self, lab, pos, rows, masks):
        """Part 5: the distinct (canonical set, belief) pairs of ``(rows[p], masks[p])`` as Q groups
        ``[(set, rows)]`` (the classes ``lab, pos`` of every belief), and for each pair p the index of
        its (set, belief) in the groups' concatenation."""
        canon = self.symmetry.canonical_masks(lab, pos, rows, masks)
        key = np.stack([canon, np.asarray(rows, dtype=np.int64)], axis=1)
        uniq, inv = np.unique(key, axis=0, return_inverse=True)
        um, first = np.unique(uniq[:, 0], return_index=True)
        ends = list(first[1:]) + [len(uniq)]
        N = self.kernel.n_sensors
        groups = [(set_of(m, N), uniq[a:b, 1].astype(np.intp)) for m, a, b in zip(um.tolist(), first, ends)]
        return groups, inv.reshape(-1)

    def _feasible_masks(self) -> np.ndarray:
        """Bit masks of every feasible sensor set (computed once; symmetry needs N ≤ 62)."""
        if getattr(self, "_fmasks", None) is None:
            self._fmasks = np.concatenate([masks_of(b) for b in self.kernel.feasible_blocks(block=4096)])
        return self._fmasks

    def _optimal_orbits(self, B, t, depth, L, U):
        """V* over one set per orbit of the automorphisms that fix each belief (part 5)."""
        n, k = len(B), self.kernel
        chunk = max(1, 2 ** 22 // max(1, len(self._feasible_masks()) * k.n_sensors))
        for lo in range(0, n, chunk):
            rows_c = np.arange(lo, min(n, lo + chunk))
            lab, pos = self.symmetry.classes(B[rows_c])
            mk = self._feasible_masks()
            groups, _ = self._orbit_groups(lab, pos, np.repeat(np.arange(len(rows_c)), len(mk)),
                                           np.tile(mk, len(rows_c)))
            groups = [(a, rows_c[r]) for a, r in groups]
            for (a, rows), (lq, uq) in zip(groups, self._q_groups(B, groups, t, "optimal", depth)):
                L[rows] = np.maximum(L[rows], lq)
                U[rows] = np.maximum(U[rows], uq)
        return L, U

    def _greedy(self, B, t, depth):
        """Algorithm 1 on Q^G intervals, following every candidate the intervals cannot exclude.

        A branch is the set Y chosen so far (greedy's next step depends on Y, not on the order in
        which it was built), so branches are merged by (belief, Y): at most C(N, k) after k steps."""
        k = self.kernel
        n, N = len(B), k.n_sensors
        steps = min(k.budget, N)
        if steps == 0:
            (lq, uq), = self._q_groups(B, [((), np.arange(n))], t, "greedy", depth)
            return lq, uq
        if N > 62:
            raise UsageError(f"bounds: greedy over {N} sensors (at most 62 here)")
        tau_hi = self.tie_tol * max(1.0, self._scale(t))
        bits = np.int64(1) << np.arange(N, dtype=np.int64)
        prow = np.arange(n, dtype=np.intp)
        pmask = np.zeros(n, dtype=np.int64)
        pL = pU = None
        fallback = np.zeros(n, bool)
        sym = self.symmetry
        if sym is not None:
            lab, pos = sym.classes(B)
        for _ in range(steps):
            free = (pmask[:, None] & bits[None, :]) == 0
            pi, pe = np.nonzero(free)
            rows, masks = prow[pi], pmask[pi] | bits[pe]
            if sym is not None:
                # part 5: a set and its image under an automorphism fixing b have one Q and one future
                masks = sym.canonical_masks(lab, pos, rows, masks)
            # one Q computation per distinct (belief, set), grouped by set
            key = np.stack([masks, rows], axis=1)
            uniq, inv = np.unique(key, axis=0, return_inverse=True)
            inv = inv.reshape(-1)
            um, start_idx = np.unique(uniq[:, 0], return_index=True)
            bounds_ = list(start_idx) + [len(uniq)]
            groups = []
            for j, m in enumerate(um.tolist()):
                action = tuple(e for e in range(N) if (m >> e) & 1)
                groups.append((action, uniq[bounds_[j]:bounds_[j + 1], 1].astype(np.intp)))
            res = self._q_groups(B, groups, t, "greedy", depth)
            uL = np.concatenate([r[0] for r in res])
            uU = np.concatenate([r[1] for r in res])
            qL, qU = uL[inv], uU[inv]
            n_paths = len(prow)
            bestL = np.full(n_paths, -np.inf)
            maxU = np.full(n_paths, -np.inf)
            np.maximum.at(bestL, pi, qL)
            np.maximum.at(maxU, pi, qU)
            # every candidate that some tie rule within the band could pick (module docstring)
            possible = qU >= bestL[pi] - tau_hi
            sel = np.nonzero(possible)[0]
            # merge branches that reached the same set
            nk = np.stack([rows[sel], masks[sel]], axis=1)
            _, first = np.unique(nk, axis=0, return_index=True)
            sel = sel[np.sort(first)]
            new_row = rows[sel]
            over = (np.bincount(new_row, minlength=n) > self.max_paths) if self.max_paths else np.zeros(n, bool)
            if over.any():
                fallback |= over
                keep = ~over[new_row]
                sel, new_row = sel[keep], new_row[keep]
            prow, pmask = new_row, masks[sel]
            pL, pU = qL[sel], qU[sel]
        L = np.full(n, np.inf)
        U = np.full(n, -np.inf)
        np.minimum.at(L, prow, pL)
        np.maximum.at(U, prow, pU)
        # branches with different values (a tie within the band that no automorphism explains): the
        # hull is the set of values V^G takes over tie rules, wider than any one branch's rounding, so
        # the interval is not "complete" (its width is not a rounding allowance)
        bw = np.zeros(n)
        np.maximum.at(bw, prow, pU - pL)
        if np.any(U - L > 2 * bw + self._margin(t, self.S)):
            self._inexact = True
        if fallback.any():
            self.greedy_fallbacks += int(fallback.sum())
            fL, fU = self._inexact_frontier(B[fallback], t, "policy")
            L[fallback], U[fallback] = fL, fU
        return L, U

    def _follow_policy(self, B, t, depth):
        k = self.kernel
        pol = self._policy
        groups: dict = {}
        raw = self._raw_policy
        if hasattr(raw, "batch"):
            acts = []
            for i in range(0, len(B), 8192):      # chunks: a policy's own temporaries stay small
                try:
                    acts.extend(raw.batch(B[i:i + 8192], t, check=lambda: self._tick(0)))
                except TypeError:
                    acts.extend(raw.batch(B[i:i + 8192], t))
        else:
            acts = []
            for i, b in enumerate(B):
                acts.append(pol.action(b, t))
                if i % 256 == 255:
                    self._tick(0)
        for i, a in enumerate(acts):
            key = tuple(sorted(set(int(e) for e in a))) if k.is_sensor_model else int(a)
            if k.is_sensor_model and not self.kernel.base.is_feasible(key):
                raise UsageError(f"policy returned {key}, which is not a feasible action of the model")
            groups.setdefault(key, []).append(i)
        n = len(B)
        L, U = np.empty(n), np.empty(n)
        items = [(a, np.asarray(r, dtype=np.intp)) for a, r in groups.items()]
        for (a, rows), (lq, uq) in zip(items, self._q_groups(B, items, t, "policy", depth)):
            L[rows], U[rows] = lq, uq
        return L, U

    # ----------------------------------------------------------------------------- public
    def _set_policy(self, kind, policy):
        if kind not in KINDS:
            raise ValueError(f"kind: expected one of {', '.join(KINDS)}, found {kind!r}")
        if kind == "policy":
            from apverify.policy import as_policy

            if policy is None:
                raise ValueError("kind='policy' needs a policy")
            self._policy = as_policy(policy)
            self._raw_policy = policy
            if getattr(self._policy, "uses_history", False):
                raise UsageError("bounds: the policy reads the observation history; the bounds engine merges "
                                 "equal beliefs, so it evaluates belief-based policies only (use the tree)")
        if kind == "greedy" and not self.kernel.is_sensor_model:
            raise UsageError("bounds: greedy maximization needs an active-perception model (sets of sensors)")

    def _check_beliefs(self, B) -> np.ndarray:
        B = np.atleast_2d(np.asarray(B, float))
        if B.shape[1] != self.S or np.any(B < 0) or np.any(np.abs(B.sum(axis=1) - 1) > 1e-6):
            raise UsageError(f"beliefs: expected distributions over {self.S} states")
        return B

    def values_at_depth(self, B, t: int, kind: str = "optimal", depth: int = 1, policy=None):
        """``(L, U)`` of V_t at each belief with ``depth`` exact levels (raises ``_Stop``)."""
        self._set_policy(kind, policy)
        self._node_cap = self.max_nodes
        self.nodes = 0
        self._inexact = False
        return self._value(self._check_beliefs(B), t, kind, depth)

    def q_at_depth(self, B, t: int, sets, kind: str = "optimal", depth: int = 1, policy=None):
        """``(L, U)`` of shape (n, len(sets)): Q_t(b, 𝔞) for each sensor set 𝔞 of ``sets``."""
        self._set_policy(kind, policy)
        self._node_cap = self.max_nodes
        self.nodes = 0
        self._inexact = False
        B = self._check_beliefs(B)
        if t == 0:
            raise ValueError("Q_t needs t >= 1")
        rows = np.arange(len(B))
        if self.symmetry is not None and kind != "policy" and len(sets):
            # part 5: one computation per orbit of the sets under the automorphisms fixing each belief
            lab, pos = self.symmetry.classes(B)
            m = len(sets)
            groups, inv = self._orbit_groups(lab, pos, np.repeat(rows, m), np.tile(masks_of(sets), len(B)))
            res = self._q_groups(B, groups, t, kind, depth)
            lo = np.concatenate([r[0] for r in res])
            hi = np.concatenate([r[1] for r in res])
            return lo[inv].reshape(len(B), m), hi[inv].reshape(len(B), m)
        res = self._q_groups(B, [(tuple(a), rows) for a in sets], t, kind, depth)
        return np.stack([r[0] for r in res], axis=1), np.stack([r[1] for r in res], axis=1)

    def refine(self, fn, *, max_depth: int, progress=None, fallback=None) -> Bounds:
        """Run ``fn(depth) -> (L, U)`` for depth = 1, 2, … ≤ ``max_depth`` while the node budget and
        the deadline allow; return the intersection of the completed intervals (anytime).

        Raises :class:`BoundsTooLarge` when not even depth 1 completes."""
        best, depth_done, notes, interrupted, exact_done = None, 0, [], False, False
        prev_nodes = None
        for d in range(1, max(1, max_depth) + 1):
            t0 = time.monotonic()
            try:
                L, U = fn(d)
            except _Stop as stop:
                notes.append(f"depth {d} stopped ({'node budget' if str(stop) == 'nodes' else 'deadline'})")
                break
            except KeyboardInterrupt:
                notes.append(f"depth {d} interrupted (Ctrl-C); the intervals of depth {d - 1} stand")
                interrupted = True
                if best is None:
                    raise
                break
            secs = time.monotonic() - t0
            exact = not self._inexact
            L, U = np.asarray(L, float), np.asarray(U, float)
            if best is None:
                best = (L, U)
            else:
                best = (np.maximum(best[0], L), np.minimum(best[1], U))
            depth_done = d
            if progress is not None:
                progress(d, best)
            if exact:
                # every leaf was terminal (or the exact last level): the widths are rounding allowances
                exact_done = True
                break
            if d >= max_depth or float(np.max(best[1] - best[0], initial=0.0)) == 0.0:
                break
            # the next depth grows by about the same factor as this one did: skip it when that is
            # beyond the node budget or the time left (anytime: the completed intervals stand)
            if prev_nodes is None:          # no growth factor yet: try the next depth (the cap still holds)
                prev_nodes = max(self.nodes, 1)
                continue
            grow = self.nodes / prev_nodes
            nxt_nodes, nxt_secs = self.nodes * grow, secs * max(grow, 1.0)
            prev_nodes = max(self.nodes, 1)
            if nxt_nodes > self.max_nodes:
                notes.append(f"depth {d + 1} would expand about {nxt_nodes:.3g} beliefs (--max-nodes {self.max_nodes})")
                break
            if self.deadline is not None and time.monotonic() + nxt_secs > self.deadline:
                notes.append(f"depth {d + 1} would take about {nxt_secs:.3g} s, beyond the time budget")
                break
        if best is None and fallback is not None:
            # not even one exact level in the budget: the frontier bounds themselves (always sound, cheap)
            saved, self.deadline = self.deadline, None
            try:
                L, U = fallback()
            finally:
                self.deadline = saved
            best = (np.asarray(L, float), np.asarray(U, float))
            notes.append("no exact level completed in the budget: frontier bounds at the root")
        if best is None:
            raise BoundsTooLarge(f"bounds: not even one exact level fits in --max-nodes {self.max_nodes} "
                                 "or the time budget")
        # complete: one refinement reached a terminal value (or the exact last level) at every leaf,
        # so the widths are rounding allowances only; never inferred from the depth alone (a greedy
        # node may have fallen back to the frontier)
        return Bounds(best[0], best[1], depth_done, self.nodes, exact_done, notes, interrupted)

    def values(self, B, t: int, kind: str = "optimal", *, policy=None, max_depth: int | None = None,
               progress=None) -> Bounds:
        """Anytime intervals of V_t at ``B`` (iterative deepening, :meth:`refine`)."""
        self.corner_bounds(t)
        md = t if max_depth is None else min(t, max_depth)
        def root_frontier():
            self._set_policy(kind, policy)
            return self.frontier(self._check_beliefs(B), t, kind)

        return self.refine(lambda d: self.values_at_depth(B, t, kind, d, policy), max_depth=md, progress=progress,
                           fallback=root_frontier)

    def q_values(self, B, t: int, sets, kind: str = "optimal", *, policy=None, max_depth: int | None = None,
                 progress=None) -> Bounds:
        """Anytime intervals of Q_t(b, 𝔞) at ``B`` for each set of ``sets``."""
        self.corner_bounds(max(t - 1, 0))
        md = t if max_depth is None else min(t, max_depth)
        return self.refine(lambda d: self.q_at_depth(B, t, sets, kind, d, policy), max_depth=md, progress=progress)


class BoundsSolver:
    """``apverify value --solver bounds``: certified ``lower ≤ V_h(b) ≤ upper`` (:class:`BoundsEngine`).

    Parameters
    ----------
    horizon : int
    terminal : {"rho", "zero"} or None
    maximizer : {"exhaustive", "greedy"} or None
        V* (exhaustive, the default) or V^G (Algorithm 1 in every backup).
    budget_seconds : float
        Refinement stops after this long; the intervals completed so far are returned.
    max_nodes : int
    """

    def __init__(self, horizon: int | None = None, terminal=None, maximizer=None, budget_seconds: float = 60.0,
                 max_nodes: int = 3_000_000, max_memory: float | None = None):
        from apverify.conventions import check_horizon

        # None: the model gives h and V_0 (apverify.horizon.fixhorizon), read in interval()
        self.horizon = None if horizon is None else check_horizon(horizon)
        self.terminal = terminal
        if maximizer not in (None, "exhaustive", "greedy"):
            raise ValueError(f"maximizer: the bounds solver bounds V* (exhaustive) or V^G (greedy), found {maximizer!r}")
        self.maximizer = maximizer or "exhaustive"
        if not (isinstance(budget_seconds, (int, float)) and budget_seconds > 0):
            raise ValueError(f"budget_seconds: expected a number > 0, found {budget_seconds!r}")
        self.budget_seconds = float(budget_seconds)
        self.max_nodes = int(max_nodes)
        self.max_memory = max_memory

    def interval(self, model, belief, policy=None) -> dict:
        """``{"lower", "upper", "depth", "complete", "nodes", "kind", "terminal", "seconds"}`` at ``belief``
        (of V^π when ``policy`` is given)."""
        from apverify.horizon import missing_horizon, split

        t0 = time.monotonic()
        model, horizon, terminal = split(model, self.horizon, self.terminal)   # fixhorizon's h and V_0
        eng = BoundsEngine(model, terminal=terminal, max_nodes=self.max_nodes,
                           deadline=t0 + self.budget_seconds, max_memory=self.max_memory)
        kind = "policy" if policy is not None else ("greedy" if self.maximizer == "greedy" else "optimal")
        b = eng.values(np.asarray(belief, float)[None], missing_horizon(horizon), kind, policy=policy)
        return {"lower": float(b.lower[0]), "upper": float(b.upper[0]), "width": float(b.width[0]),
                "depth": b.depth, "complete": b.complete, "nodes": int(eng.nodes), "kind": kind,
                "value_of": {"optimal": "V*", "greedy": "V^G", "policy": "V^pi"}[kind], "terminal": eng.kernel.terminal,
                "seconds": round(time.monotonic() - t0, 3), "notes": b.notes}
