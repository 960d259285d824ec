r"""Point-based backups with a pluggable maximizer over sensor sets (paper Sections 3, 5, 6).

For a belief b, a candidate action 𝔞 (a sensor set, possibly with a movement) and the vectors
Γ_{t−1} (``DESIGN.md`` §5):

.. math::

    b' = b T_𝔞, \qquad u_𝐳 = b' ∘ O_𝔞[:, 𝐳], \qquad
    Q(b, 𝔞) = ρ̃(b) + γ \sum_𝐳 \max_{α ∈ Γ_{t−1}} u_𝐳 · α,

with ρ̃(b) = max_{α ∈ Γρ} b·α taken apart from the max over 𝔞 (*decomposed* maximization,
Section 5) or jointly, every pair (𝔞, a_p) as its own action with reward vector α^{a_p}
(*naive*: the future term is recomputed for every a_p). Both give the same values: fl(x + y) is
non-decreasing in x, so max_p fl(r_p + y) = fl(max_p r_p + y) bit for bit.

The winning vector of belief b (eq. ``pbvistep`` with the decomposition) is back-projected only
for the chosen 𝔞:

.. math:: α_b = α^ρ_{p^*} + γ\, T_𝔞 \sum_𝐳 O_𝔞[:, 𝐳] ∘ α_{𝐳}^*, \qquad
          α_𝐳^* = \arg\max_{α ∈ Γ_{t−1}} u_𝐳·α.

Maximizers are objects with one protocol, ``select(ctx) -> Selection``
(:mod:`solvers.backup_context`): :class:`Exhaustive` (every feasible action, enumerated in blocks
of candidates — one BLAS product per block over all beliefs — and refused with
:class:`apverify.errors.ResourceLimitExceeded` when its table of Q values would exceed
``max_floats``), :class:`~solvers.greedy_backup.Greedy` (Algorithm 1 / Section 6.4's partition
matroid, the posteriors of 𝔞 extended by one sensor's columns per step and reused across steps)
and :class:`~solvers.greedy_backup.LazyGreedy` (Minoux's lazy greedy, batched over beliefs). The
names ``"exhaustive"``, ``"greedy"``, ``"lazy"`` (the command line's ``--maximizer``) map to them
through :data:`MAXIMIZERS`. Sparse rows — posteriors with one non-zero entry (the state is
known: max_α u·α = u(s)·max_α α(s)) or none (probability 0) — skip the matrix product when
``sparse`` is on; this is generic (it applies to any model with deterministic readings) and is
used identically by every maximizer. Ties go to the lowest element index (greedy, lazy) or to
the first action of ``model.action_list()`` (exhaustive) among values within the relative tie
tolerance of the best (:func:`apverify.conventions.first_max`, one rule for every maximizer).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import numpy.ma  # noqa: F401  (np.unique imports it on first use, ~60 ms: at import time, not in a timed solve)

from apverify import maximize
from apverify.conventions import first_max
from apverify.errors import ResourceLimitExceeded
from solvers.backup_context import BackupContext, Maximizer, Selection
from solvers.backup_kernels import max_products, row_values
from solvers.backup_model import BackupModel
from solvers.greedy_backup import DirectPosteriors, FactoredPosteriors, Greedy, LazyGreedy

__all__ = ["MAXIMIZERS", "BackupModel", "BackupResult", "Exhaustive", "Greedy", "LazyGreedy",
           "as_maximizer", "maximizer_name", "pbvi_backup"]

#: The maximizers by their command-line name.
MAXIMIZERS = {"exhaustive": None, "greedy": Greedy, "lazy": LazyGreedy}   # "exhaustive" set below

#: Exhaustive's default limit on its table of Q values, |B| × candidates floats (1 GB).
EXHAUSTIVE_MAX_FLOATS = 1 << 27


def _exhaustive_future(bm: BackupModel, Bp, Gamma, M, stats, candidates=None) -> np.ndarray:
    """F[b, c] = Σ_𝐳 max_α u_𝐳·α for every candidate c (or the listed ones; others NaN)."""
    nB, nG = Bp.shape[1], Gamma.shape[0]
    F = np.full((nB, bm.n_candidates), np.nan)
    W = {}
    keep = None if candidates is None else np.zeros(bm.n_candidates, bool)
    if keep is not None:
        keep[np.asarray(candidates, np.intp)] = True
    for blk in bm.blocks():
        if keep is not None and not keep[blk.start:blk.start + blk.n].any():
            continue
        g = blk.group
        Fb = Bp[g] @ (M[:, None] * blk.single)
        if blk.D.shape[1]:
            if g not in W:
                W[g] = (Bp[g][:, None, :] * Gamma[None]).reshape(nB * nG, -1)
            vals = max_products(W[g], blk.D, nB, nG)
            Fb[:, blk.with_dense] += np.add.reduceat(vals, blk.dstarts, axis=1)
        F[:, blk.start:blk.start + blk.n] = Fb
        stats["dense_branches"] += nB * blk.D.shape[1]
        stats["branches"] += nB * int(blk.branches.sum())
        stats["candidate_evaluations"] += nB * blk.n
        stats["flops"] += 2.0 * nB * nG * bm.S * blk.D.shape[1]
    return F


def _exhaustive_posteriors(bm: BackupModel, Bp, choice):
    """Posteriors of the chosen candidates, rebuilt one sensor at a time (factored models)."""
    move, slots, _ = bm.unrank(choice)
    post = FactoredPosteriors(bm, Bp)
    if bm.M:
        post.set_move(move)
    for j in range(slots.shape[1]):
        post.extend(slots[:, j])
    return post


def _pomdp_groups(bm: BackupModel, Bp, choice):
    for a in np.unique(choice):
        idx = np.flatnonzero(choice == a)
        OT = bm.O[a].T
        U = Bp[a, idx][:, None, :] * OT[None]
        yield idx, U, np.broadcast_to(OT, U.shape), np.full(len(idx), a)


def unit_sums(Q: np.ndarray, units) -> np.ndarray:
    """Rows of Q summed over each unit (sorted unit ids), or Q itself without units."""
    if units is None:
        return Q
    return np.add.reduceat(Q, np.searchsorted(units, np.arange(units[-1] + 1)), axis=0)


class Exhaustive(maximize.Exhaustive):
    """The max over every feasible action (``model.action_list()`` order; ties to the first): the
    batched implementation of :class:`apverify.maximize.Exhaustive` (its tie rule, cost estimate and
    ``maximize`` over set-function tables; ``select(ctx)`` the backup's batched form).

    Candidates are compiled and evaluated block by block (:meth:`BackupModel.blocks`); the
    table of Q values, |B| × candidates floats, is refused with
    :class:`~apverify.errors.ResourceLimitExceeded` above ``max_floats`` before any work.
    ``candidates`` restricts the max to these action indices (for timing a subset).
    """

    name = "exhaustive"

    def __init__(self, max_floats: int | None = EXHAUSTIVE_MAX_FLOATS, candidates=None):
        self.max_floats = max_floats
        self.candidates = candidates

    def check(self, bm: BackupModel, n_beliefs: int) -> None:
        """Raise ResourceLimitExceeded when a backup at ``n_beliefs`` beliefs exceeds the limit."""
        need = n_beliefs * bm.n_candidates
        if self.max_floats is not None and need > self.max_floats:
            raise ResourceLimitExceeded(
                f"exhaustive maximizer: {bm.n_candidates} feasible actions x {n_beliefs} beliefs = "
                f"{need:.3g} Q values ({need * 8 / 2**30:.3g} GiB) exceed the limit of {self.max_floats:.3g}; "
                "use maximizer='greedy' or 'lazy' (no set list), or fewer beliefs")

    def select(self, ctx: BackupContext) -> Selection:
        bm, nB = ctx.bm, ctx.n_beliefs
        self.check(bm, nB)
        Q = ctx.q(slice(None), lambda: _exhaustive_future(bm, ctx.Bp, ctx.Gamma, ctx.M, ctx.stats,
                                                          self.candidates))
        if ctx.R_state is not None:
            Q = ctx.R_state + Q
        choice = first_max(unit_sums(Q, ctx.units), axis=1, rtol=ctx.rtol)
        if ctx.units is not None:
            choice = choice[ctx.units]
        rows_sparse = bm.sparse
        if not bm.active:
            groups = _pomdp_groups(bm, ctx.Bp, choice)
        elif bm.factored:
            post = _exhaustive_posteriors(bm, ctx.Bp, choice)
            groups, rows_sparse = post.groups(), post.rows_sparse
        else:
            post = DirectPosteriors(bm, ctx.Bp)
            acts = bm.actions(choice)
            post.sets = [a[: len(a) - (1 if bm.M else 0)] for a in acts]
            post.move = np.divmod(choice, bm.n_sets)[0] if bm.M else post.move
            groups = post.groups()
        uniq, inv = np.unique(choice, return_inverse=True)
        names = bm.actions(uniq)
        return Selection(groups, [names[j] for j in inv.reshape(-1)], choice, rows_sparse)

    def __repr__(self) -> str:
        return f"Exhaustive(max_floats={self.max_floats!r})"


MAXIMIZERS["exhaustive"] = Exhaustive


def as_maximizer(maximizer) -> Maximizer:
    """A maximizer object from its name (``MAXIMIZERS``) or an object with ``select``
    (:func:`apverify.maximize.lookup_maximizer` over PBVI's registry)."""
    return maximize.lookup_maximizer(maximizer, MAXIMIZERS, "select", "an object with select(ctx)")


def maximizer_name(maximizer) -> str:
    return maximizer if isinstance(maximizer, str) else getattr(maximizer, "name", type(maximizer).__name__)


def _backproject(bm: BackupModel, groups, Gamma, M, nB, stats, sparse: bool):
    """H_b = T (Σ_𝐳 O[:, 𝐳] ∘ α*_𝐳) and F_b = Σ_𝐳 max_α u_𝐳·α for the chosen actions."""
    S = bm.S
    H, F = np.zeros((nB, S)), np.zeros(nB)
    for idx, U, Ob, trans in groups:
        n, Z = U.shape[:2]
        vals, best = row_values(U.reshape(-1, S), Gamma, M, sparse, best=True,
                                O_rows=np.asarray(Ob).reshape(-1, S))
        F[idx] = vals.reshape(n, Z).sum(1)
        Gb = Gamma.take(best, axis=0).reshape(n, Z, S)
        G = np.multiply(Gb, Ob, out=Gb).sum(1)             # Σ_z O[:, z] ∘ α*_z, in place
        if trans.size and trans.min() == trans.max():      # one transition (always without movements)
            H[idx] = G @ bm.T[trans[0]].T
            continue
        for g in np.unique(trans):
            sel = trans == g
            H[idx[sel]] = G[sel] @ bm.T[g].T
    return H, F


@dataclass
class BackupResult:
    """One point-based backup at the beliefs B.

    Attributes
    ----------
    vectors : ndarray (nB, S)
        α_b, the back-projected vector of each belief's chosen action.
    actions : list
        The chosen action of each belief (as ``model.action_list()`` names it).
    prediction : ndarray (nB,)
        Index into Γρ of the reward vector in α_b (the prediction action a_p), −1 without Γρ.
    q : ndarray (nB,)
        Q(b, chosen) = b·α_b, the backed-up value at b.
    stats : dict
        ``time_s``, ``candidate_evaluations`` (Q(b, 𝔞) values computed; ×|Γρ| when naive),
        ``branches`` (joint observations of those evaluations), ``dense_branches`` (posteriors
        sent through the matrix product), ``single_branches``, ``flops`` of the products.
    """

    vectors: np.ndarray
    actions: list
    prediction: np.ndarray
    q: np.ndarray
    stats: dict = field(default_factory=dict)


def _new_stats() -> dict:
    return {"candidate_evaluations": 0, "branches": 0, "dense_branches": 0, "single_branches": 0,
            "flops": 0.0}


def pbvi_backup(bm: BackupModel, B, Gamma, *, maximizer="exhaustive", decomposed: bool = True,
                discount: float | None = None, units=None, tie_tol: float | None = None,
                candidates=None) -> BackupResult:
    r"""One backup Γ_t = {α_b : b ∈ B} from Γ_{t−1} = ``Gamma`` (eqs. ``pbvistep``–``pbvifinstep``).

    Parameters
    ----------
    bm : BackupModel
    B : array (nB, S)
    Gamma : array (n, S)
        Γ_{t−1}.
    maximizer : "exhaustive", "greedy", "lazy" or a maximizer object
        An object with ``select(ctx)`` (:mod:`solvers.backup_context`), or its name in
        :data:`MAXIMIZERS`. Plain POMDPs are always maximized exhaustively (over
        ``model.action_list()``).
    decomposed : bool
        Max over Γρ apart from the max over actions (Section 5) or over joint actions (naive).
    discount : float, optional
        γ (the model's by default).
    units : array (nB,), optional
        Sorted unit ids: beliefs of a unit share one action chosen for the sum of their Q.
    tie_tol : float, optional
        Relative tie tolerance (:func:`apverify.conventions.first_max`): values within
        ``tie_tol · max(1, |best|)`` of the best go to the lowest element index / the first action.
        By default the maximizer's own rule (``maximizer.ties``, the convention's ``TIE_RTOL``).
    candidates : array of int, optional
        Exhaustive only (by name): restrict the max to these action indices (for timing a subset).
    """
    t0 = time.perf_counter()
    mx = as_maximizer(maximizer)
    if not bm.active and not isinstance(mx, Exhaustive):
        mx = Exhaustive()
    if candidates is not None:
        if not isinstance(mx, Exhaustive):
            raise ValueError("candidates: only the exhaustive maximizer takes a candidate subset")
        mx = Exhaustive(mx.max_floats, candidates)
    tie_tol = getattr(mx, "ties", maximize.TIE_RULE).rtol if tie_tol is None else float(tie_tol)
    gamma = bm.discount if discount is None else float(discount)
    B = np.atleast_2d(np.asarray(B, float))
    Gamma = np.atleast_2d(np.asarray(Gamma, float))
    nB = B.shape[0]
    Bp, Rb, r, R_state = bm.belief_terms(B)
    M = Gamma.max(axis=0)
    stats = _new_stats()
    naive = not decomposed and Rb.shape[1] > 1
    units_ = None if units is None else np.asarray(units, np.intp)
    ctx = BackupContext(bm, B, Bp, Gamma, M, Rb, r, naive, R_state, gamma, units_, float(tie_tol), stats)
    sel = mx.select(ctx)
    H, F = _backproject(bm, sel.groups, Gamma, M, nB, stats, sel.rows_sparse)
    # the prediction a_p (the reward vector of α_b): first within the tie tolerance, in both forms
    pred = (first_max(Rb + gamma * F[:, None], axis=1, rtol=float(tie_tol)) if naive
            else bm.prediction(Rb, float(tie_tol)))
    vectors = gamma * H
    if bm.rho is not None:
        vectors += bm.rho[pred]
    if R_state is not None:
        vectors += bm.R[:, sel.choice].T
    q = np.einsum("bs,bs->b", B, vectors)
    stats["time_s"] = time.perf_counter() - t0
    return BackupResult(vectors, sel.actions, pred.copy() if bm.rho is not None else np.full(nB, -1), q, stats)
