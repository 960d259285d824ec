r"""Many region LPs at once: a primal revised simplex vectorised over a batch (numpy over the batch
axis), for the tiny LPs of α-vector pruning (S + 1 rows, columns the vectors of Q).

Its cost is numpy's per-operation overhead per pivot, shared by the batch: ~0.1–0.3 ms a candidate
against ~1–2 ms for a warm HiGHS ``run``. Nothing it returns is trusted: callers re-check every
answer in float64 (:mod:`solvers.prune.region_lp`) and send what does not certify to HiGHS.
"""

from __future__ import annotations

import numpy as np

__all__ = ["WORKING_COLUMNS", "max_excess", "sorted_unique"]

#: λ columns per LP priced at every pivot of the batched simplex when Q is large (the rest only
#: once an LP is optimal on them).
WORKING_COLUMNS = 24


def sorted_unique(x) -> np.ndarray:
    """np.unique(x) of a 1-d array (sorted, each value once), without the first call's import of
    numpy.ma (~12 ms of a command's start-up)."""
    x = np.sort(np.ravel(x))
    return x[np.r_[True, x[1:] != x[:-1]]] if x.size else x


def max_excess(A, B, out=None) -> np.ndarray:
    """G[i, j] = max_s (A[i, s] − B[j, s]), by one pass per state over (|A|, |B|) arrays (the same
    floats as ``(A[:, None] − B[None]).max(axis=2)``, without its (|A|, |B|, S) temporary and its
    reduction over a short axis: 3–5× faster at S = 8–30)."""
    S = A.shape[1]
    G = np.subtract.outer(A[:, 0], B[:, 0]) if out is None else np.subtract(A[:, 0][:, None], B[:, 0][None, :], out=out)
    if S > 1:
        tmp = np.empty_like(G)
        for s in range(1, S):
            np.subtract(A[:, s][:, None], B[:, s][None, :], out=tmp)
            np.maximum(G, tmp, out=G)
    return G


def _batch_lp(Q, A, mask=None, max_iter=None, weights=False, block=None, start=None, near=None):
    r"""The region LPs min w s.t. Σ_j λ_j c_j + w 1 ≥ a, 1^T λ = 1, λ ≥ 0 for every row a of ``A``
    at once, by a primal revised simplex with an explicit basis inverse, vectorised over the batch.

    The columns c_j of LP t: the rows of Q (n, S), shared by all LPs, then — with ``block`` =
    (M, C), M (n_M, S), C (k, S) — the rows of M shifted by LP t's own offset C_t (a cross-sum's
    restricted region, see :func:`solvers.prune.cross_sum.prune_cross_sum`: n_M columns per LP without an (k, n_M, S)
    array; their prices are one product y·M^T plus y·C_t). Entries are scaled (of order 1).
    ``mask`` (k, n + n_M): the columns each LP may use (the others are absent). The start is
    feasible: λ = e_{k0} for the k0 with the least max_s (a − c_{k0})(s) (or ``start`` (k,), any
    allowed column per LP, e.g. that k0 computed once for many batches), w = max_s (a − c_{k0})(s),
    and the surplus of every state row but the tight one basic. Dantzig pricing (on a working set of
    shared columns with column generation when Q is large, or from the shared columns ``near``
    given); an LP still running after
    ``max_iter`` pivots is reported not done.

    Returns ``(done, b, w, mu, support)``: ``b`` the duals of the state rows (the belief), ``w``
    the value, ``mu`` = Σ λ_j c_j / Σ λ_j (the certificate, in the hull of the LP's columns) and
    ``support`` (k, S) the columns j with λ_j > 0 (−1 pads); with ``weights`` also λ (k, S),
    aligned with ``support``. Nothing here is trusted: the caller re-checks every answer in
    float64 and sends what it cannot certify to HiGHS.
    """
    n, S = Q.shape
    M, C = block if block is not None else (None, None)
    nM = 0 if M is None else len(M)
    if max_iter is None:
        max_iter = 6 * (S + 1) + 40
    working = near is not None or (n > 2 * len(A) * WORKING_COLUMNS and not nM)
    if start is None or (working and near is None):
        G = _leads(Q, A, M, C, mask)
    k0 = G.argmin(axis=1) if start is None else np.asarray(start, dtype=np.intp)
    basis, Binv, x = _start_basis(Q, A, M, C, k0)
    # shared columns priced each pivot: all of them, or (Q large, no block) the WORKING_COLUMNS
    # per LP nearest to dominating its a (least G); an LP optimal on them is priced on all of Q,
    # and what prices negative joins (column generation: the answer is that of the whole LP)
    if working:
        if near is None:
            near = np.argpartition(G, WORKING_COLUMNS - 1, axis=1)[:, :WORKING_COLUMNS]
        cols = sorted_unique(np.r_[np.ravel(near), k0[k0 < n]])   # k0 (basic) among them, ties or not
    else:
        cols = np.arange(n)
    pricing = _Pricing(Q, M, C, cols, mask, basis)
    done, y, x, basis = _pivots(pricing, Binv, x, basis, max_iter)
    lam, mu, support = _certificates(Q, M, C, x, basis)
    if weights:                                        # λ of each support column as well
        return done, y[:, :S], x[:, 0], mu, support, lam
    return done, y[:, :S], x[:, 0], mu, support


def _leads(Q, A, M, C, mask):
    """G[t, j] = max_s (a_t − c_j)(s) for every allowed column j of LP t (+inf where masked)."""
    n = len(Q)
    nM = 0 if M is None else len(M)
    G = np.empty((len(A), n + nM))
    if n:
        max_excess(A, Q, out=G[:, :n])
    if nM:
        max_excess(A - C, M, out=G[:, n:])
    if mask is not None:
        G[~mask] = np.inf
    return G


def _start_basis(Q, A, M, C, k0):
    r"""The feasible start of every LP: λ = e_{k0}, w = max_s (a − c_{k0})(s) (at s*), and the
    surpluses of the other state rows basic; (basis, B^{-1}, x) with B^{-1} in closed form:
    w = r(s*) − ρ q(s*), λ = ρ and σ_s = r(s*) − r(s) + ρ (q(s) − q(s*)) for the rhs (r, ρ)."""
    n, S = Q.shape
    k, m = len(A), S + 1
    nl = n + (0 if M is None else len(M))
    kk = np.arange(k)
    q0 = np.empty((k, S))
    sh = k0 < n
    q0[sh] = Q[k0[sh]]
    if M is not None and len(M):
        q0[~sh] = M[k0[~sh] - n] + C[~sh]
    sstar = (A - q0).argmax(axis=1)
    rest = np.ones((k, S), bool)
    rest[kk, sstar] = False
    srest = np.nonzero(rest)[1].reshape(k, S - 1)
    basis = np.empty((k, m), dtype=np.intp)
    basis[:, 0] = -1                                   # w, free, always basic at position 0
    basis[:, 1] = k0
    basis[:, 2:] = nl + srest
    qs = q0[kk, sstar]
    Binv = np.zeros((k, m, m))
    Binv[kk, 0, sstar] = 1.0
    Binv[:, 0, S] = -qs
    Binv[:, 1, S] = 1.0
    r2 = 2 + np.arange(S - 1)[None, :]
    Binv[kk[:, None], r2, sstar[:, None]] = 1.0
    Binv[kk[:, None], r2, srest] = -1.0
    Binv[:, 2:, S] = q0[kk[:, None], srest] - qs[:, None]
    rhs = np.concatenate([A, np.ones((k, 1))], axis=1)
    x = np.matmul(Binv, rhs[:, :, None])[:, :, 0]
    return basis, Binv, x


class _Pricing:
    """The priced columns of a batch: a working set ``cols`` of the shared columns Q (grown by
    column generation), the block M + C_t, the S surpluses; penalties +inf on basic and masked-out
    columns. Column indices: 0..n−1 Q, n..n+n_M−1 the block, then the surpluses."""

    def __init__(self, Q, M, C, cols, mask, basis):
        n, S = Q.shape
        k = len(basis)
        self.n, self.S, self.m = n, S, S + 1
        self.nM = nM = 0 if M is None else len(M)
        self.nl = n + nM
        self.Q, self.M, self.mask = Q, M, mask
        self.idx = np.arange(k)                        # the LPs still running (compacted arrays)
        self.QT = np.concatenate([Q, np.ones((n, 1))], axis=1).T            # (m, n)
        self.cols = cols
        self.where = np.full(self.nl + S, -1, dtype=np.intp)   # position of a column in the priced array
        self.where[cols] = np.arange(len(cols))
        self.nc = nc = len(cols)
        self.where[n:] = nc + np.arange(nM + S)        # block, then surplus: always priced
        self.QTw = np.ascontiguousarray(self.QT[:, cols])
        self.Sx = np.concatenate([-np.eye(S), np.zeros((S, 1))], axis=1)   # surplus columns (S, m)
        if nM:
            self.MT = np.ascontiguousarray(M.T)        # (S, n_M)
            self.Cr = C.copy()                         # the LPs' offsets (compacted with idx)
        else:                                          # every column of every LP in one table
            self.Cols = np.concatenate([self.QT.T, self.Sx])                 # (N, m)
            self.CTw = np.concatenate([self.QTw, self.Sx.T], axis=1)        # priced columns (m, nc + S)
        kk = np.arange(k)
        pen = np.zeros((k, nc + nM + S))
        if mask is not None:
            pen[:, :nc] = np.where(mask[:, cols], 0.0, np.inf)
            if nM:
                pen[:, nc:nc + nM] = np.where(mask[:, n:], 0.0, np.inf)
        pen[kk[:, None], self.where[basis[:, 1:]]] = np.inf
        self.pen = pen
        self.pos_of = np.r_[cols, n + np.arange(nM + S)]   # priced position → column index

    def prices(self, y):
        """Reduced costs with penalties of the priced columns: −y·c_j; the surpluses' y_s."""
        if not self.nM:
            d = -(y @ self.CTw)
        else:
            S = self.S
            d = np.concatenate([-(y @ self.QTw),
                                -(y[:, :S] @ self.MT) - ((y[:, :S] * self.Cr).sum(axis=1) + y[:, S])[:, None],
                                y[:, :S]], axis=1)
        d += self.pen
        return d

    def column(self, j):
        """The constraint columns (len(j), m) of the entering indices j (into 0..N)."""
        if not self.nM:
            return self.Cols[j]
        n, S, nl = self.n, self.S, self.nl
        out = np.zeros((len(j), self.m))
        s_ = j < n
        out[s_] = self.QT[:, j[s_]].T
        b_ = (j >= n) & (j < nl)
        out[b_, :S] = self.M[j[b_] - n] + self.Cr[b_]
        out[b_, S] = 1.0
        u_ = j >= nl
        out[np.flatnonzero(u_), j[u_] - nl] = -1.0
        return out

    def generate(self, y, fin) -> bool:
        """Price all of Q for the LPs ``fin`` optimal on the working set; the columns that price
        negative (up to S + 1 per LP) join it. True if any joined (those LPs are not optimal)."""
        n, S = self.n, self.S
        f = np.flatnonzero(fin)
        dq = -(y[f] @ self.QT)
        dq[:, self.cols] = np.inf                      # working columns were priced already
        if self.mask is not None:
            dq[~self.mask[self.idx[f], :n]] = np.inf
        neg = dq.min(axis=1) < -1e-12
        if not neg.any():
            return False
        add = sorted_unique(np.argpartition(dq[neg], min(S, n - 1), axis=1)[:, :S + 1])
        add = add[self.where[add] < 0]                 # not yet working columns
        if not add.size:
            return False
        nc = self.nc
        self.cols = np.r_[self.cols, add]
        self.where[add] = np.arange(nc, nc + add.size)
        self.where[n:] += add.size
        self.QTw = np.ascontiguousarray(self.QT[:, self.cols])
        self.CTw = np.concatenate([self.QTw, self.Sx.T], axis=1)
        extra = np.zeros((len(self.idx), add.size))
        if self.mask is not None:
            extra[~self.mask[self.idx][:, add]] = np.inf
        self.pen = np.concatenate([self.pen[:, :nc], extra, self.pen[:, nc:]], axis=1)
        self.nc = len(self.cols)
        self.pos_of = np.r_[self.cols, n + np.arange(self.nM + S)]
        fin[f[neg]] = False
        return True

    def keep(self, go) -> None:
        """Compact the per-LP arrays to the LPs ``go`` (positions among those running)."""
        self.idx, self.pen = self.idx[go], self.pen[go]
        if self.nM:
            self.Cr = self.Cr[go]


def _pivots(pr: _Pricing, Binv, x, basis, max_iter):
    """Dantzig pivots of every LP until optimal (or ``max_iter``): (done, duals y, x, basis)."""
    k = len(x)
    done = np.zeros(k, bool)
    y_out, x_out, basis_out = np.zeros((k, pr.m)), x.copy(), basis.copy()
    for _ in range(max_iter):
        y = Binv[:, 0, :]                              # the duals: row 0 of B^{-1}
        d = pr.prices(y)
        jl = d.argmin(axis=1)
        ar = np.arange(len(pr.idx))
        fin = d[ar, jl] >= -1e-12
        if pr.nc < pr.n and fin.any() and pr.generate(y, fin):   # optimal on the working set: price all of Q
            d = pr.prices(y)
            jl = d.argmin(axis=1)
        j = pr.pos_of[jl]
        u = np.matmul(Binv, pr.column(j)[:, :, None])[:, :, 0]
        uu = u[:, 1:]
        pos = uu > 1e-9
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(pos, x[:, 1:] / np.where(pos, uu, 1.0), np.inf)
        r = ratio.argmin(axis=1)
        th = ratio[ar, r]
        stop = fin | ~np.isfinite(th)                  # optimal, or unbounded (cannot happen)
        if stop.any():
            f = np.flatnonzero(stop)
            done[pr.idx[f]] = fin[f]
            y_out[pr.idx[f]], x_out[pr.idx[f]], basis_out[pr.idx[f]] = Binv[f, 0, :], x[f], basis[f]
            go = np.flatnonzero(~stop)
            pr.keep(go)
            if not go.size:
                break
            Binv, x, basis = Binv[go], x[go], basis[go]
            j, jl, u, r, th = j[go], jl[go], u[go], r[go], th[go]
            ar = np.arange(len(pr.idx))
        np.maximum(th, 0.0, out=th)
        r += 1
        x -= th[:, None] * u
        x[ar, r] = th
        rowr = Binv[ar, r, :] / u[ar, r][:, None]
        Binv -= u[:, :, None] * rowr[:, None, :]
        Binv[ar, r, :] = rowr
        pr.pen[ar, pr.where[basis[ar, r]]] = 0.0       # a leaving column was allowed
        basis[ar, r] = j
        pr.pen[ar, jl] = np.inf
    if len(pr.idx):                                    # out of iterations: not done
        y_out[pr.idx], x_out[pr.idx], basis_out[pr.idx] = Binv[:, 0, :], x, basis
    done &= np.isfinite(x_out).all(axis=1) & np.isfinite(y_out).all(axis=1)
    return done, y_out, x_out, basis_out


def _certificates(Q, M, C, x, basis):
    """(λ of the basic columns, μ = Σ λ_j c_j / Σ λ_j, the support (−1 pads)) of every LP."""
    n, S = Q.shape
    nl = n + (0 if M is None else len(M))
    k = len(x)
    lam = np.where(basis[:, 1:] < nl, np.maximum(x[:, 1:], 0.0), 0.0)
    bq = np.minimum(basis[:, 1:], nl - 1)
    Cv = np.empty((k, S, S))                           # the basic λ columns' vectors
    sh = bq < n
    Cv[sh] = Q[bq[sh]]
    if nl > n:
        t_, r_ = np.nonzero(~sh)
        Cv[t_, r_] = M[bq[t_, r_] - n] + C[t_]
    mu = np.matmul(lam[:, None, :], Cv)[:, 0, :]
    tot = lam.sum(axis=1, keepdims=True)
    mu = np.divide(mu, tot, out=np.zeros_like(mu), where=tot > 0)
    support = np.where(lam > 0, basis[:, 1:], -1)
    return lam, mu, support
