r"""The union over actions, Γ_t = prune(∪_a Γ^a), seeded by each vector's own witness.

Every Γ^a arrives pruned within its own action (the cross-sums of incremental pruning leave each
vector α with a witness w_α, a belief where α is best in Γ^a). α is then best in the union at w_α
iff no vector of another action beats it there, so the beliefs {w_α} are where the union's vectors
are found without an LP — but testing all of them against all of U = ∪_a Γ^a is an |U| × |U|
product (aloha-10max at H = 4: 78,086 × 78,086 × 30). Restricted to what can matter:

1. the *strong* set S_1: the vectors best at the corners and at ``points`` (the previous epoch's
   witnesses), |S_1| ≤ S + |points|, each kept with its point (as :func:`solvers.prune.prune`
   seeds);
2. w_α beaten at all by a vector of S_1 other than α (b·β > b·α for some β ∈ S_1): α is not the
   best of U at w_α, and the point is dropped (the best vector there is not searched — it is
   found by an LP later if it is needed). One (|U| × |S_1|) product; at aloha H = 4 this leaves
   5,464 of 78,086 beliefs (and 1,978 of 5,023 at shuttle H = 12);
3. the remaining w_α against all of U (chunked): the best vector at each is kept with the point
   where its lead is largest;
4. Lark's filter (:mod:`solvers.prune.lark`) from those kept vectors on the rest — each candidate
   tested by LP against the kept set, certificates discarding what they cover, pointwise
   dominance by a kept vector first — and the final check, as :func:`solvers.prune.prune` with
   ``final_check=True``: every kept vector has δ > ε against the others, every dropped one had
   δ ≤ ε against a subset of the result.

Only the seeding differs from ``prune(∪ Γ^a, final_check=True, points=…)``: which vectors start
the kept set (each of them is the best vector of U at a belief, as there), so the result meets the
same guarantee, and differs from it only where ε-ties are decided in another order.
"""

from __future__ import annotations

import numpy as np

from solvers.prune.lark import CHUNK_FLOATS, _best_at_points, _distinct, _final_check, _lark, _seeded, prune
from solvers.prune.region_lp import DEFAULT_EPSILON

__all__ = ["prune_union"]


def prune_union(sets, epsilon: float = DEFAULT_EPSILON, own=None, stats: dict | None = None,
                witnesses: list | None = None, points=None) -> np.ndarray:
    """Indices (ascending, into ``np.concatenate(sets)``) of prune(∪ sets) at ε, with the final check.

    ``own``: for each set, an array (len(set), S) of beliefs where each of its vectors is best in
    its own set (its witness), or None when not known for that set. ``points``, ``witnesses``,
    ``stats`` as in :func:`solvers.prune.prune`. Two states, or no own witness at all: that
    function on the concatenation.
    """
    V = np.concatenate([np.asarray(G, float) for G in sets])
    S = V.shape[1]
    if own is None or S <= 2 or len(V) <= 1 or all(w is None for w in own):
        return prune(V, epsilon, final_check=True, stats=stats, witnesses=witnesses, points=points)
    idx = _distinct(V)
    W = np.full((len(V), S), np.nan)
    start = 0
    for G, w in zip(sets, own):
        if w is not None and len(w) == len(G):
            W[start:start + len(G)] = w
        start += len(G)
    U = V[idx]
    has = ~np.isnan(W[idx]).any(axis=1)
    P = np.eye(S) if points is None or not len(points) else np.vstack([np.eye(S), np.asarray(points, float)])
    known = _seeded(U, P)
    rows = np.flatnonzero(has)
    n_own = _own_witness_seeds(U, W[idx][rows], rows, known)
    found = _lark(U, epsilon, stats, None, known=known)
    order = sorted(found)
    if len(order) > 1:
        order = _final_check(U, order, found, epsilon, stats)
    if stats is not None:
        stats["union_own_seeds"] = stats.get("union_own_seeds", 0) + n_own
        stats["union_seeded"] = stats.get("union_seeded", 0) + len(known)
    if witnesses is not None:
        witnesses.extend(found[j] for j in order if found[j] is not None)
    return idx[np.array(order, dtype=np.intp)]


def _own_witness_seeds(U, Wu, rows, known: dict) -> int:
    """Add to ``known`` the best vector of U at each own witness Wu[t] (of vector rows[t]) that no
    vector of ``known`` (the strong set) other than rows[t] beats there, with the witness where its
    lead is largest. Returns how many witnesses were evaluated against all of U."""
    strong = np.array(sorted(known), dtype=np.intp)
    own_val = np.einsum("ij,ij->i", U[rows], Wu)
    beaten = np.zeros(len(rows), bool)
    step = max(1, CHUNK_FLOATS // max(1, len(strong)))
    for lo in range(0, len(rows), step):          # a strong vector other than α better at w_α
        vals = Wu[lo:lo + step] @ U[strong].T
        vals[strong[None, :] == rows[lo:lo + step, None]] = -np.inf
        beaten[lo:lo + step] = vals.max(axis=1) > own_val[lo:lo + step]
    Pw = Wu[~beaten]
    if len(Pw):
        arg, gap = _best_at_points(U, Pw, margins=True)
        for k, b in _seeded_from(arg, gap, Pw).items():
            known.setdefault(k, b)
    return int(len(Pw))


def _seeded_from(arg, gap, P) -> dict:
    """{vector best at some row of P: the row where its lead is largest} from (argmax, gap)."""
    o = np.argsort(-gap, kind="stable")
    first = np.unique(arg[o], return_index=True)[1]
    return {int(arg[o[f]]): P[o[f]] for f in np.sort(first)}
