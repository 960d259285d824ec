r"""Restricted-region pruning of a cross-sum A ⊕ B (Cassandra, Littman & Zhang 1997; Feng &
Zilberstein 2004): one LP per pair over the intersection of its two vectors' regions."""

from __future__ import annotations

import numpy as np

from solvers.prune import simplex
from solvers.prune.lark import CHUNK_FLOATS, _distinct, _lark, prune
from solvers.prune.region_lp import CERT_SLACK, DEFAULT_EPSILON
from solvers.prune.simplex import _batch_lp, max_excess, sorted_unique

__all__ = ["prune_cross_sum"]

#: LPs per batch of the cross-sum's region LPs (they share one column block, see below).
RR_BATCH = 64
#: Reuse each certificate of r ≤ 0 for the other open pairs of its row and column.
RR_SKIP = True
#: How: "batch" — the certificates of a batch of LPs tested together after the batch's verdicts,
#: one vectorised pass over every (certificate, open pair of its row or column); "each" — one
#: certificate at a time as its verdict comes, narrowed state by state (session 9). The same
#: pairs are dropped either way (a mark only ever drops an open pair, and a pair of the batch
#: itself gets its own verdict first); only the count of skips can differ.
RR_REUSE = "batch"


def _gaps(P: np.ndarray, V: np.ndarray):
    """(argmax, best − second best) of V's values at each row of P (+inf with one vector), in
    chunks of ``CHUNK_FLOATS`` values (cache-sized)."""
    arg = np.empty(len(P), dtype=np.intp)
    if len(V) == 1:
        arg[:] = 0
        return arg, np.full(len(P), np.inf)
    gap = np.empty(len(P))
    step = max(1, CHUNK_FLOATS // len(V))
    for lo in range(0, len(P), step):
        vals = P[lo:lo + step] @ V.T
        r = np.arange(len(vals))
        a = vals.argmax(axis=1)
        best = vals[r, a]
        vals[r, a] = -np.inf                     # the second best: the best of the others
        arg[lo:lo + step] = a
        gap[lo:lo + step] = best - vals.max(axis=1)
    return arg, gap


def _own_gaps(P: np.ndarray, V: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """b_t·V_{i_t} − max_{k≠i_t} b_t·V_k for each row b_t of P and i_t of ``rows``, in float64
    (+inf with one vector): from the two largest values at each belief (one product)."""
    if len(V) == 1:
        return np.full(len(P), np.inf)
    vals = P @ V.T                                   # (k, n)
    t = np.arange(len(P))
    own = vals[t, rows]
    vals[t, rows] = -np.inf
    return own - vals.max(axis=1)


def _nearest_other(V: np.ndarray):
    """For each row i of V: min over k ≠ i of max_s (V_i − V_k)(s), and that k (+inf, 0 for one
    row), in chunks of ~4M entries."""
    n, S = V.shape
    val, arg = np.full(n, np.inf), np.zeros(n, dtype=np.intp)
    if n < 2:
        return val, arg
    chunk = max(1, int(4e6 // max(1, n * S)))
    for lo in range(0, n, chunk):
        hi = min(n, lo + chunk)
        G = max_excess(V[lo:hi], V)
        G[np.arange(hi - lo), np.arange(lo, hi)] = np.inf
        arg[lo:hi] = G.argmin(axis=1)
        val[lo:hi] = G[np.arange(hi - lo), arg[lo:hi]]
    return val, arg


def prune_cross_sum(A, B, epsilon: float = DEFAULT_EPSILON, stats: dict | None = None,
                    witnesses: list | None = None, points=None) -> np.ndarray:
    r"""Indices (ascending, into ``cross_sum(A, B)``: i·|B| + j) of the pairs of A ⊕ B kept at ε,
    by restricted-region LPs, one per pair, with |A| + |B| − 2 constraints instead of |A ⊕ B|.

    For x = α_i + β_j and any other pair, b·x − b·(α' + β') ≥ min(g_A, g_B, g_A + g_B) with
    g_A(b) = b·α_i − max_{α'≠α_i} b·α' (and g_B likewise), with equality for the best other
    pair; so wherever the margin of x against X ∖ {x} is positive it equals min(g_A, g_B), and
    for ε ≥ 0

    .. math:: δ(x, X ∖ \{x\}) > ε \iff r_{ij} = \max_{b ∈ Δ} \min(g_A(b), g_B(b)) > ε,

    the region LP of a = α_i against Q_{ij} = (A ∖ {α_i}) ∪ {α_i + β' − β_j : β' ≠ β_j}. The pairs
    are solved in row-major order (ℓ, then m), max(``RR_BATCH``, min(|B|, 4·RR_BATCH)) open pairs a
    batch (about one row ℓ when |B| ≥ RR_BATCH), by :func:`_batch_lp`: the shared columns A with
    α_i masked out, and the block B − β_j + α_i given as B plus an offset per LP (A is the larger
    of the two sets; the roles are swapped otherwise). The LPs of a batch share a working set —
    the ``WORKING_COLUMNS`` vectors of A nearest to dominating their α_i — and generate the rest of
    A's columns; each starts from its column of least max_s (a − c)(s) (over B for all pairs at
    once, over A per batch). Every answer is
    re-checked in float64:

    * kept (order-free, no later LP can undo it): the re-evaluated min(g_A, g_B) at the LP's
      belief — or at a belief passed in ``points`` (the pair best there needs no LP) — exceeds ε;
    * dropped: the LP's certificate proves r ≤ 0 up to float64 rounding (max(a − μ) ≤ 0,
      μ ∈ conv(Q_ij)). Every pair with r > 0 is kept or decided below, and the pairs with r > 0
      cover the upper surface of X (where A's and B's maximisers are unique — a dense set, A and B
      having no duplicates — the best pair has r > 0), so nothing of value is lost;
    * everything else — ε-ties (0 < r ≤ ε, where the order-free rule would drop both of two
      near-equal vectors), LPs the batch did not finish or whose answer does not certify — goes
      to Lark's rule against the kept set K, in index order, by HiGHS through :func:`_decide`:
      kept iff δ(x, K) > ε (K grows), so a dropped one is within ε of conv(K_final) as in
      :func:`prune`; an LP nothing certifies keeps its pair.

    A or B with duplicate rows (or S ≤ 2) are left to :func:`prune` on the cross-sum.
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    nA, S = A.shape
    nB = len(B)
    if S <= 2 or nA * nB <= 1 or len(_distinct(A)) < nA or len(_distinct(B)) < nB:
        X = (A[:, None, :] + B[None, :, :]).reshape(-1, S)
        return prune(X, epsilon, stats=stats, witnesses=witnesses, points=points)
    swap = nB > nA                               # L: the larger set, M the smaller
    L, M = (B, A) if swap else (A, B)
    run = _RegionPairs(L, M, epsilon, points)
    run.solve_open_pairs()
    st2 = run.resolve_ties()
    if stats is not None:
        # this stage's counts, then everything Lark's filter counted (lps, fallbacks, failures,
        # exact decisions and their time, certificate skips)
        for key, v in (("lps", run.lps), ("rr_seeded", run.seeded), ("rr_ties", run.ties),
                       ("certificate_skips", run.skipped), ("lp_fallbacks", run.fallbacks), *st2.items()):
            stats[key] = stats.get(key, 0) + v
    wit = run.wit
    keys = sorted(wit)
    idx = np.array([(m * nB + l) if swap else (l * nB + m) for l, m in keys], dtype=np.intp)
    o = np.argsort(idx)
    if witnesses is not None:
        witnesses.extend(wit[keys[q]] for q in o if wit[keys[q]] is not None)
    return idx[o]


class _RegionPairs:
    """The pairs (ℓ, m) of L ⊕ M and their verdicts (``decided``: 1 kept, −1 dropped, 0 open;
    ``wit``: {kept pair: witness belief}), decided as :func:`prune_cross_sum` describes."""

    def __init__(self, L, M, epsilon, points):
        nL, S = L.shape
        nM = len(M)
        self.L, self.M, self.epsilon, self.S, self.nL, self.nM = L, M, epsilon, S, nL, nM
        self.decided = np.zeros((nL, nM), np.int8)
        self.wit: dict = {}
        self.lps = self.fallbacks = self.skipped = 0
        self.rest: list = []                     # (ℓ, m) for Lark's rule
        self.pending: list = []                  # (ℓ, m, support) of certificates within ε
        self._seed(points)
        lo = min(L.min(), L.min() + M.min() - M.max())
        hi = max(L.max(), L.max() + M.max() - M.min())
        self.shift, self.scale = (lo + hi) / 2, max((hi - lo) / 2, 1e-300)
        self.Ls = (L - self.shift) / self.scale
        self.Ms = M / self.scale
        # each LP's start (the column of least max_s (a − c)(s), see _batch_lp): over the block it
        # is max_s (β_m − β_l)(s), for all m at once; over L ∖ {ℓ} max_s (L_ℓ − L_k)(s), for the rows
        # of each batch
        self.gm, self.km = _nearest_other(self.Ms)
        self.LT, self.MT = np.ascontiguousarray(L.T), np.ascontiguousarray(M.T)

    def _seed(self, points) -> None:
        """Pairs best by more than ε at a given belief (the corners and ``points``) need no LP."""
        S, L, M = self.S, self.L, self.M
        if points is not None and len(points):
            P = np.vstack([np.eye(S), np.asarray(points, float).reshape(-1, S)])
        else:
            P = np.eye(S)
        il, gl = _gaps(P, L)
        im, gm = _gaps(P, M)
        g = np.minimum(gl, gm)
        good = np.flatnonzero(g > self.epsilon)
        for p in good[np.argsort(-g[good], kind="stable")]:
            key = (int(il[p]), int(im[p]))
            if key not in self.wit:
                self.wit[key] = P[p]
                self.decided[key] = 1
        self.seeded = len(self.wit)

    def solve_open_pairs(self) -> None:
        """The open pairs' LPs, row-major (ℓ, then m): a batch holds few rows ℓ, so its LPs share
        the columns L ∖ {ℓ} nearest to dominating L_ℓ — the working set priced at every pivot.
        LPs per batch: each has its own (nL + nM − 2) × S block; a batch's arrays stay ~4M floats."""
        decided = self.decided
        order_l, order_m = np.nonzero(decided == 0)
        per_batch = max(RR_BATCH, min(self.nM, 4 * RR_BATCH))
        pos = 0
        while pos < len(order_l):
            ms_, ls_ = [], []
            while pos < len(order_l) and len(ls_) < per_batch:
                if decided[order_l[pos], order_m[pos]] == 0:
                    ms_.append(order_m[pos])
                    ls_.append(order_l[pos])
                pos += 1
            if not ls_:
                break
            self._batch(np.array(ls_), np.array(ms_))

    def _batch(self, ls, ms) -> None:
        """One batch of pairs: LPs by :func:`_batch_lp`, each answer re-checked in float64."""
        L, M, Ls, nL, nM = self.L, self.M, self.Ls, self.nL, self.nM
        eps, shift, scale, decided = self.epsilon, self.shift, self.scale, self.decided
        k = len(ls)
        self.lps += k
        # each LP's columns: L ∖ {ℓ} (shared, ℓ masked out), then L_ℓ + (β' − β_m) for β' ≠ β_m:
        # the block M/r shifted by the LP's own offset (L_ℓ − β_m − c)/r
        mask = np.ones((k, nL + nM), bool)
        mask[np.arange(k), ls] = False
        mask[np.arange(k), nL + ms] = False
        rows_ = sorted_unique(ls)
        g_ = max_excess(Ls[rows_], Ls)
        g_[np.arange(len(rows_)), rows_] = np.inf
        kl = g_.argmin(axis=1)
        at = np.searchsorted(rows_, ls)
        k0 = np.where(g_[at, kl[at]] <= self.gm[ms], kl[at], nL + self.km[ms])
        near = None
        if nL > 4 * simplex.WORKING_COLUMNS:
            near = np.argpartition(g_, simplex.WORKING_COLUMNS - 1, axis=1)[:, :simplex.WORKING_COLUMNS]
        done, bs, _, mus, sup, lams = _batch_lp(Ls, Ls[ls], mask, weights=True,
                                                block=(self.Ms, (L[ls] - M[ms] - shift) / scale), start=k0,
                                                near=near)
        # the answers re-checked in float64 for the whole batch: beliefs normalised, then
        # min(g_A, g_B) at each from L's and M's values there (two products)
        bs = np.maximum(bs, 0.0)
        tot = bs.sum(axis=1)
        ok = done & (tot > 0) & np.isfinite(tot)
        bs = bs / np.where(ok, tot, 1.0)[:, None]
        rgap = np.minimum(_own_gaps(bs, L, ls), _own_gaps(bs, M, ms))
        certs: list = []
        for t, (ell, m) in enumerate(zip(ls.tolist(), ms.tolist())):
            if ok[t]:
                if rgap[t] > eps:
                    decided[ell, m] = 1
                    self.wit[(int(ell), m)] = bs[t]
                    continue
                bound = float((L[ell] - (mus[t] * scale + shift)).max())
                if bound <= 0.0:
                    decided[ell, m] = -1
                    if RR_SKIP:
                        c = sup[t]
                        if RR_REUSE == "batch":
                            certs.append(self._certificate(ell, m, c[c >= 0], lams[t][c >= 0]))
                        else:
                            self._reuse(ell, m, c[c >= 0], lams[t][c >= 0])
                    continue
                if bound <= eps + CERT_SLACK * scale:
                    # the pairs of the certificate's support: L_k ↔ (k, m), block row q ↔ (ℓ, l)
                    c = sup[t][sup[t] >= 0]
                    self.pending.append((int(ell), m, c[c < nL], c[c >= nL] - nL))
                    continue
            self.fallbacks += 1          # not finished, or its answer does not certify
            self.rest.append((int(ell), m))
        if certs:
            self._reuse_all(certs)

    def _certificate(self, ell, m, c, lam):
        """(ℓ, m, t, u + v, u + Σ λ_l β_l − t L_ℓ, L support, block support) of a certificate of
        r ≤ 0 for (ℓ, m), in :meth:`_reuse`'s notation."""
        L, M, S, nL = self.L, self.M, self.S, self.nL
        lam = lam / lam.sum()
        isL = c < nL                              # columns: L (ℓ masked out), then the block M + (L_ℓ − β_m)
        cL, lamL = c[isL], lam[isL]
        ql = c[~isL] - nL
        lamB = lam[~isL]
        tw = float(lamL.sum())
        u = lamL @ L[cL] if len(cL) else np.zeros(S)
        wB = lamB @ M[ql] if len(ql) else np.zeros(S)
        v = wB - lamB.sum() * M[m]
        return ell, m, tw, u + v, u + wB - tw * L[ell], cL, ql

    def _reuse_all(self, certs) -> None:
        """:meth:`_reuse` for the certificates of one batch at once: every (certificate, open pair
        of its column outside its L support) and (certificate, open pair of its row outside its
        block support), tested together with :meth:`_reuse`'s inequalities and floats."""
        decided, S = self.decided, self.S
        ells = np.array([c[0] for c in certs], dtype=np.intp)
        ms = np.array([c[1] for c in certs], dtype=np.intp)
        tw = np.array([c[2] for c in certs])
        rc = np.array([c[3] for c in certs])
        rr = np.array([c[4] for c in certs])
        open_c = decided[:, ms].T == 0                       # (k, nL): open pairs (ℓ', m_t)
        open_r = decided[ells, :] == 0                       # (k, nM): open pairs (ℓ_t, m')
        for t, c in enumerate(certs):
            open_c[t, c[5]] = False                          # the certificate's own support
            open_r[t, c[6]] = False
        hits = []
        for op, coef, VT_, rhs, col in ((open_c, tw, self.LT, rc, True), (open_r, 1.0 - tw, self.MT, rr, False)):
            order = np.argsort(rhs, axis=1)                  # each certificate's tightest states first
            kk = np.arange(len(certs))
            for step in range(min(2, S)):                    # the first two states on the dense (k, n) table
                st = order[:, step]
                op &= coef[:, None] * VT_[st] <= rhs[kk, st][:, None]
            ti, j = np.nonzero(op)
            for step in range(min(2, S), S):
                if not ti.size:
                    break
                st = order[ti, step]
                ok = coef[ti] * VT_[st, j] <= rhs[ti, st]
                ti, j = ti[ok], j[ok]
            if ti.size:
                hits.append((j, ms[ti]) if col else (ells[ti], j))
        if not hits:
            return
        hl = np.concatenate([h[0] for h in hits])
        hm = np.concatenate([h[1] for h in hits])
        flat = sorted_unique(hl * self.nM + hm)
        hl, hm = flat // self.nM, flat % self.nM
        new = decided[hl, hm] == 0
        decided[hl[new], hm[new]] = -1
        self.skipped += int(new.sum())

    def _reuse(self, ell, m, c, lam) -> None:
        """A certificate of r ≤ 0 for (ℓ, m) — λ on L ∖ {ℓ} (weight t, Σ λ_k L_k = u) and on the
        block (Σ λ_l (β_l − β_m) = v) with t L_ℓ − u − v ≤ 0 — is one for every open (ℓ', m)
        with ℓ' outside its support and t L_ℓ' ≤ u + v, and for every open (ℓ, m') with m' outside
        its support and (1 − t) β_m' ≤ u + Σ λ_l β_l − t L_ℓ (the same λ, componentwise)."""
        decided = self.decided
        _, _, tw, rc, rr, cL, ql = self._certificate(ell, m, c, lam)
        for col, coef, VT_, rhs, axis in ((True, tw, self.LT, rc, cL), (False, 1.0 - tw, self.MT, rr, ql)):
            open_ = (decided[:, m] if col else decided[ell, :]) == 0
            if axis.size:
                open_[axis] = False                  # the certificate's own support
            pool = np.flatnonzero(open_)
            if not pool.size:
                continue
            for st in np.argsort(rhs):               # the tightest states first, on the survivors
                pool = pool[coef * VT_[st, pool] <= rhs[st]]
                if not pool.size:
                    break
            hit = pool
            if not hit.size:
                continue
            if col:
                decided[hit, m] = -1
            else:
                decided[ell, hit] = -1
            self.skipped += int(hit.size)

    def resolve_ties(self) -> dict:
        """Certificates within ε whose support is kept drop their pair (x ≤ μ + ε, μ ∈ conv(K),
        so δ(x, K) ≤ ε); the rest (ε-ties, unfinished or uncertified LPs) by Lark's filter on
        K ∪ rest started from Q = K (each member of K is useful against all of A ⊕ B), so a dropped
        pair is within ε of conv(kept). Returns Lark's counts."""
        decided, rest = self.decided, self.rest
        for ell, m, ks, qs in self.pending:
            if (decided[ks, m] == 1).all() and (decided[ell, qs] == 1).all():
                decided[ell, m] = -1
            else:
                rest.append((ell, m))
        self.ties = len(rest)
        st2: dict = {}
        if rest:
            L, M, wit = self.L, self.M, self.wit
            kept = list(wit)
            V2 = np.array([L[l] + M[m] for l, m in kept + rest]).reshape(-1, self.S)
            found = _lark(V2, self.epsilon, st2, None, known={q: wit[key] for q, key in enumerate(kept)})
            for q, b in found.items():
                if q >= len(kept):
                    wit[rest[q - len(kept)]] = b
        return st2
