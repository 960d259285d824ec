r"""Exact finite-horizon value iteration on α-vectors, with incremental pruning.

For a POMDP with state reward R and an optional PWLC belief reward ρ(b) = max_k b·γ_k, the
optimal value function is PWLC at every horizon (Sondik 1971):

.. math::

    V_t(b) = \max_{α ∈ Γ_t} b·α, \qquad
    Γ_t = \operatorname{prune} \bigcup_{a} Γ^a_t, \qquad
    Γ^a_t = \{R_a\} ⊕ Γ_ρ ⊕ \bigoplus_z Γ^{a,z}_t,

    Γ^{a,z}_t = \{ γ\, T_a \operatorname{diag}(O_a[:, z])\, α : α ∈ Γ_{t-1} \},
    \qquad α^{a,z}(s) = γ \sum_{s'} T[a, s, s'] O[a, s', z] α(s').

The cross-sum with Γ_ρ is the ρPOMDP backup of the paper's Section 3.1 (equivalently, the
POMDP-IR reduction of Section 4: one prediction action per vector of Γ_ρ). Γ_0 = Γ_ρ for
``terminal="rho"`` (the paper) and {0} for ``terminal="zero"`` (pomdp-solve); the default is
"rho" when the model has a belief reward, else "zero", as in :mod:`solvers.tree`.

Incremental pruning (Cassandra, Littman & Zhang 1997), as pomdp-solve's ``-method incprune``:
Γ^a is built as prune(… prune(prune(({R_a} ⊕ Γ_ρ) ⊕ Γ^{a,z_1}) ⊕ Γ^{a,z_2}) …), and
Γ_t = prune(∪_a Γ^a), at an absolute ε (by default from the model's own precision,
:func:`model_epsilon`: 1e-9, pomdp-solve's ``-epsilon``, for a model whose rows are exact). Each
cross-sum acc ⊕ prune(Γ^{a,z}) of at least ``RR_MIN_PAIRS`` pairs is pruned by restricted-region
LPs (:func:`solvers.prune.prune_cross_sum`, pomdp-solve's ``-inc_prune restricted_region``: one
LP per pair over the intersection of its two vectors' regions, |acc| + |Γ^{a,z}| − 2 constraints,
an order-free decision), smaller ones and the projections by Lark's filter
(:func:`solvers.prune.prune`); the final union is Lark's filter re-checked so that every
surviving vector has δ > ε against the others (:func:`solvers.prune.union.prune_union`, seeded by each
vector's witness in its own Γ^a where no vector best at the previous epoch's witnesses beats it
there). Beliefs seed each filter (a vector
best at a belief is kept without an LP): the witnesses of the two sets of a cross-sum, and
those the same (action, stage) had in the previous epoch (``memo``), which is where most of the
next epoch's vectors are best.

Any model :func:`apverify.kernel.compile_model` reads is solved in its flat form
(:meth:`~apverify.kernel.Kernel.flat_arrays`: a sensor-selection model has one action per feasible
set, the form of :meth:`ActivePerceptionPOMDP.to_pomdp`); the actions of the returned vectors are
the model's own (sensor tuples, action indices).

States that leave alike (the same rows T[a, s, :], rewards, Γρ and V_0 entries: *twins*,
:mod:`solvers.state_lumping`) have equal entries in every backed-up vector, so the backups run on
one entry per class of twins and prune in that many dimensions (aloha-10max: 30 states, 10
classes); the returned vectors have every state's entry.

Negative entropy is not PWLC: it is
refused — approximate it with a tangent set (:class:`apverify.rewards.PWLCReward`) first.
"""

from __future__ import annotations

import math
import time

import numpy as np

from apverify import resources
from apverify.errors import Interrupted, UsageError
from apverify.horizon import bind, missing_horizon
from apverify.kernel import compile_model
from apverify.results import AlphaVectorPolicy, SolveResult
from solvers.prune import DEFAULT_EPSILON, _upper_hull, prune, prune_cross_sum
from solvers.prune.union import prune_union
from solvers.state_lumping import twin_classes

__all__ = ["ExactVISolver", "backup", "project", "cross_sum", "model_epsilon", "row_precision",
           "perturbation_bound"]

#: How each cross-sum acc ⊕ prune(Γ^{a,z}) is pruned: "restricted" (one LP per pair over the
#: intersection of the two vectors' regions, :func:`solvers.prune.prune_cross_sum`) or "lark"
#: (Lark's filter on the whole cross-sum, :func:`solvers.prune.prune`).
CROSS_SUM_PRUNING = "restricted"
#: Run the backups on the classes of twin states (same rows T[a, s, :], R[s, :] and Γρ entries:
#: every backed-up vector is equal on them, :mod:`solvers.state_lumping`): aloha-10max 30 → 10.
LUMP_TWINS = True
#: How the union ∪_a Γ^a is pruned: "own-witness" (:func:`solvers.prune.union.prune_union`: seeded
#: by each vector's witness in its own Γ^a, restricted first to the witnesses no vector best at a
#: corner or at the previous epoch's witnesses beats) or "lark" (Lark's filter seeded at every
#: witness: an |∪Γ^a|² product).
UNION_PRUNING = "own-witness"
#: Cross-sums with fewer pairs than this go to Lark's filter: its cost per LP is lower there
#: (aloha H=3 at ε = 1e-6, CPU time, min of 2: all restricted 1.40 s, below 300 pairs Lark 0.91 s,
#: all Lark 0.87–0.99 s; its largest cross-sum has 396 pairs).
RR_MIN_PAIRS = 500


def project(Gamma, T, O, discount) -> np.ndarray:
    """Γ^{a,z} for every z at once: shape (Z, n, S), α^{a,z}(s) = γ Σ_s' T[s,s'] O[s',z] α(s')."""
    return discount * np.einsum("tu,uz,nu->znt", T, O, Gamma)


def cross_sum(A, B) -> np.ndarray:
    """A ⊕ B = {α + β : α ∈ A, β ∈ B}, shape (|A|·|B|, S), A-major."""
    return (A[:, None, :] + B[None, :, :]).reshape(-1, A.shape[1])


def _rho_vectors(kernel):
    """Γρ of the compiled model as float vectors, None without a belief reward; a ρ that is not
    PWLC is refused."""
    rho = kernel.belief_reward
    if kernel.rho_vectors is None and rho is not None:
        raise UsageError(f"exact value iteration needs a PWLC reward; {type(rho).__name__} is not "
                         "piecewise-linear (negative entropy has infinitely many tangents): approximate "
                         "it with a tangent set (a PWLCReward, e.g. from apverify tangents) first")
    return None if kernel.rho_vectors is None else np.asarray(kernel.rho_vectors, float)


#: Rows whose sum is within ``ROW_FLOAT_ULPS`` ulps per entry of 1 count as exact (float rounding
#: of a sum of S entries, e.g. 4x3's rows off by 1.1e-16).
ROW_FLOAT_ULPS = 8


def row_precision(M) -> tuple[float, float]:
    """(δ, q) of the rows M[..., :] of a stochastic array (T[a, s, :] or O[a, s', :]): δ = the
    largest |Σ row − 1| and q = the smallest nonzero one, the resolution the file's rows are written
    at (aloha's T: δ = 4e-6, q = 1e-6; its rows sum to 1 + k·1e-6, k ∈ {−4..3}). Sums within float
    rounding (``ROW_FLOAT_ULPS``·S ulps) count as exact; (0, 0) when every row is exact."""
    M = np.asarray(M, float)
    e = np.abs(M.sum(axis=-1) - 1.0).ravel()
    e = e[e > ROW_FLOAT_ULPS * M.shape[-1] * np.finfo(float).eps]
    # q to 3 significant digits: 1e-6, not the 9.99999999918e-07 of a float sum
    return (float(e.max()), float(f"{e.min():.3g}")) if e.size else (0.0, 0.0)


def perturbation_bound(kappa: float, r_max: float, rho_max: float, v0_max: float, discount: float,
                       horizon: int) -> float:
    r"""E_H: how far V_H of a model whose rows are off by κ (in L1) can be from V_H of any stochastic
    model within κ of it, both from the same Γ_0 (``v0_max`` = ‖V_0‖∞) and the same rewards.

    With u_z = b T_a diag(O_{a,z}) (unnormalised posterior) and ũ_z from the perturbed rows,
    Σ_{s',z} |ũ_z − u_z| ≤ κ = (1+δ_T)(1+δ_O) − 1 for every belief (T-rows off by δ_T, O-rows by
    δ_O, all entries ≥ 0), so for the backup H V(b) = max_a [b·R_a + ρ(b) + γ Σ_z max_α u_z·α]:

    .. math::

        |\tilde H \tilde V - H V|_\infty \le γ κ \|V\|_\infty + γ (1+κ) \|\tilde V - V\|_\infty,
        \qquad \|V_t\|_\infty \le W_t = \max|R| + \max|Γ_ρ| + γ (1+κ) W_{t-1},

    and E_t = γ κ W_{t−1} + γ (1+κ) E_{t−1}, E_0 = 0: the per-step change γ·κ·‖V_{t−1}‖∞ of each
    backed-up vector, discounted and summed over the horizon. R is taken as written (its own
    rounding is not counted).
    """
    W, E = float(v0_max), 0.0
    for _ in range(int(horizon)):
        E = discount * kappa * W + discount * (1 + kappa) * E
        W = r_max + rho_max + discount * (1 + kappa) * W
    return E


def model_epsilon(T, O, R, discount, horizon: int, rho_vectors=None, terminal: str = "zero") -> float:
    r"""The default pruning margin ε of exact VI, from the model's own precision:

    .. math::

        ε = \max(10^{-9},\ \min(q,\ E_H)),

    with q the resolution of the rows (:func:`row_precision`: the smallest nonzero |Σ row − 1| of T
    and O) and E_H the bound of :func:`perturbation_bound` on how much the rows' error
    (κ = (1+δ_T)(1+δ_O) − 1, δ the largest row error) moves V_H, with max|R|, max|Γ_ρ|, γ and H.

    Argument: V_H of the file is determined only up to E_H (every stochastic model within the rows'
    error is as good a reading of the file), so two vectors whose advantage over each other is
    below E_H are not separated by the file, and pruning at ε ≤ E_H drops no vector the file
    determines. The default takes the smaller figure q (the file's own digit, ≤ δ ≤ E_H wherever
    the rows carry error), so that ε is also never above the precision the numbers are written
    at: aloha-10max (q = 1e-6, δ = 4e-6, max|R| = 9, γ = 0.999) gets ε = 1e-6 at H ≥ 2 (E_2 =
    3.6e-5); at ε = δ = 4e-6 its V_3(b0) moved by 2.3e-8 relative, at 1e-6 by 0 against
    pomdp-solve. A model with exact rows (q = 0, every generator, tiger, 4x3, shuttle) gets 1e-9,
    pomdp-solve's ``-epsilon``; so does H = 1 from V_0 = 0 (E_1 = 0: V_1 = max_a R_a exactly).
    """
    (delta_T, q_T), (delta_O, q_O) = row_precision(T), row_precision(O)
    qs = [x for x in (q_T, q_O) if x > 0]
    if not qs:
        return DEFAULT_EPSILON
    kappa = (1 + delta_T) * (1 + delta_O) - 1
    rho_max = 0.0 if rho_vectors is None else float(np.abs(rho_vectors).max())
    v0_max = rho_max if terminal == "rho" else 0.0
    E = perturbation_bound(kappa, float(np.abs(R).max()), rho_max, v0_max, float(discount), horizon)
    return max(DEFAULT_EPSILON, min(min(qs), E))


def backup(Gamma, T, O, R, discount, rho_vectors=None, epsilon=DEFAULT_EPSILON, stats=None,
           points=None, witnesses=None, memo=None, expand=None):
    """One exact backup by incremental pruning: (Γ_t vectors, index of each vector's action).

    ``points``: beliefs (e.g. the witnesses of Γ_{t-1}) whose best projected vectors are kept
    without an LP; ``witnesses``: a list that receives a belief where each vector of Γ_t is best;
    ``memo``: a dict carried from one backup to the next, holding the witnesses of each
    intermediate set (action, stage): the previous epoch's witnesses seed the same stage (value
    functions change little between epochs, so most useful vectors are found without an LP).
    ``expand``: twin classes (:mod:`solvers.state_lumping`): ``T`` is then (A, C, S) — the rows of
    one state per class — and ``Gamma``, R, Γρ and every vector have one entry per class;
    α[:, expand] is the vector over all S arriving states that the projection reads.
    """
    A, S, _ = T.shape
    Gp = Gamma if expand is None else Gamma[:, expand]      # over the arriving states (see iterate)
    base0 = np.zeros((1, S)) if rho_vectors is None else rho_vectors
    if S == 2:
        two = _backup2(Gp, T, O, R, discount, base0, epsilon, stats)
        if two is not None:
            V, acts = two
            keep = prune(V, epsilon, final_check=True, stats=stats, witnesses=witnesses)
            return V[keep], acts[keep]
    out_vecs, out_acts, found, own = [], [], [], []
    pool = None if points is None or len(points) == 0 else np.asarray(points, float)
    for a in range(A):
        w_acc: list = []
        acc = base0 + R[:, a][None]
        acc = acc[prune(acc, epsilon, stats=stats, witnesses=w_acc, points=pool)]
        live = np.flatnonzero(O[a].any(axis=0))            # observations possible under a
        proj = project(Gp, T[a], O[a][:, live], discount)
        for k, P in enumerate(proj):
            resources.poll(f"exact VI's backup (action {a} of {A})")
            w_p: list = []
            P = P[prune(P, epsilon, stats=stats, witnesses=w_p, points=pool)]
            X = cross_sum(acc, P)
            w_x: list = []
            seeds = [np.asarray(w_acc + w_p).reshape(-1, S)]
            if memo is not None and (a, k) in memo:
                seeds.append(memo[(a, k)])
            if CROSS_SUM_PRUNING == "restricted" and len(acc) * len(P) >= RR_MIN_PAIRS:
                keep = prune_cross_sum(acc, P, epsilon, stats=stats, witnesses=w_x, points=np.vstack(seeds))
            else:
                keep = prune(X, epsilon, stats=stats, witnesses=w_x, points=np.vstack(seeds))
            acc = X[keep]
            w_acc = w_x
            if memo is not None:
                memo[(a, k)] = np.asarray(w_x).reshape(-1, S)
        aligned = len(w_acc) == len(acc)           # a witness of each vector in its own Γ^a
        own.append(np.asarray(w_acc).reshape(-1, S) if aligned else None)
        if not aligned:
            found.extend(w_acc)
        out_vecs.append(acc)
        out_acts.append(np.full(len(acc), a))
    V = np.concatenate(out_vecs)
    acts = np.concatenate(out_acts)
    # beliefs where a vector of some Γ^a was best seed the union's filter (no LP for those)
    seeds = np.vstack([np.asarray(found).reshape(-1, S)] + ([] if pool is None else [pool]))
    if UNION_PRUNING == "own-witness":
        keep = prune_union(out_vecs, epsilon, own=own, stats=stats, witnesses=witnesses, points=seeds)
    else:
        seeds = np.vstack([seeds] + [w for w in own if w is not None])
        keep = prune(V, epsilon, final_check=True, stats=stats, witnesses=witnesses, points=seeds)
    return V[keep], acts[keep]


def _envelope2(V):
    """Two states: the vectors of V's upper envelope on x = b(s_1) ∈ [0, 1] (every line that is
    maximal somewhere there, touching ones included) in the order of x, and the breakpoints
    between consecutive ones; None if rounding leaves them out of order."""
    c, m = V[:, 0], V[:, 1] - V[:, 0]
    h = np.asarray(_upper_hull(c, m), dtype=np.intp)
    x = (c[h[:-1]] - c[h[1:]]) / (m[h[1:]] - m[h[:-1]])
    on = np.ones(len(h), bool)                  # pieces that meet (0, 1)
    on[:-1] &= x > 0
    on[1:] &= x < 1
    if not on.any():
        on[np.searchsorted(x, 0.5)] = True
    h = h[on]
    x = (c[h[:-1]] - c[h[1:]]) / (m[h[1:]] - m[h[:-1]])
    if len(x) and not (np.diff(x) >= 0).all():
        return None
    return V[h], x


def _cross2(A, xa, B, xb):
    """Two states: the pieces of the envelope of A ⊕ B from those of A and B (the envelope of a
    sum of two convex piecewise-linear functions on [0, 1] changes piece only at a breakpoint of
    one of them): one vector per interval between the merged breakpoints."""
    x = np.sort(np.concatenate([xa, xb]))       # np.union1d's floats, without its import of numpy.ma
    x = x[np.r_[True, x[1:] != x[:-1]]] if len(x) else x
    x = x[(x > 0) & (x < 1)]
    edges = np.r_[0.0, x, 1.0]
    mid = (edges[:-1] + edges[1:]) / 2
    return A[np.searchsorted(xa, mid)] + B[np.searchsorted(xb, mid)], x


def _backup2(Gamma, T, O, R, discount, base0, epsilon, stats):
    """Γ^a for every action of a two-state model, by merging envelopes instead of pruning each
    cross-sum (a superset of the useful vectors: the union is pruned by the caller); None if an
    envelope's breakpoints come out of order (the general path is used)."""
    A = T.shape[0]
    out_vecs, out_acts = [], []
    for a in range(A):
        env = _envelope2(base0 + R[:, a][None])
        if env is None:
            return None
        acc, xacc = env
        live = np.flatnonzero(O[a].any(axis=0))
        for P in project(Gamma, T[a], O[a][:, live], discount):
            env = _envelope2(P)
            if env is None:
                return None
            acc, xacc = _cross2(acc, xacc, *env)
        out_vecs.append(acc)
        out_acts.append(np.full(len(acc), a))
    return np.concatenate(out_vecs), np.concatenate(out_acts)


class _Pilot:
    """The first items of an ``iterate`` generator, kept (``done``) for the solve that follows;
    ``interrupted`` once a Ctrl-C ended them."""

    def __init__(self, gen):
        self.gen, self.done, self.interrupted = gen, [], False

    def __iter__(self):
        try:
            for item in self.gen:
                self.done.append(item)
                yield item
        except KeyboardInterrupt:
            self.interrupted = True


class ExactVISolver:
    """Exact finite-horizon value iteration with incremental pruning (restricted-region LPs on the
    cross-sums; LPs by a batched simplex, certified in float64, HiGHS (highspy) behind it).

    Parameters
    ----------
    horizon : int or None
        h; policies for t = 0..h are returned. None: the model gives it and V_0
        (:func:`apverify.horizon.fixhorizon`, the primary form); the parameters are the
        backward-compatible path, and ones that conflict with the wrapper's are refused.
    terminal : {"rho", "zero"}, α-vectors (m, S) or None
        Γ_0 = Γ_ρ or {0}; None: the wrapper's, else "rho" when the model has a belief reward, else "zero".
    epsilon : float or None
        Absolute margin δ (reward units) at or below which a vector is pruned; finite and >= 0
        (ValueError otherwise). ``apverify value/solve --epsilon`` sets it. None (the default): from
        the model's own precision at solve time, :func:`model_epsilon` (1e-9, pomdp-solve's
        ``-epsilon``, for exact rows; aloha-10max's rows, written to 1e-6, give 1e-6 — about what
        pomdp-solve's lp_solve tolerances prune in practice). The result's params carry
        ``epsilon`` and ``epsilon_source`` ("model precision" or "--epsilon").
    max_vectors : int
        Abort (RuntimeError) when an intermediate set grows beyond this.

    ``solve(model)`` returns a :class:`~apverify.results.SolveResult` whose ``policies[t]`` is
    an :class:`~apverify.results.AlphaVectorPolicy` representing V_t exactly (up to ε), with
    the action of each vector (None at t = 0); ``stats`` has vector counts, LP counts and
    timings per horizon.
    """

    name = "exact-vi"

    def __init__(self, horizon: int | None = None, terminal: str | None = None,
                 epsilon: float | None = None, max_vectors: int = 200_000):
        if epsilon is not None and (isinstance(epsilon, bool)
                                    or not isinstance(epsilon, (int, float, np.integer, np.floating))
                                    or not math.isfinite(epsilon) or epsilon < 0):
            raise ValueError(f"epsilon: expected a finite number >= 0, found {epsilon!r}")
        self.horizon = horizon
        self.terminal = terminal
        self.epsilon = None if epsilon is None else float(epsilon)
        self.max_vectors = max_vectors

    def _setup(self, model):
        """(the compiled model, Γρ or None): the terminal convention resolved by the kernel."""
        missing_horizon(self.horizon)
        kernel = compile_model(model, self.terminal, views=True)
        return kernel, _rho_vectors(kernel)

    def margin(self, model, horizon: int | None = None) -> tuple[float, str]:
        """(ε, its source) for a solve of ``model`` to ``horizon`` (default: the solver's):
        ``epsilon`` if given ("--epsilon"), else :func:`model_epsilon` ("model precision")."""
        bound = bind(self, model)                # fixhorizon(model, h, terminal): the wrapper's h and V_0
        if bound is not None:
            return bound[0].margin(bound[1], horizon)
        if self.epsilon is not None:
            return self.epsilon, "--epsilon"
        kernel, rho = self._setup(model)
        return self._margin(kernel, rho, self.horizon if horizon is None else horizon)

    def _margin(self, kernel, rho, h, flat=None):
        if self.epsilon is not None:
            return self.epsilon, "--epsilon"
        T, O, R, discount, _ = kernel.flat_arrays() if flat is None else flat
        return model_epsilon(T, O, R, discount, h, rho, kernel.terminal), "model precision"

    def iterate(self, model, horizon: int | None = None):
        """Yield ``(t, AlphaVectorPolicy V_t, stats_t)`` for t = 0, 1, ... up to ``horizon``.

        Lets a caller (a benchmark with a time budget) stop between horizons.
        """
        bound = bind(self, model)
        if bound is not None:
            yield from bound[0].iterate(bound[1], horizon)
            return
        kernel, rho = self._setup(model)
        h = self.horizon if horizon is None else horizon
        flat = kernel.flat_arrays()
        T, O, R, discount, labels = flat
        eps, _ = self._margin(kernel, rho, h, flat)
        Gamma = np.asarray(kernel.terminal_vectors(), float)       # Γ_0: Γρ, {0} or the caller's vectors
        expand = None
        if LUMP_TWINS:                           # states that leave alike: one entry per class
            both = Gamma if rho is None else np.vstack([rho, Gamma])   # twins agree on Γρ and on V_0
            classes, reps = twin_classes(T, R, both)
            if 2 < len(reps) < T.shape[1]:
                expand, T, R = classes, T[:, reps, :], R[reps]
                rho = None if rho is None else rho[:, reps]
                Gamma = Gamma[:, reps]
        Gamma = Gamma[prune(Gamma, eps, final_check=True)]
        full = (lambda G: G.copy()) if expand is None else (lambda G: G[:, expand])
        yield 0, AlphaVectorPolicy(full(Gamma), [None] * len(Gamma), horizon=0), {"lps": 0, "time_s": 0.0}
        found: list = []
        memo: dict = {}
        for t in range(1, h + 1):
            resources.poll(f"exact VI step {t} of {h}", f"V_0..V_{t - 1} ({len(Gamma)} vectors at t = {t - 1})")
            t0 = time.perf_counter()
            st: dict = {}
            new_found: list = []
            Gamma, acts = backup(Gamma, T, O, R, discount, rho, eps, st, points=found,
                                 witnesses=new_found, memo=memo, expand=expand)
            found = new_found
            if len(Gamma) > self.max_vectors:
                raise RuntimeError(f"exact VI: {len(Gamma)} vectors at t={t} (max_vectors={self.max_vectors})")
            st["time_s"] = time.perf_counter() - t0
            st.setdefault("lps", 0)
            yield t, AlphaVectorPolicy(full(Gamma) if expand is not None else Gamma,
                                       [labels[int(a)] for a in acts], horizon=t), st

    def start(self, model):
        """``iterate(model)`` begun ahead of :meth:`solve`, for an estimate that runs the first
        horizons (the pilot of :func:`apverify.resources.exact_vi_request`): returns a callable whose
        iterable yields those items and keeps them, so that the next ``solve(model)`` of this same
        model continues where the pilot stopped instead of solving its horizons again. A Ctrl-C
        during the pilot ends it (its ``interrupted`` is then True) and is raised again by ``solve``
        once the completed horizons are in, as in a solve without a pilot."""
        pilot = _Pilot(self.iterate(model))
        self._begun = (model, pilot)
        return lambda: pilot

    def _steps(self, model):
        """The items of ``iterate(model)``: those a pilot took (:meth:`start`), then the rest."""
        begun, self._begun = getattr(self, "_begun", None), None
        self._pilot_s = 0.0
        if begun is None or begun[0] is not model:
            yield from self.iterate(model)
            return
        pilot = begun[1]
        self._pilot_s = float(sum(st["time_s"] for _, _, st in pilot.done))
        yield from pilot.done
        if pilot.interrupted:
            raise KeyboardInterrupt
        yield from pilot.gen

    def solve(self, model) -> SolveResult:
        """V_0..V_h. A Ctrl-C raises :class:`apverify.errors.Interrupted` (a KeyboardInterrupt)
        whose ``partial`` holds V_0..V_t of the horizons completed."""
        bound = bind(self, model)
        if bound is not None:
            return bound[0].solve(bound[1])
        kernel, rho = self._setup(model)
        terminal = kernel.terminal
        margin = self._margin(kernel, rho, self.horizon)
        start = time.perf_counter()
        policies, stats = [], {"vectors": [], "lps": [], "lp_fallbacks": [], "lp_failures": [], "lp_exact": [],
                               "time_s": []}
        try:
            for t, pol, st in self._steps(model):
                row = {"vectors": len(pol), "lps": st["lps"], "lp_fallbacks": st.get("lp_fallbacks", 0),
                       "lp_failures": st.get("lp_failures", 0), "lp_exact": st.get("lp_exact", 0),
                       "time_s": st["time_s"]}
                for k, v in row.items():
                    stats[k].append(v)
                policies.append(pol)
        except KeyboardInterrupt:
            n = min(len(policies), *(len(v) for v in stats.values()))
            if n == 0:
                raise
            stats = {k: v[:n] for k, v in stats.items()}
            stats.update(total_time_s=time.perf_counter() - start + self._pilot_s, pilot_time_s=self._pilot_s,
                         interrupted=True)
            partial = self._result(policies[:n], stats, terminal, n - 1, margin)
            raise Interrupted(partial, int(self.horizon)) from None
        # the horizons a pilot solved (start) are counted: they are part of this solve
        stats["total_time_s"] = time.perf_counter() - start + self._pilot_s
        stats["pilot_time_s"] = self._pilot_s
        return self._result(policies, stats, terminal, int(self.horizon), margin)

    def _result(self, policies, stats, terminal, horizon: int, margin) -> SolveResult:
        params = {"horizon": horizon, "terminal": terminal, "epsilon": margin[0], "epsilon_source": margin[1],
                  "pruning": "incremental", "cross_sums": CROSS_SUM_PRUNING, "rr_min_pairs": RR_MIN_PAIRS,
                  "lp": "batched-simplex+highspy+exact-rational"}
        if horizon != int(self.horizon):
            params["requested_horizon"] = int(self.horizon)
        return SolveResult(solver=self.name, params=params, policies=policies, stats=stats, seed=None)

    def __repr__(self) -> str:
        return f"ExactVISolver(horizon={self.horizon}, terminal={self.terminal!r})"
