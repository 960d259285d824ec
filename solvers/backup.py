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

Maximizers: ``exhaustive`` (every feasible action; one BLAS product per block of candidates over
all beliefs), ``greedy`` (Algorithm 1 / Section 6.4's partition matroid, the posteriors of 𝔞
extended by one sensor's columns per step and reused across steps) and ``lazy`` (Minoux's lazy
greedy, batched over beliefs). Sparse rows — posteriors with one non-zero entry (the state is
known: max_α u·α = u(s)·max_α α(s)) or none (probability 0) — skip the matrix product when
``sparse`` is on; this is generic (it applies to any model with deterministic readings) and is
used identically by every maximizer. Ties go to the lowest element index (greedy, lazy) or to
the first action of ``model.action_list()`` (exhaustive) among values within ``tol`` of the best.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from solvers.backup_model import BackupModel

__all__ = ["MAXIMIZERS", "BackupModel", "BackupResult", "pbvi_backup", "row_values"]

MAXIMIZERS = ("exhaustive", "greedy", "lazy")
def _row_nnz(U: np.ndarray) -> np.ndarray:
    """Non-zero entries of each row of U (a byte dot product: cheaper than ``count_nonzero``)."""
    nz = U != 0
    if U.shape[1] < 256:
        return nz.view(np.uint8) @ np.ones(U.shape[1], np.uint8)
    return np.count_nonzero(nz, axis=1)


_ROW_CHUNK_FLOATS = 1 << 17   # entries of one Γ·Uᵀ chunk (1 MB): the max is taken while it is in cache
_scratch = np.empty(0)         # the chunk's buffer, reused: a fresh 1 MB array per chunk costs page faults


def _gamma_max(Gamma: np.ndarray, U: np.ndarray, best: bool):
    """max_α α·u for each row u of U, and the first argmax (``best``), by chunks that stay in
    cache: Γ·Uᵀ reduced over its rows for the max (a vectorised max across contiguous rows),
    U·Γᵀ for the argmax (numpy's argmax is fast only along a contiguous axis)."""
    global _scratch
    n, nG = U.shape[0], Gamma.shape[0]
    vals = np.empty(n)
    arg = np.empty(n, np.intp) if best else None
    if n == 0:
        return vals, arg
    step = min(n, max(64, _ROW_CHUNK_FLOATS // max(1, nG)))
    if _scratch.size < nG * step:
        _scratch = np.empty(nG * step)
    for i in range(0, n, step):
        Ui = U[i:i + step]
        m = Ui.shape[0]
        if best:
            P = _scratch[: nG * m].reshape(m, nG)
            np.matmul(Ui, Gamma.T, out=P)
            a = P.argmax(axis=1)
            arg[i:i + m] = a
            vals[i:i + m] = P[np.arange(m), a]
        else:
            P = _scratch[: nG * m].reshape(nG, m)
            np.matmul(Gamma, Ui.T, out=P)
            np.max(P, axis=0, out=vals[i:i + m])
    return vals, arg


def row_values(U, Gamma, M=None, sparse: bool = True, best: bool = False, O_rows=None, stats=None):
    """max_{α∈Γ} u·α for each row u of U (n, S); optionally the argmax (``best=True``).

    Rows with one non-zero entry s are u(s)·max_α α(s) (bit-identical to the product, u ≥ 0);
    rows of zeros are 0. For the argmax of a zero row (an observation of probability 0 at this
    belief, whose back-projected term still matters elsewhere) the row of ``O_rows`` — the
    observation likelihood — is used as the belief, else vector 0. The product is Γ Uᵀ, reduced
    over its first axis (a vectorised max across contiguous rows), in column chunks that stay in cache.
    """
    n = U.shape[0]
    if M is None:
        M = Gamma.max(axis=0)
    if sparse:
        nnz = _row_nnz(U)
        dense = np.flatnonzero(nnz > 1)
        n_single = int(np.count_nonzero(nnz == 1))
    else:
        dense, n_single = None, 0
    nd = n if dense is None else dense.size
    if stats is not None:
        stats["dense_branches"] += nd
        stats["single_branches"] += n_single
        stats["flops"] += 2.0 * nd * U.shape[1] * len(Gamma)
    if nd == n:
        vals, arg = _gamma_max(Gamma, U, best)
        if not best:
            return vals
        zero = ~U.any(axis=1) if n else np.zeros(0, bool)
    else:
        vals = U @ M
        if nd:
            dv, da = _gamma_max(Gamma, U[dense], best)
            vals[dense] = dv
        if not best:
            return vals
        arg = Gamma.argmax(axis=0)[U.argmax(axis=1)]
        if nd:
            arg[dense] = da
        zero = nnz == 0
    if zero.any():
        arg[zero] = (Gamma @ O_rows[zero].T).argmax(axis=0) if O_rows is not None else 0
    return vals, arg


def _max_products(W: np.ndarray, D: np.ndarray, nB: int, nG: int) -> np.ndarray:
    """out[b, c] = max_α W[b·nG + α] · D[:, c], chunked so that the product stays in cache."""
    nd = D.shape[1]
    out = np.empty((nB, nd))
    rb = max(1, 384 // nG)
    cb = max(64, (1 << 19) // (rb * nG))
    for b0 in range(0, nB, rb):
        Wb = W[b0 * nG:(b0 + rb) * nG]
        nb = Wb.shape[0] // nG
        for c0 in range(0, nd, cb):
            P = Wb @ D[:, c0:c0 + cb]
            np.max(P.reshape(nb, nG, -1), axis=1, out=out[b0:b0 + nb, c0:c0 + cb])
    return out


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
            vals = _max_products(W[g], blk.D, nB, nG)
            Fb[:, blk.with_dense] += np.add.reduceat(vals, blk.dstarts, axis=1)
        F[:, blk.start:blk.start + blk.n] = Fb
        stats["dense_branches"] += nB * blk.D.shape[1]
        stats["branches"] += nB * int(blk.branches.sum())
        stats["candidate_evaluations"] += nB * blk.n
        stats["flops"] += 2.0 * nB * nG * bm.S * blk.D.shape[1]
    return F


def _first_within(Q: np.ndarray, tol: float) -> np.ndarray:
    """Per row, the first column within ``tol`` of the row's max (NaN/−inf columns never win)."""
    Qn = np.where(np.isnan(Q), -np.inf, Q)
    return np.argmax(Qn >= Qn.max(axis=1, keepdims=True) - tol, axis=1)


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


def _exhaustive_posteriors(bm: BackupModel, Bp, choice):
    """Posteriors of the chosen candidates, rebuilt one sensor at a time (factored models)."""
    from solvers.greedy_backup import FactoredPosteriors

    nB = len(choice)
    m, i = np.divmod(choice, bm.n_sets)
    sizes = np.cumsum([0] + [len(c) for c in bm.combos])
    k = np.searchsorted(sizes, i, side="right") - 1
    kmax = max((bm.combos[j].shape[1] for j in np.unique(k)), default=0)
    slots = np.full((nB, kmax), bm.N, dtype=np.intp)
    for j in np.unique(k):
        sel = k == j
        c = bm.combos[j]
        slots[sel, : c.shape[1]] = c[i[sel] - sizes[j]]
    post = FactoredPosteriors(bm, Bp)
    if bm.M:
        post.set_move(m)
    for j in range(kmax):
        post.extend(slots[:, j])
    return post


def _pomdp_groups(bm: BackupModel, Bp, choice):
    for a in np.unique(choice):
        idx = np.flatnonzero(choice == a)
        OT = bm.O[a].T
        U = Bp[a, idx][:, None, :] * OT[None]
        yield idx, U, np.broadcast_to(OT, U.shape), np.full(len(idx), a)


def _backproject(bm: BackupModel, groups, Gamma, M, nB, stats, sparse: bool):
    """H_b = T (Σ_𝐳 O[:, 𝐳] ∘ α*_𝐳) and F_b = Σ_𝐳 max_α u_𝐳·α for the chosen actions."""
    S = bm.S
    H, F = np.zeros((nB, S)), np.zeros(nB)
    for idx, U, Ob, trans in groups:
        n, Z = U.shape[:2]
        vals, best = row_values(U.reshape(-1, S), Gamma, M, sparse, best=True,
                                O_rows=np.asarray(Ob).reshape(-1, S))
        F[idx] = vals.reshape(n, Z).sum(1)
        G = (np.asarray(Ob) * Gamma[best].reshape(n, Z, S)).sum(1)
        for g in np.unique(trans):
            sel = trans == g
            H[idx[sel]] = G[sel] @ bm.T[g].T
    return H, F


def _set_names(chosen: np.ndarray, cache: dict | None = None) -> list:
    """Sorted element tuples of the rows of a boolean membership matrix. With ``cache`` (a dict
    kept by the caller across backups: bit code → tuple) each distinct set is spelt out once."""
    n = chosen.shape[1]
    if n < 63:
        codes = chosen.astype(np.int64) @ (np.int64(1) << np.arange(n, dtype=np.int64))
        if cache is not None:
            out = []
            for code in codes.tolist():
                name = cache.get(code)
                if name is None:
                    name = cache[code] = tuple(i for i in range(n) if code >> i & 1)
                out.append(name)
            return out
        uniq, first, inv = np.unique(codes, return_index=True, return_inverse=True)
        rows = chosen[first]
    else:
        rows, inv = np.unique(chosen, axis=0, return_inverse=True)
    r, c = np.nonzero(rows)
    ends, c = np.cumsum(np.bincount(r, minlength=len(rows))).tolist(), c.tolist()
    names = [tuple(c[a:b]) for a, b in zip([0] + ends[:-1], ends)]
    return [names[j] for j in inv.reshape(-1)]


def pbvi_backup(bm: BackupModel, B, Gamma, *, maximizer: str = "exhaustive", decomposed: bool = True,
                discount: float | None = None, units=None, tie_tol: float = 1e-12,
                candidates=None) -> BackupResult:
    r"""One backup Γ_t = {α_b : b ∈ B} from Γ_{t−1} = ``Gamma`` (eqs. ``pbvistep``–``pbvifinstep``).

    Parameters
    ----------
    bm : BackupModel
    B : array (nB, S)
    Gamma : array (n, S)
        Γ_{t−1}.
    maximizer : {"exhaustive", "greedy", "lazy"}
        Plain POMDPs and (for "exhaustive") any model: the max over ``model.action_list()``.
    decomposed : bool
        Max over Γρ apart from the max over actions (Section 5) or over joint actions (naive).
    discount : float, optional
        γ (the model's by default).
    units : array (nB,), optional
        Sorted unit ids: beliefs of a unit share one action chosen for the sum of their Q.
    tie_tol : float
        Ties: values within ``tie_tol · (1 + max|r| + γ max|Γ|)`` of the best go to the lowest
        element index / the first action. The default is far above the rounding of a Q value
        (about |S|·|Z|·2⁻⁵² of that scale) and far below a difference that matters.
    candidates : array of int, optional
        Exhaustive only: restrict the max to these action indices (for timing a subset).
    """
    t0 = time.perf_counter()
    if maximizer not in MAXIMIZERS:
        raise ValueError(f"maximizer: expected one of {', '.join(MAXIMIZERS)}, found {maximizer!r}")
    gamma = bm.discount if discount is None else float(discount)
    B = np.atleast_2d(np.asarray(B, float))
    Gamma = np.atleast_2d(np.asarray(Gamma, float))
    nB = B.shape[0]
    Bp = np.stack([B @ T for T in bm.T])
    M = Gamma.max(axis=0)
    stats = _new_stats()
    Rb = B @ bm.rho.T if bm.rho is not None else np.zeros((nB, 1))
    r = Rb.max(axis=1)
    naive = not decomposed and Rb.shape[1] > 1
    R_state = B @ bm.R if bm.R is not None else None
    tol = tie_tol * (1.0 + np.abs(Rb).max() + (0 if R_state is None else np.abs(R_state).max())
                     + gamma * np.abs(Gamma).max())
    units_ = None if units is None else np.asarray(units, np.intp)

    def unit_sum(Q):
        return Q if units_ is None else np.add.reduceat(Q, np.searchsorted(units_, np.arange(units_[-1] + 1)), axis=0)

    post = None
    if maximizer == "exhaustive" or not bm.active:
        def q_all(F):
            return F if R_state is None else R_state + F
        if naive:
            Q = np.full((nB, bm.n_candidates), -np.inf)
            for p in range(Rb.shape[1]):       # every (𝔞, a_p) its own action: recompute F
                F = _exhaustive_future(bm, Bp, Gamma, M, stats, candidates)
                Q = np.fmax(Q, q_all(Rb[:, p, None] + gamma * F))
        else:
            F = _exhaustive_future(bm, Bp, Gamma, M, stats, candidates)
            Q = q_all(r[:, None] + gamma * F)
        choice = _first_within(unit_sum(Q), tol)
        if units_ is not None:
            choice = choice[units_]
        if not bm.active:
            groups = _pomdp_groups(bm, Bp, choice)
        elif bm.factored:
            post = _exhaustive_posteriors(bm, Bp, choice)
            groups = post.groups()
        else:
            from solvers.greedy_backup import DirectPosteriors
            post = DirectPosteriors(bm, Bp)
            post.sets = [bm.action(c)[: len(bm.action(c)) - (1 if bm.M else 0)] for c in choice]
            post.move = np.divmod(choice, bm.n_sets)[0] if bm.M else post.move
            groups = post.groups()
        uniq, inv = np.unique(choice, return_inverse=True)
        names = [bm.action(c) for c in uniq]
        actions = [names[j] for j in inv]
    else:
        from solvers.greedy_backup import DirectPosteriors, FactoredPosteriors, greedy_select
        post = (FactoredPosteriors if bm.factored else DirectPosteriors)(bm, Bp)

        def q_fn(b, e):
            if not naive:
                return r[b] + gamma * post.future(b, e, Gamma, M, stats)
            q = np.full(len(b), -np.inf)
            for p in range(Rb.shape[1]):
                q = np.fmax(q, Rb[b, p] + gamma * post.future(b, e, Gamma, M, stats))
            return q

        greedy_select(bm, post, q_fn, units_, maximizer == "lazy", tol, stats)
        groups = post.groups()
        actions = _set_names(post.chosen, bm.set_names)
        choice = None
    H, F = _backproject(bm, groups, Gamma, M, nB, stats, getattr(post, "rows_sparse", bm.sparse))
    # the prediction a_p (the reward vector of α_b): first within tol of the best, in both forms
    joint = Rb + gamma * F[:, None] if naive else Rb
    pred = _first_within(joint, tol)
    vectors = gamma * H
    if bm.rho is not None:
        vectors += bm.rho[pred]
    if R_state is not None:
        vectors += bm.R[:, choice].T
    q = np.einsum("bs,bs->b", B, vectors)
    stats["time_s"] = time.perf_counter() - t0
    return BackupResult(vectors, actions, pred if bm.rho is not None else np.full(nB, -1), q, stats)
