r"""Lattice properties decided from value *intervals* (method ``bounded``).

A set function known only up to intervals, :math:`L(\mathfrak a) \le f(\mathfrak a) \le U(\mathfrak a)`
on a down-closed family of sets (all sets of at most ``K'`` elements), is

* **submodular on the family** when every local inequality
  :math:`f(X{+}e) + f(X{+}e') \ge f(X{+}e{+}e') + f(X)` holds for every f inside the intervals:
  :math:`\max\text{viol} = U(X{+}e{+}e') + U(X) - L(X{+}e) - L(X{+}e') \le` the band; on a
  down-closed family the local inequalities imply every diminishing-returns inequality
  :math:`\Delta(e\mid X) \ge \Delta(e \mid Y)`, X ⊆ Y, |Y ∪ {e}| ≤ K' (chain X to Y one element at a
  time; :func:`apverify.setfun.check_submodular_local`);
* **not submodular** when some inequality fails for every f inside the intervals:
  :math:`\min\text{viol} = L(X{+}e{+}e') + L(X) - U(X{+}e) - U(X{+}e') >` the band;
* **monotone** when :math:`\max(U(X) - L(X{+}e)) \le` the band, not monotone when
  :math:`\min(L(X) - U(X{+}e)) >` the band;

and undecided otherwise. The band is the one of :func:`apverify.setfun.decide_at_most` (relative
``tol`` times max(1, max |f|), ×100 above for a failure and ÷100 below for a pass), so a decision
here is the decision the exhaustive tree would reach on the same inequality: the intervals are
sound (:mod:`solvers.value_bounds`), the true value lies inside them, and the band absorbs the
tree's own rounding.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from apverify.setfun import DEFAULT_BAND, DEFAULT_TOL

__all__ = ["IntervalLattice", "decide_intervals"]


class IntervalLattice:
    """The local inequalities of a down-closed family ``sets`` (sorted tuples), as index arrays."""

    def __init__(self, sets: Sequence[tuple]):
        self.sets = [tuple(s) for s in sets]
        index = {s: i for i, s in enumerate(self.sets)}
        self.max_size = max((len(s) for s in self.sets), default=0)
        elements = sorted({e for s in self.sets for e in s})
        quads, pairs = [], []
        for X in self.sets:
            iX = index[X]
            xs = set(X)
            free = [e for e in elements if e not in xs]
            ext = {}
            for e in free:
                j = index.get(tuple(sorted(X + (e,))))
                if j is not None:
                    ext[e] = j
                    pairs.append((iX, j, e))
            keys = sorted(ext)
            for a in range(len(keys)):
                for b in range(a + 1, len(keys)):
                    e1, e2 = keys[a], keys[b]
                    j = index.get(tuple(sorted(X + (e1, e2))))
                    if j is not None:
                        quads.append((iX, ext[e1], ext[e2], j, e1, e2))
        self.quads = np.asarray(quads, dtype=np.intp).reshape(-1, 6)
        self.pairs = np.asarray(pairs, dtype=np.intp).reshape(-1, 3)

    @property
    def n_inequalities(self) -> dict:
        return {"submodular": len(self.quads), "monotone": len(self.pairs)}


def decide_intervals(lattice: IntervalLattice, L, U, prop: str, *, tol: float | None = None,
                     band: float | None = None, rounding_only: bool = False) -> dict:
    """Decide ``prop`` ("submodular" or "monotone") for one set function given by intervals.

    ``rounding_only``: the intervals are the exact expansion to the horizon, their widths only the
    floating-point allowance of :mod:`solvers.value_bounds` (``Bounds.complete``). Their midpoints
    are then the float values the exhaustive tree computes, up to rounding, and an inequality
    *holds* by the tree's own rule on them (violation at the midpoints within ``tol``/band, the band
    being there for exactly this rounding); a failure still needs every value inside the intervals
    to fail. Without it, an inequality that holds with equality (common: sensors that do not
    interact) could never be decided, its allowance being the sum of four widths.

    Returns ``status`` (holds / fails / undecided), ``min_violation`` (the largest violation that
    every f inside the intervals has: > band ⇒ fails), ``max_violation`` (the largest any f could
    have: ≤ band ⇒ holds), the tolerance used, the widest interval of the inequalities left
    undecided, and a ``witness`` (X, Y, e and the interval numbers) for a failure.
    """
    L = np.asarray(L, float)
    U = np.asarray(U, float)
    tol = DEFAULT_TOL if tol is None else float(tol)
    band = DEFAULT_BAND if band is None else float(band)
    scale = max(1.0, float(np.max(np.abs(np.r_[L, U]))) if L.size else 1.0)
    abs_tol = tol * scale
    sets = lattice.sets
    if prop == "submodular":
        q = lattice.quads
        if len(q) == 0:
            return {"status": "holds", "vacuous": True, "n_inequalities": 0}
        iX, i1, i2, i12 = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
        lo = L[i12] + L[iX] - U[i1] - U[i2]
        hi = U[i12] + U[iX] - L[i1] - L[i2]
        width = (U - L)[q[:, :4]].max(axis=1)
    elif prop == "monotone":
        p = lattice.pairs
        if len(p) == 0:
            return {"status": "holds", "vacuous": True, "n_inequalities": 0}
        iX, iY = p[:, 0], p[:, 1]
        lo = L[iX] - U[iY]
        hi = U[iX] - L[iY]
        width = (U - L)[p[:, :2]].max(axis=1)
    else:
        raise ValueError(f"prop: expected 'submodular' or 'monotone', found {prop!r}")
    if rounding_only:
        M = 0.5 * (L + U)
        hi = (M[i12] + M[iX] - M[i1] - M[i2]) if prop == "submodular" else (M[iX] - M[iY])
    k_fail = int(np.argmax(lo))
    fails = lo[k_fail] > abs_tol * band
    holds = bool(np.all(hi <= abs_tol / band))
    status = "fails" if fails else ("holds" if holds else "undecided")
    out = {"status": status, "n_inequalities": int(len(lo)), "tolerance": abs_tol, "band": band,
           "min_violation": float(lo[k_fail]), "max_violation": float(hi.max()),
           "n_undecided": int(np.sum((hi > abs_tol / band) & (lo <= abs_tol * band)))}
    open_ = (hi > abs_tol / band) & ~(lo > abs_tol * band)
    if open_.any():
        j = int(np.argmax(np.where(open_, width, -np.inf)))
        out["widest_undecided_width"] = float(width[j])
    if fails:
        if prop == "submodular":
            x, a, b, ab, e1, e2 = (int(v) for v in lattice.quads[k_fail])
            out["witness"] = {"X": list(sets[x]), "Y": list(sets[b]), "e": e1,
                              "numbers": {"gain_X_upper": float(U[a] - L[x]), "gain_Y_lower": float(L[ab] - U[b]),
                                          "violation_at_least": float(lo[k_fail])},
                              "intervals": {str(list(sets[i])): [float(L[i]), float(U[i])] for i in (x, a, b, ab)}}
        else:
            x, y, e = (int(v) for v in lattice.pairs[k_fail])
            out["witness"] = {"X": list(sets[x]), "Y": list(sets[y]), "e": e,
                              "numbers": {"violation_at_least": float(lo[k_fail])},
                              "intervals": {str(list(sets[i])): [float(L[i]), float(U[i])] for i in (x, y)}}
    return out


def epsilon_intervals(lattice: IntervalLattice, L, U) -> dict:
    r"""The smallest ε for which f is ε-submodular on the family (the definition before Lemma 8,
    :func:`apverify.setfun.epsilon_submodularity`), known up to an interval from f's intervals:

    .. math:: \varepsilon(f) = \max\bigl(0, \max_{M \subsetneq N,\ e \notin N}
              [\Delta(e \mid N) - \Delta(e \mid M)]\bigr) \in [\varepsilon_{lo}, \varepsilon_{hi}],

    each pair's term lying between :math:`L(N{+}e) - U(N) - U(M{+}e) + L(M)` and
    :math:`U(N{+}e) - L(N) - L(M{+}e) + U(M)`, so the maximum of the true terms lies between the
    maxima of those ends. The inner maximum over :math:`M \subsetneq N` is a subset-max, computed
    by a dynamic programme over the down-closed family by size (never by listing the pairs).

    Returns ``eps_lower``, ``eps_upper`` (both ≥ 0), ``n_pairs`` (the (N, e) with N + e in the
    family and N ≠ ∅) and a ``witness`` (M, N, e) of the lower end when it is positive.
    """
    L = np.asarray(L, float)
    U = np.asarray(U, float)
    sets = lattice.sets
    index = {s: i for i, s in enumerate(sets)}
    elements = sorted({e for s in sets for e in s})
    pos = {e: j for j, e in enumerate(elements)}
    n, F = len(elements), len(sets)
    neg = -np.inf
    # h(M, e) for the two ends: U(M) - L(M+e) (upper) and L(M) - U(M+e) (lower); -inf where M+e is absent
    ext = np.full((F, n), -1, dtype=np.intp)
    for i, s in enumerate(sets):
        xs = set(s)
        for e in elements:
            if e not in xs:
                j = index.get(tuple(sorted(s + (e,))))
                if j is not None:
                    ext[i, pos[e]] = j
    has = ext >= 0
    jj = np.where(has, ext, 0)
    h_hi = np.where(has, U[:, None] - L[jj], neg)
    h_lo = np.where(has, L[:, None] - U[jj], neg)
    # strict-subset maxima, by size: g(N) = max over x in N of max(h(N - x), g(N - x))
    g_hi = np.full((F, n), neg)
    g_lo = np.full((F, n), neg)
    arg_lo = np.full((F, n), -1, dtype=np.intp)
    for i in sorted(range(F), key=lambda k: len(sets[k])):
        s = sets[i]
        for x in s:
            k = index.get(tuple(y for y in s if y != x))
            if k is None:
                continue
            cand_hi = np.maximum(h_hi[k], g_hi[k])
            g_hi[i] = np.maximum(g_hi[i], cand_hi)
            better = h_lo[k] >= g_lo[k]
            cand_lo = np.where(better, h_lo[k], g_lo[k])
            cand_arg = np.where(better, k, arg_lo[k])
            take = cand_lo > g_lo[i]
            g_lo[i] = np.where(take, cand_lo, g_lo[i])
            arg_lo[i] = np.where(take, cand_arg, arg_lo[i])
    top_hi = np.where(has, U[jj] - L[:, None] + g_hi, neg)
    top_lo = np.where(has, L[jj] - U[:, None] + g_lo, neg)
    valid = has & np.isfinite(g_hi)
    n_pairs = int(valid.sum())
    if n_pairs == 0:
        return {"eps_lower": 0.0, "eps_upper": 0.0, "n_pairs": 0, "vacuous": True}
    eps_hi = float(max(0.0, np.max(top_hi[valid])))
    flat = int(np.argmax(np.where(valid, top_lo, neg)))
    iN, ie = divmod(flat, n)
    eps_lo = float(max(0.0, top_lo[iN, ie]))
    out = {"eps_lower": eps_lo, "eps_upper": eps_hi, "n_pairs": n_pairs,
           "widest": float(np.max(U - L)) if F else 0.0}
    if eps_lo > 0:
        iM, e = int(arg_lo[iN, ie]), elements[ie]
        out["witness"] = {"M": list(sets[iM]), "N": list(sets[iN]), "e": e,
                          "gain_M_upper": float(U[ext[iM, ie]] - L[iM]),
                          "gain_N_lower": float(L[ext[iN, ie]] - U[iN]), "excess_at_least": eps_lo}
    return out


def greedy_sets(lattice: IntervalLattice, L, U, K: int, tau: float) -> list:
    """Every set that Algorithm 1 (``greedy-argmax``, K steps, each adding the element of largest
    gain) can return on some f inside the intervals, under any tie rule within ``tau``: from each
    current set Y, every e with :math:`U(Y{+}e) \\ge \\max_j L(Y{+}j) - \\tau` is followed (the gains
    share f(Y), so they compare as f(Y + e)); branches are merged by set. A step with no extension
    in the family ends that branch (as the tree's greedy stops when no feasible element is left)."""
    L = np.asarray(L, float)
    U = np.asarray(U, float)
    index = {s: i for i, s in enumerate(lattice.sets)}
    elements = sorted({e for s in lattice.sets for e in s})
    current, done = {()}, set()
    for _ in range(K):
        nxt = set()
        for Y in current:
            ys = set(Y)
            js = [index[t] for t in (tuple(sorted(Y + (e,))) for e in elements if e not in ys) if t in index]
            if not js:
                done.add(Y)
                continue
            js = np.asarray(js)
            best = float(np.max(L[js]))
            nxt.update(lattice.sets[j] for j in js[U[js] >= best - tau])
        current = nxt
        if not current:
            break
    return sorted(current | done)
