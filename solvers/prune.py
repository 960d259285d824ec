r"""Pruning of α-vector sets: pointwise dominance and Lark/White's linear-programming filter.

A vector α ∈ Γ is *useful* when it is the strict maximum somewhere on the belief simplex Δ:

.. math::

    δ(α, Γ) = \max_{b \in Δ,\ δ} δ \quad \text{s.t.} \quad b·(α − β) ≥ δ \ \ ∀ β ∈ Γ \setminus \{α\},

and α is dominated when δ(α, Γ) ≤ ε. :func:`find_witnesses` solves these LPs with scipy's HiGHS
(dual simplex) on coefficients scaled by the largest magnitude of the set — many independent
LPs at once as one block-diagonal LP, since a call costs milliseconds of set-up whatever its
size — and re-evaluates the margin at each witness belief in float64 (an LP's answer is only
trusted for the belief it returns). :func:`prune` removes pointwise-dominated vectors (cheap,
vectorised), then runs Lark's filter (White 1991; Cassandra, Littman & Zhang 1997): vectors best
at sample beliefs are kept without an LP (the lexicographically largest of tied vectors is
always in the parsimonious set); then, in rounds, a batch of candidates is tested against the
kept set Q: a candidate without a witness (δ ≤ ε against Q, hence against the final set) is
discarded, and at each witness b the best candidate is moved into Q. With ``final_check`` every
kept vector is re-tested against the other kept ones, so that no survivor has δ ≤ ε.

Tolerances are absolute after scaling: ``epsilon`` multiplies ``max(1, max |Γ|)``.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog
from scipy.sparse import csr_matrix

__all__ = ["pointwise_dominated", "find_witness", "find_witnesses", "lark_filter", "prune", "dominated_by_lp",
           "DEFAULT_EPSILON"]

#: LP margin below which a vector counts as dominated (relative to the set's magnitude).
#: HiGHS solves these LPs to ~1e-12 relative accuracy; 1e-11 keeps value errors per backup
#: far below the 1e-9 at which solvers are compared.
DEFAULT_EPSILON = 1e-11

#: HiGHS options: tight feasibility tolerances; no presolve (on these small dense blocks it costs
#: more than it saves: 4x3.95 backup at t = 8 in 5 s instead of 15 s).
_HIGHS = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10, "presolve": False}


def _scale(V) -> float:
    return max(1.0, float(np.abs(V).max())) if len(V) else 1.0


def pointwise_dominated(V, tol: float = 1e-12) -> np.ndarray:
    """Mask of vectors componentwise dominated by another: ∃ j ≠ i, V[j] ≥ V[i] − tol.

    Of vectors equal within ``tol`` (mutual dominance) the lowest index survives.
    ``tol`` is scaled like ``epsilon``.
    """
    V = np.asarray(V, float)
    n, S = V.shape
    tol = tol * _scale(V)
    out = np.zeros(n, dtype=bool)
    chunk = max(1, int(2e7 // max(1, n * S)))
    idx = np.arange(n)
    for lo in range(0, n, chunk):
        hi = min(n, lo + chunk)
        # ge[i, j]: V[j] >= V[i] - tol everywhere; le[i, j]: V[i] >= V[j] - tol everywhere
        diff = V[None, :, :] - V[lo:hi, None, :]
        ge = (diff >= -tol).all(axis=2)
        le = (diff <= tol).all(axis=2)
        rows = idx[lo:hi, None]
        beats = ge & ((~le) | (idx[None, :] < rows)) & (idx[None, :] != rows)
        out[lo:hi] = beats.any(axis=1)
    if out.all():  # cannot happen without tolerance cycles; keep the best on average
        out[np.argmax(V.sum(axis=1))] = False
    return out


#: Largest number of constraint rows of one batched LP (measured: larger batches amortise the
#: milliseconds of set-up per linprog call; beyond ~10^4 rows the gain flattens).
MAX_BATCH_ROWS = 12000


def _witness_lps(blocks, scale: float) -> list[tuple[np.ndarray, float]]:
    """Solve independent witness LPs ``[(alpha, others), ...]`` as one block-diagonal LP.

    Block i has variables (b_i, δ_i) and rows (β − α_i)·b_i + δ_i ≤ 0 for β in its others, and
    Σ b_i = 1; maximising Σ δ_i maximises each δ_i. Returns (belief, LP margin) per block.
    """
    S = blocks[0][0].size
    k = len(blocks)
    rows, cols, vals, r0 = [], [], [], 0
    for i, (alpha, others) in enumerate(blocks):
        D = (others - alpha[None]) / scale
        n = len(D)
        rr = np.repeat(np.arange(r0, r0 + n), S + 1)
        cc = np.tile(np.arange(i * (S + 1), (i + 1) * (S + 1)), n)
        rows.append(rr)
        cols.append(cc)
        vals.append(np.hstack([D, np.ones((n, 1))]).reshape(-1))
        r0 += n
    A_ub = csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(r0, k * (S + 1)))
    eq_cols = (np.arange(k)[:, None] * (S + 1) + np.arange(S)[None]).reshape(-1)
    A_eq = csr_matrix((np.ones(k * S), (np.repeat(np.arange(k), S), eq_cols)), shape=(k, k * (S + 1)))
    c = np.tile(np.r_[np.zeros(S), -1.0], k)
    bounds = np.tile(np.array([[0.0, 1.0]] * S + [[-np.inf, np.inf]]), (k, 1))
    res = linprog(c, A_ub=A_ub, b_ub=np.zeros(r0), A_eq=A_eq, b_eq=np.ones(k), bounds=bounds,
                  method="highs-ds", options=_HIGHS)
    if res.status != 0:
        raise RuntimeError(f"witness LP failed: {res.message}")
    X = res.x.reshape(k, S + 1)
    B = np.clip(X[:, :S], 0.0, None)
    B = B / B.sum(axis=1, keepdims=True)
    return [(B[i], X[i, S] * scale) for i in range(k)]


def _initial_rows(alpha, others, size: int) -> np.ndarray:
    """Constraint rows to start a large witness LP with: the ``size`` vectors best at the
    corner (or the centre) where α gains most over ``others``."""
    S = alpha.size
    pts = np.vstack([np.eye(S), np.full((1, S), 1.0 / S)])
    vals = pts @ others.T
    p = int(np.argmax(pts @ alpha - vals.max(axis=1)))
    active = np.zeros(len(others), dtype=bool)
    active[np.argsort(-vals[p], kind="stable")[:size]] = True
    return active


def find_witnesses(blocks, epsilon: float = DEFAULT_EPSILON, stats: dict | None = None):
    """For each ``(alpha, others)`` pair, a belief where α beats every vector of ``others`` by
    more than ε, or None; returns ``[(belief or None, margin), ...]``.

    margin = min_β b·(α − β) re-evaluated in float64 at the LP's optimum b (+inf when
    ``others`` is empty); ε is relative to ``max(1, max |·|)`` of all the vectors involved.

    Large blocks are solved by constraint generation (cutting planes): the LP starts from a
    few rows of ``others`` (:func:`_initial_rows`) and, after each batched solve, the rows most
    violated at its optimum are added, until none is violated (then the optimum is that of the
    whole LP) or the margin is ≤ ε (then α is dominated by a subset, hence by the whole set).
    """
    blocks = [(np.asarray(a, float), np.asarray(o, float).reshape(-1, np.asarray(a).size))
              for a, o in blocks]
    if not blocks:
        return []
    scale = max(_scale(np.vstack([a[None], o])) for a, o in blocks)
    eps = epsilon * scale
    out: list = [None] * len(blocks)
    active: dict[int, np.ndarray] = {}
    for i, (a, o) in enumerate(blocks):
        if len(o) == 0:
            out[i] = (np.full(a.size, 1.0 / a.size), np.inf)
            continue
        start_rows = max(24, 2 * a.size)
        active[i] = (np.ones(len(o), dtype=bool) if len(o) <= 2 * start_rows
                     else _initial_rows(a, o, start_rows))
    pending = sorted(active)
    while pending:
        again = []
        start = 0
        while start < len(pending):
            stop, nrows = start, 0
            while stop < len(pending) and (stop == start or nrows + int(active[pending[stop]].sum()) <= MAX_BATCH_ROWS):
                nrows += int(active[pending[stop]].sum())
                stop += 1
            part = pending[start:stop]
            sols = _witness_lps([(blocks[i][0], blocks[i][1][active[i]]) for i in part], scale)
            if stats is not None:
                stats["lp_calls"] = stats.get("lp_calls", 0) + 1
            for i, (b, lp_margin) in zip(part, sols):
                a, o = blocks[i]
                margins = (a[None] - o) @ b
                if lp_margin > eps:
                    viol = np.flatnonzero((margins < lp_margin - 1e-12 * scale) & ~active[i])
                    if viol.size:
                        add = max(8, a.size)
                        active[i][viol[np.argsort(margins[viol], kind="stable")[:add]]] = True
                        again.append(i)
                        continue
                margin = float(margins.min())
                out[i] = (None, min(margin, lp_margin)) if (lp_margin <= eps or margin <= eps) else (b, margin)
            start = stop
        pending = again
    if stats is not None:
        stats["lps"] = stats.get("lps", 0) + len(active)
    return out


def find_witness(alpha, others, epsilon: float = DEFAULT_EPSILON):
    """A belief where ``alpha`` beats every vector of ``others`` by more than ε (or None), and
    the margin there; one block of :func:`find_witnesses`."""
    return find_witnesses([(alpha, others)], epsilon)[0]


def _best_at(b, V, idx, tol):
    """Index (into ``idx``) of the best vector at ``b``; ties to the lexicographic maximum."""
    vals = V[idx] @ b
    top = vals >= vals.max() - tol
    cand = np.flatnonzero(top)
    if cand.size == 1:
        return int(cand[0])
    W = V[idx[cand]]
    order = np.lexsort(W.T[::-1])          # ascending lexicographic (first component primary)
    return int(cand[order[-1]])


def _seed_beliefs(S: int, n: int, rng) -> np.ndarray:
    """Corners, the centre and ``n`` Dirichlet(1) beliefs of the simplex, shape (S + 1 + n, S)."""
    return np.vstack([np.eye(S), np.full((1, S), 1.0 / S), rng.dirichlet(np.ones(S), size=n)])


def _lark(V, epsilon, stats, seeds, witnesses) -> dict:
    """Lark's filter in batched rounds; {index of a kept vector: a belief where it is best}."""
    n, S = V.shape
    if n <= 1:
        return {i: np.full(S, 1.0 / S) for i in range(n)}
    tie = 1e-12 * _scale(V)
    points = _seed_beliefs(S, seeds, np.random.default_rng(0))
    if witnesses:
        points = np.vstack([points, np.asarray(witnesses)])
    allidx = np.arange(n)
    kept: dict = {}
    for b in points:
        kept.setdefault(_best_at(b, V, allidx, tie), b)
    W = [i for i in range(n) if i not in kept]
    while W:
        per = max(1, MAX_BATCH_ROWS // max(1, len(kept)))
        batch = W[-per:]
        sols = find_witnesses([(V[i], V[list(kept)]) for i in batch], epsilon, stats)
        pool = np.array(W)
        gone = set()
        for i, (b, _) in zip(batch, sols):
            if b is None:
                gone.add(i)
                continue
            j = int(pool[_best_at(b, V, pool, tie)])
            if j not in kept:
                kept[j] = b
                gone.add(j)
        W = [i for i in W if i not in gone]
    if witnesses is not None:
        witnesses.extend(kept.values())
    return kept


def lark_filter(V, epsilon: float = DEFAULT_EPSILON, stats: dict | None = None,
                seeds: int = 64, witnesses: list | None = None) -> np.ndarray:
    """Indices of the parsimonious subset of ``V`` (Lark's algorithm); sorted ascending.

    Vectors best (lexicographic ties) at the corners, the centre, ``seeds`` fixed random beliefs
    and the beliefs of ``witnesses`` are kept without an LP — the best vector at any belief is
    useful. The others cost one witness LP each against the kept set (batched). The beliefs
    where kept vectors are best are appended to ``witnesses`` (a list) when given.
    """
    V = np.asarray(V, float)
    return np.array(sorted(_lark(V, epsilon, stats, seeds, witnesses)), dtype=np.intp)


def prune(V, epsilon: float = DEFAULT_EPSILON, final_check: bool = False,
          stats: dict | None = None, witnesses: list | None = None) -> np.ndarray:
    """Indices of a minimal subset of ``V`` with the same upper surface (within ε).

    Pointwise-dominance pre-filter, then Lark's filter (:func:`lark_filter`). With
    ``final_check`` every kept vector must beat all other kept vectors by more than ε at some
    belief: first at the belief where the filter found it (no LP), else by a witness LP; when
    several fail they are dropped one at a time (a failing vector is re-tested after each drop),
    so every survivor has δ > ε against the final set.
    """
    V = np.asarray(V, float)
    if len(V) <= 1:
        return np.arange(len(V))
    idx = np.flatnonzero(~pointwise_dominated(V))
    found = _lark(V[idx], epsilon, stats, 64, witnesses)
    order = sorted(found)
    if final_check and len(order) > 1:
        K = V[idx[order]]
        P = np.array([found[j] for j in order])
        vals = P @ K.T                                   # vals[j, k] = b_j · α_k
        own = np.diag(vals).copy()
        np.fill_diagonal(vals, -np.inf)
        eps = epsilon * _scale(K)
        keep = list(range(len(order)))
        suspects = [int(j) for j in np.flatnonzero(own - vals.max(axis=1) <= eps)]
        while suspects:
            sols = find_witnesses([(K[j], K[[k for k in keep if k != j]]) for j in suspects],
                                  epsilon, stats)
            failed = [j for j, (b, _) in zip(suspects, sols) if b is None]
            if not failed:
                break
            keep.remove(failed[0])
            suspects = failed[1:]
        order = [order[k] for k in keep]
    return idx[np.array(order, dtype=np.intp)]


def dominated_by_lp(V, epsilon: float = 0.0, batched: bool = True) -> list[tuple[int, float]]:
    """Vectors of ``V`` that an LP finds dominated by the others: ``(index, margin)`` pairs.

    A minimal set gives ``[]``. Each vector is tested against all the others, in one
    block-diagonal LP (``batched``) or one LP per vector.
    """
    V = np.asarray(V, float)
    blocks = [(V[i], np.delete(V, i, axis=0)) for i in range(len(V))]
    if batched:
        sols = find_witnesses(blocks, epsilon)
    else:
        sols = [find_witnesses([blk], epsilon)[0] for blk in blocks]
    return [(i, margin) for i, (b, margin) in enumerate(sols) if b is None]
