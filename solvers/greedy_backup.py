r"""Greedy and lazy-greedy maximization of Q(b, ·) inside a point-based backup (paper Section 6).

``greedy-argmax`` (Algorithm 1) builds, for every belief at once, the set 𝔞 one element at a time:

.. math:: 𝔞 ← 𝔞 ∪ \{\arg\max_{e} Δ_Q(e \mid 𝔞)\}, \qquad Δ_Q(e \mid 𝔞) = Q(b, 𝔞 ∪ e) − Q(b, 𝔞),

K times from ∅; with movements (Section 6.4) K + 1 times under the partition matroid "at most K
sensors, exactly one movement" (each step adds a sensor while fewer than K are chosen, or the
movement while none is). Ties go to the lowest element index among gains within ``tol`` of the
best. For non-negative monotone submodular Q(b, ·), Q(b, 𝔞^G) ≥ (1 − 1/e) max_{|𝔞|≤K} Q(b, 𝔞)
(Nemhauser et al. 1978; the paper's Theorem 3).

Posteriors are reused across steps: with conditionally independent sensors the joint
observation columns of 𝔞 ∪ {e} are those of 𝔞 times O_e's columns (a row-wise Kronecker
product), so u^{𝔞∪e}_{(𝐳, z_e)} = u^𝔞_𝐳 ∘ O_e[:, z_e] — one broadcast multiply per step over all
beliefs and candidates, then one BLAS product for the non-trivial rows. With ``sparse``, joint
observations that are impossible in every state are dropped from the stored posteriors (generic:
e.g. two cameras that can never both detect), and candidate posteriors with one non-zero entry —
u_𝐳 single-state, or the reading column O_e[:, z_e] — are not built: their closed-form values
u_𝐳(s) O_e(s, z_e) max_α α(s) are linear in u_𝐳, summed for all pairs by two small products.

Lazy greedy (Minoux 1978) keeps the marginal gains of earlier steps as upper bounds
ρ_e ≥ Δ(e | 𝔞) — valid when Q(b, ·) is submodular — and re-evaluates, per belief, only the
candidates whose bound reaches the best fresh value minus ``tol``; rounds are batched over beliefs:
first each belief's top bound, then every candidate whose bound still reaches the best fresh value
(so a step takes at most two rounds after the first, at a few more evaluations than one-at-a-time
Minoux). On
submodular Q it returns exactly greedy's set, ties included (an element left stale has a bound,
hence a value, below best − tol, so it is not in greedy's tie set either). Where Q(b, ·) is **not**
submodular a stale bound can be too low: lazy greedy may then stop on an element that plain
greedy would not pick; its vector is still an exact backup of the set it picked (so PBVI stays a
lower bound of V*), only the choice — and so the value — may differ from greedy's. To narrow that,
the second round also takes the candidates whose stale bound is within :data:`LAZY_BAND` (5 %) of
the best fresh marginal gain below the best fresh value (a heuristic, not a certificate: it cannot
be one without valid upper bounds; on submodular Q it changes nothing). On the grid of
``benchmarks/greedy_pbvi.py`` it took lazy's largest gap below exhaustive from 1.14 % to 0.72 %
(ring (20, 4), |B| = 1000, h = 10: 0.57 % → 0.44 %, greedy 0.44 %), at the same cost.

The maximizers are the objects :class:`Greedy` and :class:`LazyGreedy` (``select(ctx)``, the
protocol of :mod:`solvers.backup_context`); feasibility is decided element by element (the
budget rule, and the partition matroid with movements), so no list of feasible sets exists.
Reading columns of the form c·1 + δ with δ on one or two states (a camera watching one cell) are
evaluated in rank-r form for S ≥ 128: c (Γu) + Σ_s u(s) δ(s) Γ[:, s], one product Γu per
posterior for all the sensors added to it (``BackupModel.reading_low_rank``).

A *unit* is a group of beliefs that share one set (the factored multi-person value,
V_t(b) = Σ_i V^i_t(b^i)); every belief is its own unit in plain PBVI.
"""

from __future__ import annotations

import numpy as np

from apverify import maximize
from apverify.conventions import TieRule, admissible_elements, greedy_rank
from solvers.backup_context import BackupContext, Selection
from solvers.backup_kernels import grid_rows, pair_rows, row_values
from solvers.backup_model import _BLOCK_FLOATS

#: Lazy greedy also re-evaluates the candidates whose stale bound is within this fraction of the best
#: fresh marginal gain below the best fresh value. Where Q(b, ·) is not submodular (the tangent form:
#: the max over a finite Γ) a marginal gain can grow with the set, so a stale bound is not an upper
#: bound: replayed at ring (20, 4), 398 of 400 of lazy's differing choices were such a gain, e.g.
#: Δ(4 | {3}) = 0.49839 against its stale 0.48629 (2.5 % low). 0 is Minoux's rule. On submodular Q
#: the set is greedy's either way (a re-evaluated value is at most its bound).
LAZY_BAND = 0.05

_LOW_RANK_CHUNK = 1 << 15      # entries of one (pairs × |Γ|) array of the low-rank evaluation (256 KB)

__all__ = ["Greedy", "LazyGreedy", "FactoredPosteriors", "DirectPosteriors", "greedy_select", "set_names",
           "state_tangent_form"]


def state_tangent_form(Gamma: np.ndarray):
    """(a, d), each (k,), when the rows of Γ are exactly {a_q·1 + d_q e_s : q < k, s < S} with every
    d_q ≥ 0 — the per-state tangent sets of −H (``per-state:K``) and the POMDP-IR's α_i(s) = [s = i]
    — compared exactly; else None. Then max_α u·α = max_q (a_q Σu + d_q max_s u(s)) for u ≥ 0."""
    n, S = Gamma.shape
    if S < 3 or n == 0 or n % S:
        return None
    a = np.where(Gamma[:, 0] == Gamma[:, 1], Gamma[:, 0], Gamma[:, 2])   # the value of S − 1 states
    off = Gamma != a[:, None]
    if np.any(off.sum(axis=1) > 1):
        return None
    s = off.argmax(axis=1)
    d = Gamma[np.arange(n), s] - a
    if np.any(d < 0) or not np.all(np.isfinite(Gamma)):
        return None
    keys, inv = np.unique(np.stack([a, d], axis=1), axis=0, return_inverse=True)
    if len(keys) * S != n:
        return None
    hit = np.zeros((len(keys), S), bool)
    hit[inv.reshape(-1), s] = True
    if not np.all(hit | (keys[:, 1] == 0)[:, None]):      # every state once per (a, d) (constant rows: any)
        return None
    return keys[:, 0].copy(), keys[:, 1].copy()


class FactoredPosteriors:
    """u_𝐳 = b' ∘ O_𝔞[:, 𝐳] and O_𝔞[:, 𝐳] of each belief's current set 𝔞_b, shape (n, Z, S).

    Requires conditionally independent sensors (a factored model). Element ``e < N`` is sensor
    e, ``e ≥ N`` movement ``e − N``; slot ``N`` of ``bm.OST`` is the identity sensor.
    """

    def __init__(self, bm, Bp: np.ndarray):
        self.bm, self.Bp = bm, Bp
        nB = Bp.shape[1]
        self.idx = np.arange(nB)
        self.move = np.full(nB, bm.default_movement if bm.M else 0, dtype=np.intp)
        self.Ob = np.ones((nB, 1, bm.S))
        self.real = np.ones((nB, 1), bool)
        self.n_real = np.ones(nB, np.intp)
        self.U = Bp[self.move, self.idx][:, None, :].copy()
        self.chosen = np.zeros((nB, bm.n_elements), bool)
        self.n_sensors = np.zeros(nB, np.intp)
        self.has_move = np.zeros(nB, bool)
        self._ud = None
        self._gu = None                      # (id(Γ), Ud, Γ·Ud, Γᵀ) of the low-rank evaluation
        self._form = None                    # (id(Γ), state_tangent_form(Γ))
        self._tops = None                    # (Ud, its r + 1 largest entries' states and values, sums)
        # With every real reading column positive in every state and every b' with two or more
        # non-zero entries, every posterior u_𝐳 has b''s support: none is single-state, so the
        # non-zero counts are skipped (``row_values(sparse=False)`` is exact on such rows too).
        self.rows_sparse = bool(bm.sparse and not (bm.sensor_split[4] and
                                                   ((Bp != 0).sum(axis=2) > 1).all()))
        # Without movements the split (dense posteriors, Σ of the single-state ones) is kept up
        # to date by ``extend`` instead of being recomputed from U at every step.
        self._compact = self.rows_sparse and not bm.M
        if self._compact:
            d = (self.U != 0).sum(axis=2) > 1                               # (nB, 1)
            self._Ud = self.U * d[:, :, None]
            self._Ws = (self.U * ~d[:, :, None])[:, 0]
            self._od_any = bm.sensor_split[2].any(axis=2)                   # (N + 1, k)

    def future(self, b, e, Gamma, M, stats) -> np.ndarray:
        """F(b, 𝔞_b ∪ {e}) = Σ_𝐳 max_α u_𝐳·α for pairs (b[i], e[i]); F(b, 𝔞_b) if e is None."""
        bm, S = self.bm, self.bm.S
        if e is None:
            stats["candidate_evaluations"] += len(b)
            stats["branches"] += int(self.n_real[b].sum())
            return row_values(self.U[b].reshape(-1, S), Gamma, M, self.rows_sparse,
                              stats=stats).reshape(len(b), -1).sum(1)
        n, Z, nz = len(b), self.U.shape[1], bm.OST.shape[1]
        is_move = e >= bm.N if bm.M else None
        slot = np.where(is_move, bm.N, e) if bm.M else e
        out = np.empty(n)
        per = max(1, _BLOCK_FLOATS // (Z * nz * S))
        for i in range(0, n, per):
            bb, ss = b[i:i + per], slot[i:i + per]
            mm = is_move[i:i + per] if bm.M else None
            moves = mm is not None and mm.any()
            if self.rows_sparse and not moves and self._split(M) is not None:
                out[i:i + per] = self._future_split(bb, ss, Gamma, M, stats)
                continue
            if moves:       # a movement: the current set's readings after another transition
                base = self.U[bb]
                base[mm] = self.Bp[e[i:i + per][mm] - bm.N, bb[mm]][:, None, :] * self.Ob[bb[mm]]
                rows = pair_rows(base, np.arange(len(bb)), bm.OST, ss)
            elif bm.all_readings_low_rank is not None:
                out[i:i + per] = self._future_low_rank(bb, ss, self.U, Gamma, bm.all_readings_low_rank, stats)
                continue
            else:
                rows = pair_rows(self.U, bb, bm.OST, ss)
            out[i:i + per] = row_values(rows, Gamma, M, self.rows_sparse,
                                        stats=stats).reshape(len(bb), -1).sum(1)
        stats["candidate_evaluations"] += n
        stats["branches"] += int(np.dot(self.n_real[b], bm.n_real[slot]))
        return out

    def future_all(self, Gamma, M, stats) -> np.ndarray:
        """F(b, 𝔞_b ∪ {e}) for every belief b and element e, shape (nB, elements): the values
        ``future`` gives for the full grid of pairs (without movements, the same rows, products
        and sums built by one broadcast multiply instead of gathers)."""
        bm, S, nB, N = self.bm, self.bm.S, len(self.idx), self.bm.N
        Z, nz = self.U.shape[1], bm.OST.shape[1]
        split = self.rows_sparse and self._split(M) is not None
        low_rank = bm.reading_low_rank if split else bm.all_readings_low_rank
        if bm.M or low_rank is not None or nB * N > max(1, _BLOCK_FLOATS // (Z * nz * S)):
            n_el = bm.n_elements
            b, e = np.repeat(self.idx, n_el), np.tile(np.arange(n_el), nB)
            return self.future(b, e, Gamma, M, stats).reshape(nB, n_el)
        if split:
            G, Ud, Od = self._split(M)
            rows = grid_rows(Ud, Od[:N])
            F = G[:, :N] + row_values(rows, Gamma, M, not bm.sensor_split[5],
                                      stats=stats).reshape(nB, N, -1).sum(2)
        else:
            rows = grid_rows(self.U, bm.OST[:N])
            F = row_values(rows, Gamma, M, self.rows_sparse, stats=stats).reshape(nB, N, -1).sum(2)
        stats["candidate_evaluations"] += nB * N
        stats["branches"] += int(self.n_real.sum()) * int(bm.n_real[:N].sum())
        return F

    def _split(self, M):
        """The posteriors and reading columns split into single-state and dense ones (cached
        until the sets change): (G, Ud, Od) with G[b, slot] the closed-form part of F(b, 𝔞_b ∪
        {slot}), Ud the dense posteriors of each belief (zero-padded) and Od the dense reading
        columns of each sensor slot (zero-padded); None when nothing is single-state (then the
        posteriors are built as they are)."""
        osing, osum, Od, ocols_dense = self.bm.sensor_split[:4]
        if self._compact:
            if self._ud is None:
                self._ud = (self._closed_form(self._Ws * M, self._Ud.sum(1) * M), self._Ud)
            return self._ud + (Od,)
        if self._ud is None:
            U = self.U
            du = np.count_nonzero(U, axis=2) > 1                           # (nB, Z)
            cols = du.any(axis=0)          # joint readings dense at some belief (others zero-padded)
            if du.all():
                if ocols_dense:
                    self._ud = (None, None)
                    return None
                Ud = U
            else:
                if not cols.any():
                    cols[0] = True
                Ud = U.compress(cols, axis=1) * du.compress(cols, axis=1)[:, :, None]
            w = np.stack([~du, du]).astype(float)                         # single / dense rows
            us, ud = np.einsum("kbz,bzs->kbs", w, U) * M
            self._ud = (self._closed_form(us, ud), Ud)
        if self._ud[0] is None:
            return None
        return self._ud + (Od,)

    def _closed_form(self, X, Y) -> np.ndarray:
        """X @ osum.T + Y @ osing.T (beliefs × sensor slots, ``sensor_split``). When both column
        sums have the form c·1 + δ with δ on few states (``_low_rank``; cameras watching one cell,
        S ≥ 128) as c (X·1) + Σ_j δ_j X[:, s_j], O(|B|·N) instead of two |B|·S·N products."""
        forms = self.bm.column_sums_low_rank
        if forms is None:
            osing, osum = self.bm.sensor_split[:2]
            return X @ osum.T + Y @ osing.T
        out = None
        for Z, (c, states, vals) in zip((X, Y), forms):
            part = Z.sum(axis=1)[:, None] * c[None, :, 0]
            for j in range(states.shape[2]):
                part = part + Z[:, states[:, 0, j]] * vals[None, :, 0, j]
            out = part if out is None else out + part
        return out

    def _future_split(self, bb, ss, Gamma, M, stats) -> np.ndarray:
        """F for pairs (bb[j], sensor slot ss[j]): posteriors u_𝐳 ∘ O_e[:, z_e] with a single
        non-zero entry s — u_𝐳 single-state (a known state) or the column O_e[:, z_e]
        (a deterministic reading) — are u_𝐳(s) O_e(s, z_e) M(s), summed for all of them by one
        (|B| × S)·(S × N) product per set; only dense × dense posteriors are built."""
        G, Ud, Od = self._split(M)
        n = len(bb)
        lr = self.bm.reading_low_rank
        if lr is not None:
            return G[bb, ss] + self._future_low_rank(bb, ss, Ud, Gamma, lr, stats)
        rows = pair_rows(Ud, bb, Od, ss)
        # zero-padded rows give 0 through the product too; only a dense × dense product that
        # loses support can be single-state, which positive dense readings rule out
        sparse = not self.bm.sensor_split[5]
        return G[bb, ss] + row_values(rows, Gamma, M, sparse, stats=stats).reshape(n, -1).sum(1)

    def _future_low_rank(self, bb, ss, Ud, Gamma, lr, stats) -> np.ndarray:
        """Σ_{z, y} max_α (Ud[b, z] ∘ O[e, y])·α for pairs (bb[j], ss[j]) with the reading columns
        O[e, y] in the form c·1 + δ (``BackupModel.reading_low_rank`` / ``all_readings_low_rank``):
        c·(Γ u) + Σ_s u(s) δ(s) Γ[:, s], with Γ u computed once per posterior u (cached until the
        posteriors change). Exact in exact arithmetic; a single-state or zero u needs no special
        case (its value is the same expression)."""
        c, states, vals = lr
        form = self._tangent_form(Gamma)
        if form is not None:
            return self._future_tangent_form(bb, ss, Ud, lr, form, stats)
        key = id(Gamma)
        if self._gu is None or self._gu[0] != key or self._gu[1] is not Ud:
            GU = np.matmul(Ud, Gamma.T)                                  # (nB, Zd, |Γ|)
            self._gu = (key, Ud, GU, np.ascontiguousarray(Gamma.T))
            stats["flops"] += 2.0 * Ud.shape[0] * Ud.shape[1] * Ud.shape[2] * len(Gamma)
        GU, GT = self._gu[2], self._gu[3]
        n, nG, Zd = len(bb), len(Gamma), Ud.shape[1]
        k, r = c.shape[1], states.shape[2]
        out = np.zeros(n)
        step = max(1, _LOW_RANK_CHUNK // max(1, nG))          # the chunk's arrays stay in cache
        A = np.empty((min(step, n), nG))
        T = np.empty_like(A)
        for i in range(0, n, step):
            b, e = bb[i:i + step], ss[i:i + step]
            m = len(b)
            Am, Tm = A[:m], T[:m]
            for z in range(Zd):
                Wz = np.take(GU[:, z], b, axis=0)
                for y in range(k):
                    cy = c[e, y]
                    if np.all(cy == 1.0):
                        np.copyto(Am, Wz)
                    else:
                        np.multiply(Wz, cy[:, None], out=Am)
                    for j in range(r):
                        st = states[e, y, j]
                        np.take(GT, st, axis=0, out=Tm)
                        Tm *= (Ud[b, z, st] * vals[e, y, j])[:, None]      # u(s_j) δ_j, no (m, S) gather
                        Am += Tm
                    out[i:i + m] += Am.max(axis=1)
        stats["dense_branches"] += n * Zd * k
        stats["low_rank_ops"] = stats.get("low_rank_ops", 0.0) + float(n * Zd * k * nG * (2 + 2 * r))
        return out

    def _tangent_form(self, Gamma):
        """:func:`state_tangent_form` of Γ, cached for the backup (Γ does not change within one)."""
        key = id(Gamma)
        if self._form is None or self._form[0] != key:
            self._form = (key, state_tangent_form(Gamma))
        return self._form[1]

    def _future_tangent_form(self, bb, ss, Ud, lr, form, stats) -> np.ndarray:
        """Σ_{z, y} max_α (Ud[b, z] ∘ O[e, y])·α for pairs (bb[j], ss[j]) when Γ is
        {a_q·1 + d_q e_s} (:func:`state_tangent_form`) and every reading column is c·1 + δ with δ
        on r states (``lr``): for u' = u ∘ (c·1 + δ), max_α u'·α = max_q (a_q Σu' + d_q max_s u'(s)),
        Σu' = c Σu + Σ_j δ_j u(s_j) and max_s u'(s) = max(c max_{s ∉ {s_j}} u(s), max_j (c + δ_j) u(s_j)),
        the first from each posterior's r + 1 largest entries. O(r + |q|) per pair, no product."""
        a, d = form
        c, states, vals = lr
        r = states.shape[2]
        n, S, Zd = len(bb), Ud.shape[2], Ud.shape[1]
        m = min(r + 1, S)
        if self._tops is None or self._tops[0] is not Ud:         # per posterior, until they change
            top_i = np.argpartition(-Ud, m - 1, axis=2)[:, :, :m] if m < S else \
                np.broadcast_to(np.arange(S), Ud.shape[:2] + (S,))
            top_v = np.take_along_axis(Ud, top_i, axis=2)           # (nB, Zd, m), unordered
            order = np.argsort(-top_v, axis=2, kind="stable")
            self._tops = (Ud, np.take_along_axis(top_i, order, axis=2),
                          np.take_along_axis(top_v, order, axis=2), Ud.sum(axis=2))
        _, top_i, top_v, tot = self._tops
        out = np.zeros(n)
        k = c.shape[1]
        for z in range(Zd):
            Ti, Tv, sz = top_i[bb, z], top_v[bb, z], tot[bb, z]      # (n, m), (n, m), (n,)
            for y in range(k):
                cy, st, vy = c[ss, y], states[ss, y], vals[ss, y]    # (n,), (n, r), (n, r)
                us = Ud[bb[:, None], z, st]                          # u(s_j), (n, r)
                total = cy * sz + (vy * us).sum(axis=1)
                excluded = (Ti[:, :, None] == st[:, None, :]).any(axis=2)     # (n, m)
                first = np.argmax(~excluded, axis=1)
                peak = np.maximum(cy * Tv[np.arange(n), first], ((cy[:, None] + vy) * us).max(axis=1))
                out += (a[None, :] * total[:, None] + d[None, :] * peak[:, None]).max(axis=1)
        stats["dense_branches"] += n * Zd * k
        stats["low_rank_ops"] = stats.get("low_rank_ops", 0.0) + float(n * Zd * k * (len(a) + 4 * r + m))
        return out

    def set_move(self, move) -> None:
        move = np.asarray(move, np.intp)
        changed = np.flatnonzero(move != self.move)
        self.move = move.copy()
        if changed.size:
            self.U[changed] = self.Bp[move[changed], changed][:, None, :] * self.Ob[changed]
        self._ud = None

    def extend(self, slot) -> None:
        """Add sensor ``slot[b]`` (``N`` = identity) to every belief's set."""
        bm = self.bm
        O = bm.OST[slot][:, None, :, :]
        n = len(slot)
        self.Ob = (self.Ob[:, :, None, :] * O).reshape(n, -1, bm.S)
        self.U = (self.U[:, :, None, :] * O).reshape(n, -1, bm.S)
        self.n_real = self.n_real * bm.n_real[slot]
        if not self.rows_sparse and not bm.M and bm.real[:-1].all():
            return          # every reading of every sensor real, none impossible: nothing to drop
        if self.rows_sparse:         # impossible joint readings: Ob is zero in every state
            self.real = None
            keep = self.Ob.any(axis=0).any(axis=1)     # (cheaper than any over the axes (0, 2))
        else:
            self.real = (self.real[:, :, None] & bm.real[slot][:, None, :]).reshape(n, -1)
            keep = self.real.any(axis=0)
        if not keep.all():
            # compress, not [:, keep]: boolean indexing of axis 1 returns a (Z, n, S)-ordered array,
            # which every later product and reshape would copy
            self.Ob, self.U = self.Ob.compress(keep, axis=1), self.U.compress(keep, axis=1)
            if self.real is not None:
                self.real = self.real.compress(keep, axis=1)
        self._ud = None
        if self._compact:
            self._extend_split(slot)

    def _extend_split(self, slot) -> None:
        """The split after adding sensor ``slot[b]``: a single-state posterior times any reading
        stays single-state (its sum is Ws ∘ Σ_z O_e[:, z]), a dense one times a single-state
        reading becomes one, and dense × dense readings are the new dense posteriors (or, where
        they lose support, single-state or impossible ones)."""
        bm, n = self.bm, len(slot)
        osing, osum, Od, _, _, dense_positive = bm.sensor_split
        Ud = self._Ud
        Ws = self._Ws * osum[slot] + Ud.sum(1) * osing[slot]
        P = pair_rows(Ud, self.idx, Od, slot).reshape(n, -1, bm.S)
        if dense_positive:      # dense × positive stays dense: only the padding is zero
            dense = (Ud.any(axis=2)[:, :, None] & self._od_any[slot][:, None, :]).reshape(n, -1)
        else:
            nnz = np.count_nonzero(P, axis=2)
            dense, single = nnz > 1, nnz == 1
            if single.any():
                Ws = Ws + (P * single[:, :, None]).sum(1)
            P = P * dense[:, :, None]
        cols = dense.any(axis=0)
        if not cols.any():
            cols[0] = True
        self._Ud, self._Ws = P.compress(cols, axis=1), Ws

    def commit(self, e) -> None:
        """Add element ``e[b]`` (a sensor or a movement) to each belief's set."""
        bm = self.bm
        self.chosen[self.idx, e] = True
        if not bm.M:
            self.n_sensors += 1
            self.extend(e)
            return
        is_move = e >= bm.N
        if is_move.any():
            self.set_move(np.where(is_move, e - bm.N, self.move))
            self.has_move |= is_move
        self.n_sensors += ~is_move
        self.extend(np.where(is_move, bm.N, e))


    def groups(self):
        """(beliefs, U, O_rows, transition) for the back-projection."""
        yield self.idx, self.U, self.Ob, self.move


class DirectPosteriors:
    """The same interface for correlated sensors (a joint observation table): each candidate
    set's observation matrix comes from ``model.observation_matrix`` (one product per set)."""

    def __init__(self, bm, Bp: np.ndarray):
        self.bm, self.Bp = bm, Bp
        self.rows_sparse = bm.sparse
        nB = Bp.shape[1]
        self.idx = np.arange(nB)
        self.sets = [()] * nB
        self.move = np.full(nB, bm.default_movement if bm.M else 0, dtype=np.intp)
        self.chosen = np.zeros((nB, bm.n_elements), bool)
        self.n_sensors = np.zeros(nB, np.intp)
        self.has_move = np.zeros(nB, bool)

    def _key(self, b, e):
        s, m = self.sets[b], self.move[b]
        if e is None:
            return s, int(m)
        if e >= self.bm.N:
            return s, int(e - self.bm.N)
        return tuple(sorted(s + (int(e),))), int(m)

    def _rows(self, keys):
        groups: dict = {}
        for i, k in enumerate(keys):
            groups.setdefault(k, []).append(i)
        for (sensors, m), rows in groups.items():
            O = np.asarray(self.bm.model.observation_matrix(sensors), float)
            yield np.array(rows), O, m

    def future(self, b, e, Gamma, M, stats) -> np.ndarray:
        out = np.empty(len(b))
        es = [None] * len(b) if e is None else e.tolist()
        for rows, O, m in self._rows([self._key(bi, ei) for bi, ei in zip(b.tolist(), es)]):
            U = (self.Bp[m, b[rows]][:, None, :] * O.T[None]).reshape(-1, self.bm.S)
            out[rows] = row_values(U, Gamma, M, self.bm.sparse, stats=stats).reshape(len(rows), -1).sum(1)
            stats["branches"] += len(rows) * O.shape[1]
        stats["candidate_evaluations"] += len(b)
        return out

    def commit(self, e) -> None:
        for b, ei in enumerate(e.tolist()):
            s, m = self._key(b, ei)
            self.sets[b] = s
            self.move[b] = m
        is_move = e >= self.bm.N
        self.has_move |= is_move
        self.n_sensors += ~is_move
        self.chosen[self.idx, e] = True

    def groups(self):
        for rows, O, m in self._rows([self._key(b, None) for b in range(len(self.sets))]):
            idx = self.idx[rows]
            U = self.Bp[m, idx][:, None, :] * O.T[None]
            yield idx, U, np.broadcast_to(O.T, U.shape), np.full(len(idx), m)


class _Units:
    """Beliefs grouped into contiguous units that share one set."""

    def __init__(self, units, nB: int):
        if units is None:
            self.trivial, self.n, self.start = True, nB, np.arange(nB)
            self.of_belief = np.arange(nB)
            return
        u = np.asarray(units, np.intp)
        if u.shape != (nB,) or np.any(np.diff(u) < 0) or u[0] != 0 or np.any(np.diff(u) > 1):
            raise ValueError("units: expected sorted contiguous unit ids 0, 0, 1, ... per belief")
        self.trivial = False
        self.of_belief = u
        self.n = int(u[-1]) + 1
        self.start = np.searchsorted(u, np.arange(self.n))
        self.count = np.bincount(u, minlength=self.n)

    def expand(self, uu, ee):
        """Belief-level pairs of unit-level pairs, and the pair id of each."""
        if self.trivial:
            return uu, ee, None
        c = self.count[uu]
        pair = np.repeat(np.arange(len(uu)), c)
        first = np.repeat(np.cumsum(c) - c, c)
        b = np.repeat(self.start[uu], c) + (np.arange(c.sum()) - first)
        return b, np.repeat(ee, c), pair

    def total(self, q, pair, n_pairs):
        return q if pair is None else np.bincount(pair, weights=q, minlength=n_pairs)


def greedy_select(bm, post, q_fn, units, lazy: bool, ties, stats, q_all=None) -> np.ndarray:
    """Run Algorithm 1 (``lazy=False``) or lazy greedy on every unit; commits into ``post``.

    The batched kernel of the maximizer protocol (:mod:`apverify.maximize`): the sets of
    :func:`apverify.maximize.greedy_chain` on Q(b, ·) (``tests/solvers/test_maximizer_protocol.py``),
    without a table of Q. ``ties`` is the maximizer's :class:`~apverify.conventions.TieRule` (or its
    relative tolerance); admissible elements are :func:`apverify.conventions.admissible_elements`'s.

    ``q_fn(b, e)`` returns Q(b, 𝔞_b ∪ {e}) for belief-level pairs; ``q_all()``, if given, the same
    for every belief and element at once (shape (nB, elements), used when every pair is feasible
    and every belief is its own unit); ``post.chosen`` holds the chosen sets afterwards. Returns Q of each unit's chosen set (a sum over the unit's beliefs).

    Lazy steps after the first take two rounds: each unit's top bound, then every candidate
    whose bound reaches the best fresh value minus the tie tolerance. No third round is needed: the best
    fresh value only grows, so a candidate left out stays below the threshold.
    """
    ties = ties if isinstance(ties, TieRule) else TieRule(float(ties))
    nB = len(post.idx)
    U = _Units(units, nB)
    steps = greedy_rank(bm.K, bool(bm.M))
    n_el = bm.n_elements
    rows = np.arange(U.n)
    if lazy:       # Q(b, ∅): the baseline of the first marginal gains
        Qc = U.total(q_fn(np.arange(nB), None), U.of_belief if not U.trivial else None, U.n)
    else:
        Qc = np.zeros(U.n)
    delta = None
    rounds = 0

    def evaluate(uu, ee):
        nonlocal rounds
        b, e, pair = U.expand(uu, ee)
        q = U.total(q_fn(b, e), pair, len(uu))
        Qf[uu, ee] = q
        rounds += 1
        return q

    for _ in range(steps):
        first = U.start
        feas = admissible_elements(post.chosen[first], bm.N, bm.K, post.n_sensors[first],
                                   post.has_move[first] if bm.M else None)
        live = feas.any(axis=1)
        if not live.any():
            break
        if delta is None and q_all is not None and U.trivial and feas.all():
            Qf = q_all()                    # every pair: the same values without the index arrays
            rounds += 1
            if lazy:
                delta = Qf - Qc[:, None]
        elif delta is None:                 # first step (or plain greedy): every feasible pair
            Qf = np.full((U.n, n_el), -np.inf)
            uu, ee = feas.nonzero()
            q = evaluate(uu, ee)
            if lazy:
                delta = np.full((U.n, n_el), np.inf)
                delta[uu, ee] = q - Qc[uu]
        else:
            Qf = np.full((U.n, n_el), -np.inf)
            key = Qc[:, None] + delta
            key[~feas] = -np.inf
            top = key.argmax(axis=1)
            uu = rows[live]
            ee = top[uu]
            evaluate(uu, ee)
            top = Qf.max(axis=1, keepdims=True)
            band = np.maximum(ties.tolerance(top), LAZY_BAND * np.abs(top - Qc[:, None]))
            take = feas & (key >= top - band)
            take[uu, ee] = False
            u2, e2 = take.nonzero()
            if u2.size:
                q2 = evaluate(u2, e2)
                delta[u2, e2] = q2 - Qc[u2]
            delta[uu, ee] = Qf[uu, ee] - Qc[uu]
        choice = ties.first(Qf, axis=1)
        Qc = Qf[rows, choice]
        post.commit(choice[U.of_belief])
    stats["rounds"] = stats.get("rounds", 0) + rounds
    return Qc


def set_names(chosen: np.ndarray, cache: dict | None = None) -> list:
    """Sorted element tuples of the rows of a boolean membership matrix. With ``cache`` (a dict
    kept by the caller across backups: bit code → tuple) each distinct set is spelt out once."""
    n = chosen.shape[1]
    if n < 63:
        codes = chosen.astype(np.int64) @ (np.int64(1) << np.arange(n, dtype=np.int64))
        if cache is not None:           # a dict look-up per row; only the rows of new codes spelt out
            keys = codes.tolist()
            new = {c: i for i, c in enumerate(keys) if c not in cache}
            if new:
                r, c = np.nonzero(chosen[list(new.values())])
                ends, c = np.cumsum(np.bincount(r, minlength=len(new))).tolist(), c.tolist()
                for code, a, b in zip(new, [0] + ends[:-1], ends):
                    cache[code] = tuple(c[a:b])
            return [cache[c] for c in keys]
        uniq, first, inv = np.unique(codes, return_index=True, return_inverse=True)
        rows = chosen[first]
    else:
        rows, inv = np.unique(chosen, axis=0, return_inverse=True)
    r, c = np.nonzero(rows)
    ends, c = np.cumsum(np.bincount(r, minlength=len(rows))).tolist(), c.tolist()
    names = [tuple(c[a:b]) for a, b in zip([0] + ends[:-1], ends)]
    return [names[j] for j in inv.reshape(-1)]


class Greedy(maximize.Greedy):
    """Algorithm 1 (greedy-argmax) over the feasible sets, for every belief at once: the batched
    implementation of :class:`apverify.maximize.Greedy` (its tie rule, cost estimate and
    ``maximize`` over set-function tables; ``select(ctx)`` the backup's batched form).

    The constraint is the budget rule (at most / exactly K sensors) and, with movements, the
    partition matroid of Section 6.4 (at most K sensors and exactly one movement): membership is
    decided element by element, no set list is built. Ties: the lowest element index among gains
    within the tie tolerance (:func:`apverify.conventions.first_max`).
    """

    name = "greedy"
    lazy = False

    def select(self, ctx: BackupContext) -> Selection:
        bm = ctx.bm
        if not bm.active:
            raise ValueError(f"maximizer {self.name!r} needs an active-perception model (sensor sets)")
        post = (FactoredPosteriors if bm.factored else DirectPosteriors)(bm, ctx.Bp)

        def q_fn(b, e):
            return ctx.q(b, lambda: post.future(b, e, ctx.Gamma, ctx.M, ctx.stats))

        def q_all():
            return ctx.q(slice(None), lambda: post.future_all(ctx.Gamma, ctx.M, ctx.stats))

        greedy_select(bm, post, q_fn, ctx.units, self.lazy, TieRule(ctx.rtol), ctx.stats,
                      q_all if hasattr(post, "future_all") else None)
        return Selection(post.groups(), set_names(post.chosen, bm.set_names), None, post.rows_sparse)

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class LazyGreedy(Greedy):
    """Minoux's lazy greedy (module docstring): greedy's sets where Q(b, ·) is submodular, at
    fewer evaluations (batched :class:`apverify.maximize.LazyGreedy`)."""

    name = "lazy"
    lazy = True

    def maximize(self, f, K, *, mode="at_most", feasible=None):
        return maximize.LazyGreedy.maximize(self, f, K, mode=mode, feasible=feasible)
