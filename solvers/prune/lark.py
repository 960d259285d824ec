r"""Lark's filter (White 1991; pomdp-solve's ``normalPrune``): the parsimonious subset of a set of
α-vectors at ε, with its LPs solved in batches (:func:`solvers.prune.simplex._batch_lp`) and
certified one at a time where a batch's answer does not (:mod:`solvers.prune.region_lp`)."""

from __future__ import annotations

import numpy as np

from solvers.prune.region_lp import (CERT_SLACK, DEFAULT_EPSILON, TIE_EPSILON, _decide, _normaliser, _Region2,
                                     _RegionLP, find_witnesses)
from solvers.prune.simplex import _batch_lp, max_excess
from solvers.prune.two_states import _prune2

__all__ = ["pointwise_dominated", "lark_filter", "prune"]

#: LPs of one batch; the simplex below runs them in lock-step (numpy over the batch axis).
BATCH = 64
#: Order in which Lark's filter tests its candidates: "stride" (every ⌈n/BATCH⌉-th candidate, then
#: the next offset: a batch spreads over the set, so its witnesses seldom fall in a region another
#: member of the same batch takes, whose candidates would be tested again) or "index".
ORDER = "stride"


#: Values per chunk of a (points × vectors) product that is reduced at once: 2 MB, so that the
#: product's output is reduced while in cache (shuttle's union seeding, 8,048 × 5,023 values:
#: 0.10 s in chunks of 2.5e5 against 0.18–0.43 s in chunks of 4e6, CPU, load 7).
CHUNK_FLOATS = 1 << 18


def pointwise_dominated(V, tol: float = 0.0) -> np.ndarray:
    """Mask of vectors componentwise dominated by another: ∃ j ≠ i, V[j] ≥ V[i] − tol.

    Of vectors equal within ``tol`` (mutual dominance) the lowest index survives.
    """
    V = np.asarray(V, float)
    n, S = V.shape
    out = np.zeros(n, dtype=bool)
    chunk = max(1, int(2e7 // max(1, n * S)))
    idx = np.arange(n)
    for lo in range(0, n, chunk):
        hi = min(n, lo + chunk)
        diff = V[None, :, :] - V[lo:hi, None, :]
        ge = (diff >= -tol).all(axis=2)
        le = (diff <= tol).all(axis=2)
        rows = idx[lo:hi, None]
        beats = ge & ((~le) | (idx[None, :] < rows)) & (idx[None, :] != rows)
        out[lo:hi] = beats.any(axis=1)
    if out.all():  # cannot happen without tolerance cycles; keep the best on average
        out[np.argmax(V.sum(axis=1))] = False
    return out

def _lexmax(W: np.ndarray) -> int:
    """Row of W that is lexicographically largest, components equal within TIE_EPSILON."""
    top = np.arange(len(W))
    for s in range(W.shape[1]):
        col = W[top, s]
        top = top[col >= col.max() - TIE_EPSILON]
        if top.size == 1:
            break
    return int(top[0])


def _best(vals: np.ndarray, V: np.ndarray, cand: np.ndarray) -> int:
    """Position in ``cand`` of the best vector at a belief (values ``vals`` of V[cand]); ties
    within TIE_EPSILON go to the lexicographic maximum (pomdp-solve's bestVector)."""
    top = np.flatnonzero(vals >= vals.max() - TIE_EPSILON)
    if top.size == 1:
        return int(top[0])
    return int(top[_lexmax(V[cand[top]])])


def _best_at_points(V: np.ndarray, P: np.ndarray, margins: bool = False):
    """Index of the best vector at each row of P, ties within TIE_EPSILON to the lexicographic
    maximum (then the lowest index), as :func:`_best`; with ``margins`` also the gap from the
    best to the second-best value at each point."""
    n, S = V.shape
    out = np.empty(len(P), dtype=np.intp)
    gap = np.empty(len(P))
    chunk = max(1, CHUNK_FLOATS // max(1, n))
    for lo in range(0, len(P), chunk):
        vals = P[lo:lo + chunk] @ V.T
        r = np.arange(len(vals))
        arg = vals.argmax(axis=1)
        mx = vals[r, arg]
        if n > 1:                                # the second-best value: the best of the others
            vals[r, arg] = -np.inf
            second = vals.max(axis=1)
            vals[r, arg] = mx
        else:
            second = np.full(len(vals), -np.inf)
        multi = np.flatnonzero(second >= mx - TIE_EPSILON)     # another vector tied with the best
        if multi.size:
            T = vals[multi] >= mx[multi, None] - TIE_EPSILON
            for s in range(S):                   # lexicographic, one component at a time
                col = np.where(T, V[:, s][None, :], -np.inf)
                T &= col >= col.max(axis=1, keepdims=True) - TIE_EPSILON
                if not (T.sum(axis=1) > 1).any():
                    break
            arg[multi] = T.argmax(axis=1)
        out[lo:lo + chunk] = arg
        if margins:
            gap[lo:lo + chunk] = mx - second
    return (out, gap) if margins else out


#: Random beliefs tried per candidate vector before any LP: half uniform on the simplex, half
#: near its faces. 0 by default: with the batched LPs (~0.1 ms a candidate) the beliefs cost more
#: than the LPs they save (4x3 H=8, shuttle H=8, aloha H=3 at ε = 1e-6, interleaved: 4.2 s in
#: all at 0, 4.7 s at 1, 6.0 s at 8 per vector); the corners and the beliefs passed in (witnesses
#: of the sets a cross-sum is made of, and of the previous epoch) remain.
POINTS_PER_VECTOR = 0
MAX_POINTS = 4000


def _seed_points(S: int, n: int, points, seed: int) -> np.ndarray:
    """Corners, the given beliefs, and min(MAX_POINTS, POINTS_PER_VECTOR·n) random beliefs (a
    fixed sample per (S, seed), drawn once)."""
    parts = [np.eye(S)]
    if points is not None and len(points):
        parts.append(np.asarray(points, float).reshape(-1, S))
    k = min(MAX_POINTS, POINTS_PER_VECTOR * n)
    if k > 0:
        key = (S, seed)
        pool = _POINT_POOL.get(key)
        if pool is None:
            rng = np.random.default_rng(seed)
            half = MAX_POINTS // 2
            pool = _POINT_POOL[key] = _interleave(rng.dirichlet(np.ones(S), size=half),
                                                  rng.dirichlet(np.full(S, 0.1), size=half))
        parts.append(pool[:k])
    return np.vstack(parts)


def _interleave(A, B):
    """Rows of A and B alternately (so that any prefix has both kinds)."""
    out = np.empty((len(A) + len(B), A.shape[1]))
    out[0::2], out[1::2] = A, B
    return out


_POINT_POOL: dict = {}


def _lark(V: np.ndarray, epsilon: float, stats, points, seed: int = 0, known: dict | None = None) -> dict:
    """Lark's filter; {index of a kept vector: a belief where it is best (or None)}.

    ``known``: {index: belief} of vectors already known to be useful (they start the kept set;
    no seeding at points then)."""
    n, S = V.shape
    if n <= 1:
        return {i: np.full(S, 1.0 / S) for i in range(n)}
    if S == 1:
        return {int(np.argmax(V[:, 0])): np.ones(1)}
    kept = dict(known) if known else _seeded(V, _seed_points(S, n, points, seed))
    run = _LarkFilter(V, epsilon, kept)
    run.filter()
    run.count(stats)
    return run.kept


def _seeded(V, P) -> dict:
    """{vector best at some row of P: the row where its lead is largest}."""
    arg, gap = _best_at_points(V, P, margins=True)
    o = np.argsort(-gap, kind="stable")
    first = np.unique(arg[o], return_index=True)[1]
    return {int(arg[o[f]]): P[o[f]] for f in np.sort(first)}


class _LarkFilter:
    """One run of Lark's filter on V from the kept set ``kept``: every other candidate is tested
    against the kept set Q (``BATCH`` at a time by the batched simplex, one at a time by HiGHS
    where a batch's answer does not certify); no witness → discarded, and its certificate μ
    discards every candidate c ≤ μ + ε; a witness b → the best remaining candidate at b joins Q."""

    def __init__(self, V, epsilon, kept):
        n, S = V.shape
        self.V, self.epsilon, self.S = V, epsilon, S
        self.kept = kept
        self.alive = np.ones(n, dtype=bool)
        self.alive[list(kept)] = False
        self.shift, self.scale = _normaliser(V)
        self.lp = None                           # the HiGHS model, made when a candidate needs it
        self.synced = 0                          # vectors of Q already in the HiGHS model
        self.lps = self.shortcuts = self.fallbacks = 0
        self.qidx = list(kept)
        if self.alive.any():
            self._pointwise()
        order = np.flatnonzero(self.alive)
        if ORDER == "stride" and len(order) > BATCH:
            step = max(1, len(order) // BATCH)
            order = np.concatenate([order[s::step] for s in range(step)])
        self.order = list(order)

    def _pointwise(self) -> None:
        """Candidates pointwise dominated (within ε) by a kept vector need no LP."""
        V, K = self.V, self.V[list(self.kept)]
        cand = np.flatnonzero(self.alive)
        chunk = max(1, int(4e6 // max(1, len(K) * self.S)))
        for lo in range(0, len(cand), chunk):
            c = cand[lo:lo + chunk]
            dom = (max_excess(V[c], K + self.epsilon) <= 0).any(axis=1)
            self.alive[c[dom]] = False

    def keep(self, j, b) -> None:
        self.kept[j] = b
        self.alive[j] = False
        self.qidx.append(j)

    def skip_by(self, mu) -> None:
        """Discard the candidates c ≤ μ + ε componentwise."""
        pool = np.flatnonzero(self.alive)
        if not pool.size:
            return
        lim = mu + self.epsilon
        for st in np.argsort(lim):                   # the tightest states first, on the survivors
            pool = pool[self.V[pool, st] <= lim[st]]
            if not pool.size:
                return
        self.shortcuts += int(pool.size)
        self.alive[pool] = False

    def sequential(self, i) -> None:
        """One candidate by HiGHS against the current Q (fallback and two-state path)."""
        V, S = self.V, self.S
        if self.lp is None:
            self.lp = _Region2(S, self.shift, self.scale) if S == 2 else _RegionLP.get(S, self.shift, self.scale)
        if self.synced < len(self.qidx):
            self.lp.add_many(V[self.qidx[self.synced:]])
            self.synced = len(self.qidx)
        ans = _decide(self.lp, V[i], V[self.qidx], self.epsilon)
        if ans is None:                      # nothing certifies: keep the candidate (safe)
            self.keep(i, None)
            return
        useful, b, _, mu = ans
        if useful:
            pool = np.flatnonzero(self.alive)
            j = int(pool[_best(V[pool] @ b, V, pool)])
            self.keep(j, b)
            if j != i:
                self.order.append(i)         # i is tested again against the larger Q
            return
        self.alive[i] = False
        if mu is not None:
            self.skip_by(mu)

    def filter(self) -> None:
        """Test candidates in ``order`` until none is left alive."""
        pos, order, alive = 0, self.order, self.alive
        batched = self.S > 2 and BATCH > 1
        while pos < len(order):
            if not batched:
                i = order[pos]
                pos += 1
                if alive[i]:
                    self.lps += 1
                    self.sequential(i)
                continue
            batch = []
            while pos < len(order) and len(batch) < BATCH:
                i = order[pos]
                pos += 1
                if alive[i]:
                    batch.append(i)
            if not batch:
                break
            self.lps += len(batch)
            self.batch(batch)

    def batch(self, batch) -> None:
        """One batch of LPs against the current Q, every answer checked in float64 at once: the
        beliefs normalised, every vector's value at each of them (one product), each candidate's
        margin over Q there, and the bound of its certificate."""
        V, eps, shift, scale, alive = self.V, self.epsilon, self.shift, self.scale, self.alive
        qidx = self.qidx
        done, bs, _, mus, _ = _batch_lp((V[qidx] - shift) / scale, (V[batch] - shift) / scale)
        n0 = len(qidx)
        bs = np.maximum(bs, 0.0)
        tot = bs.sum(axis=1)
        ok = done & (tot > 0) & np.isfinite(tot)
        bs = bs / np.where(ok, tot, 1.0)[:, None]
        VB = V @ bs.T                                # (n, k): V's values at the batch's beliefs
        rows = np.asarray(batch)
        margin = VB[rows, np.arange(len(batch))] - VB[qidx].max(axis=0)
        mus = mus * scale + shift
        cert = (V[rows] - mus).max(axis=1) <= eps + CERT_SLACK * scale
        for t, i in enumerate(batch):
            if not alive[i]:
                continue
            if not ok[t]:
                self.fallbacks += 1
                self.sequential(i)
                continue
            if margin[t] > eps:
                pool = np.flatnonzero(alive)
                j = int(pool[_best(VB[pool, t], V, pool)])
                if len(qidx) > n0 and not VB[j, t] - VB[qidx[n0:], t].max() > eps:
                    self.order.append(i)     # a vector kept in this batch covers b: test i again
                    continue
                self.keep(j, bs[t])
                if j != i:
                    self.order.append(i)
                continue
            if cert[t]:
                alive[i] = False
                self.skip_by(mus[t])
                continue
            self.fallbacks += 1
            self.sequential(i)

    def count(self, stats) -> None:
        if stats is None:
            return
        lp = self.lp
        stats["lps"] = stats.get("lps", 0) + self.lps
        stats["certificate_skips"] = stats.get("certificate_skips", 0) + self.shortcuts
        stats["lp_fallbacks"] = stats.get("lp_fallbacks", 0) + self.fallbacks
        stats["lp_failures"] = stats.get("lp_failures", 0) + (0 if lp is None else lp.failures)
        stats["lp_exact"] = stats.get("lp_exact", 0) + (0 if lp is None else lp.exact)
        stats["lp_exact_s"] = stats.get("lp_exact_s", 0.0) + (0.0 if lp is None else lp.exact_s)


def lark_filter(V, epsilon: float = DEFAULT_EPSILON, stats: dict | None = None,
                points=None) -> np.ndarray:
    """Indices of the parsimonious subset of ``V`` (Lark's algorithm); sorted ascending."""
    V = np.asarray(V, float)
    return np.array(sorted(_lark(V, epsilon, stats, points)), dtype=np.intp)


def prune(V, epsilon: float = DEFAULT_EPSILON, final_check: bool = False,
          stats: dict | None = None, witnesses: list | None = None, points=None) -> np.ndarray:
    """Indices (ascending) of the subset of ``V`` that Lark's filter keeps at ``epsilon``.

    ``points``: beliefs whose best vectors are kept without an LP. ``witnesses``: a list to
    which a belief where each kept vector is best is appended. ``final_check``: drop, one at a
    time, kept vectors whose δ against the other kept ones is ≤ ε (see the module docstring).
    """
    V = np.asarray(V, float)
    if len(V) <= 1:
        if witnesses is not None and len(V):
            witnesses.append(np.full(V.shape[1], 1.0 / V.shape[1]))
        return np.arange(len(V))
    idx = _distinct(V)
    if V.shape[1] == 2:
        found = _prune2(V[idx], epsilon, stats)
        final_check = False                      # _prune2's set is already exact
    else:
        found = _lark(V[idx], epsilon, stats, points)
    order = sorted(found)
    if final_check and len(order) > 1:
        order = _final_check(V[idx], order, found, epsilon, stats)
    if witnesses is not None:
        witnesses.extend(found[j] for j in order if found[j] is not None)
    return idx[np.array(order, dtype=np.intp)]


def _distinct(V) -> np.ndarray:
    """Indices (ascending) of the first of each group of exactly equal rows (Lark's filter would
    discard the others by LP)."""
    o = np.lexsort(V.T[::-1])
    new = np.ones(len(V), bool)
    new[1:] = (V[o[1:]] != V[o[:-1]]).any(axis=1)
    return np.sort(o[new])


def _final_check(V, order, found, epsilon, stats) -> list:
    """Drop, in order, the kept vectors with δ ≤ ε against the other kept ones (see
    :func:`prune`). Only suspects are tested: vectors without a witness, or whose lead at their
    witness is ≤ ε. All suspects go to one batch of LPs against all the others; the first that
    fails leaves and the failed ones after it are tested again without it, until none fails —
    the verdicts of a one-at-a-time pass in order (a vector useful against a set is useful
    against any subset)."""
    K = V[order]
    n = len(order)
    has = np.array([found[j] is not None for j in order])
    suspect = ~has
    if has.any():
        W = np.array([found[j] for j, h in zip(order, has) if h])
        rows = np.flatnonzero(has)
        step = max(1, CHUNK_FLOATS // n)
        for lo in range(0, len(rows), step):    # each witness's lead over the other kept vectors
            vals = W[lo:lo + step] @ K.T
            r, t = np.arange(len(vals)), rows[lo:lo + step]
            own = vals[r, t]
            vals[r, t] = -np.inf
            suspect[t[own - vals.max(axis=1) <= epsilon]] = True
    pending = np.flatnonzero(suspect)
    keep = np.ones(n, bool)
    shift, scale = _normaliser(K)
    Ks = (K - shift) / scale
    lps = fallbacks = 0
    while pending.size and keep.sum() > 1:
        mask = keep[None, :] & (np.arange(n)[None, :] != pending[:, None])
        lps += len(pending)
        done, bs, _, mus, sup = _batch_lp(Ks, Ks[pending], mask) if K.shape[1] > 2 else (
            np.zeros(len(pending), bool), None, None, None, None)
        failed, gone = [], []
        for t, k in enumerate(pending):
            verdict = support = None
            if done[t]:
                b = np.maximum(bs[t], 0.0)
                tot = b.sum()
                if tot > 0 and np.isfinite(tot):
                    b = b / tot
                    if float((K[k] - K[mask[t]]).dot(b).min()) > epsilon:
                        verdict, found[order[k]] = True, b
                    elif float((K[k] - (mus[t] * scale + shift)).max()) <= epsilon + CERT_SLACK * scale:
                        verdict, support = False, sup[t][sup[t] >= 0]
            if verdict is None:
                fallbacks += 1
                (b, _), = find_witnesses([(K[k], K[mask[t]])], epsilon, stats)
                verdict = b is not None
                if verdict:
                    found[order[k]] = b
            if verdict:
                continue
            # dominated against all the others; still so after the removals before it in this
            # pass when its certificate uses none of them (else it is tested again)
            if not gone or (support is not None and not np.isin(support, gone).any()):
                gone.append(k)
            else:
                failed.append(k)
        keep[gone] = False
        pending = np.array(failed, dtype=np.intp)
    if stats is not None:
        stats["lps"] = stats.get("lps", 0) + lps
        stats["lp_fallbacks"] = stats.get("lp_fallbacks", 0) + fallbacks
    return [order[k] for k in np.flatnonzero(keep)]

