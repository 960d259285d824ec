r"""Numeric kernels of the point-based backups: max_{α∈Γ} u·α over many rows (``row_values``), its
blocked form over candidate columns (``max_products``) and the pairwise posterior rows of greedy
steps (``pair_rows``). No model knowledge: arrays in, arrays out (``DESIGN.md`` §5).
"""

from __future__ import annotations

import numpy as np

__all__ = ["row_values", "max_products", "pair_rows", "grid_rows", "first_distinct_rows"]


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
            P.max(axis=0, out=vals[i:i + m])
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
        dense = (nnz > 1).nonzero()[0]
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


def max_products(W: np.ndarray, D: np.ndarray, nB: int, nG: int) -> np.ndarray:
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


def pair_rows(A, ia, B, ib) -> np.ndarray:
    """Rows A[ia[j], z] ∘ B[ib[j], y] for every pair j and (z, y), z-major: shape (n·Za·Zb, S).
    (``np.take`` then one broadcast multiply; the same products as fancy indexing, faster.)"""
    S = A.shape[-1]
    a = A.take(ia, axis=0)          # methods, not the np.* wrappers: these run per round
    b = B.take(ib, axis=0)
    if A.shape[1] == 1 or B.shape[1] == 1:
        return (a * b).reshape(-1, S) if A.shape[1] == B.shape[1] == 1 else \
            (a[:, :, None, :] * b[:, None, :, :]).reshape(-1, S)
    return (a[:, :, None, :] * b[:, None, :, :]).reshape(-1, S)


def grid_rows(A, B) -> np.ndarray:
    """``pair_rows(A, ia, B, ib)`` for every pair (i, j) of rows of A and B, i-major — the pairs
    ``np.nonzero`` of a full (len(A), len(B)) mask lists: one broadcast multiply, no gathers."""
    S = A.shape[-1]
    return (A[:, None, :, None, :] * B[None, :, None, :, :]).reshape(-1, S)


def first_distinct_rows(V: np.ndarray) -> np.ndarray:
    """Indices of the first occurrence of each distinct row of V, in order (rows compared as bytes,
    sorted as such — faster than ``np.unique(axis=0)``'s field-by-field comparison; +0.0 turns
    −0.0 into 0.0 so that equal rows compare equal; V holds no NaN)."""
    W = np.ascontiguousarray(V + 0.0)
    if W.shape[0] < 2:
        return np.arange(W.shape[0])
    keys = W.view(np.dtype((np.void, W.dtype.itemsize * W.shape[1]))).reshape(-1)
    _, first = np.unique(keys, return_index=True)     # the first index of each distinct byte string
    return np.sort(first)
