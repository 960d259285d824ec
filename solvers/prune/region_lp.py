r"""The region LP of one candidate against a set Q, one at a time: HiGHS (``highspy``) models kept
warm per size, scipy's interior point and exact rational arithmetic behind them, and the float64
re-check that makes every verdict certified.

.. math::

    δ(α, Q) = \max_{b \in Δ} \big( α·b − \max_{β \in Q} β·b \big)
            = \min_{λ \in Δ_Q,\ w} \{ w : λ^\top Q + w\,\mathbf 1 ≥ α \}.

A verdict counts only if the margin re-evaluated in float64 at the LP's belief exceeds ε (useful),
or the certificate μ = λᵀQ ∈ conv(Q) satisfies α ≤ μ + ε componentwise (dominated); see
:mod:`solvers.prune` for the cascade (warm HiGHS, cold HiGHS, scipy's interior point, exact).
Two states need no LP (:class:`_Region2`: the maximum is at a breakpoint of Q's envelope).
"""

from __future__ import annotations

import threading
import time

import numpy as np

from solvers.prune.two_states import _upper_hull

__all__ = ["find_witness", "find_witnesses", "dominated_by_lp", "DEFAULT_EPSILON", "TIE_EPSILON", "CERT_SLACK"]

#: δ below which a vector is pruned: absolute, pomdp-solve's default ``-epsilon`` (1e-9).
DEFAULT_EPSILON = 1e-9
#: Values within this are ties at a belief, broken to the lexicographic maximum (pomdp-solve's
#: ``alpha_epsilon``).
TIE_EPSILON = 1e-9

#: Slack (relative to the set's range) allowed when checking a dominance certificate.
CERT_SLACK = 1e-11


def _normaliser(V) -> tuple[float, float]:
    """(shift, range) so that (V − shift)/range lies in [−1, 1]; δ is shift-invariant."""
    lo, hi = float(V.min()), float(V.max())
    return (lo + hi) / 2, max((hi - lo) / 2, 1e-300) if hi > lo else 1.0


_LP_CACHE = threading.local()


class _RegionLP:
    r"""δ(α, Q) by the dual LP min w s.t. Σ_k λ_k Q_k(s) + w ≥ α(s) ∀s, Σ λ = 1, λ ≥ 0, in one
    HiGHS model: rows are the S states and the simplex row, columns w then one per vector of Q.
    The belief is the duals of the state rows; the certificate is λ."""

    def __init__(self, S: int):
        import highspy   # here, not at import: most prunes never need HiGHS (start-up of `apverify value`)

        self.S = S
        h = highspy.Highs()
        for k, v in (("output_flag", False), ("presolve", "off"), ("threads", 1), ("simplex_strategy", 1),
                     ("simplex_scale_strategy", 0), ("primal_feasibility_tolerance", 1e-10),
                     ("dual_feasibility_tolerance", 1e-10)):
            h.setOptionValue(k, v)
        inf = highspy.kHighsInf
        self.inf = inf
        h.addRows(S, np.full(S, -inf), np.full(S, inf), 0, np.zeros(S, dtype=np.int32),
                  np.zeros(0, dtype=np.int32), np.zeros(0))
        h.addRow(1.0, 1.0, 0, np.zeros(0, dtype=np.int32), np.zeros(0))
        h.addCol(1.0, -inf, inf, S, np.arange(S, dtype=np.int32), np.ones(S))
        self.h = h
        self.rows = np.arange(S + 1, dtype=np.int32)
        self.srows = np.arange(S, dtype=np.int32)
        self.up = np.full(S, inf)
        self.Q: list[np.ndarray] = []

    @classmethod
    def get(cls, S: int, shift: float, scale: float) -> "_RegionLP":
        """The model for S states, emptied of Q (one HiGHS instance per S and thread: a new
        instance costs ~10 ms before its first answer, an emptied one ~0.2 ms)."""
        cache = _LP_CACHE.__dict__.setdefault("by_size", {})
        lp = cache.get(S)
        if lp is None:
            lp = cache[S] = cls(S)
        n = lp.h.getNumCol()
        if n > 1:
            lp.h.deleteCols(n - 1, np.arange(1, n, dtype=np.int32))
        lp.Q, lp._Qa, lp.failures = [], None, 0
        lp.exact, lp.exact_s = 0, 0.0
        lp.shift, lp.scale = shift, scale
        return lp

    def add(self, beta) -> None:
        q = (np.asarray(beta, float) - self.shift) / self.scale
        self.Q.append(q)
        self.h.addCol(0.0, 0.0, self.inf, self.S + 1, self.rows, np.r_[q, 1.0])

    def add_many(self, B) -> None:
        B = (np.asarray(B, float).reshape(-1, self.S) - self.shift) / self.scale
        k = len(B)
        if not k:
            return
        self.Q.extend(B)
        vals = np.hstack([B, np.ones((k, 1))]).reshape(-1)
        starts = np.arange(0, k * (self.S + 1), self.S + 1, dtype=np.int32)
        idx = np.tile(self.rows, k)
        self.h.addCols(k, np.zeros(k), np.zeros(k), np.full(k, self.inf), vals.size, starts, idx, vals)

    def solve(self, alpha):
        """(belief, LP δ in model units, certificate μ in model units) or None on failure."""
        import highspy   # (cached in sys.modules; looked up here so that a test can patch its status)

        a = (np.asarray(alpha, float) - self.shift) / self.scale
        h = self.h
        h.changeRowsBounds(self.S, self.srows, a, self.up)
        h.run()
        if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            h.clearSolver()
            h.run()
            if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
                return self._fallback(a)
        sol = h.getSolution()
        b = np.asarray(sol.row_dual[:self.S], float)
        lam = np.asarray(sol.col_value[1:], float)
        return self._answer(b, lam, h.getInfo().objective_function_value)

    def _answer(self, b, lam, w):
        b = np.clip(np.abs(b), 0.0, None)
        if not np.isfinite(b).all() or b.sum() <= 0:
            return None
        b = b / b.sum()
        lam = np.clip(lam, 0.0, None)
        if self._Qa is None or len(self._Qa) != len(self.Q):
            self._Qa = np.asarray(self.Q)
        mu = (lam @ self._Qa) / max(lam.sum(), 1e-300) if lam.sum() > 0 else None
        mu = None if mu is None else mu * self.scale + self.shift
        return b, float(w) * self.scale, mu

    def _fallback(self, a):
        """scipy's interior point on the primal (b, v): max a·b − v, Qb − v ≤ 0, Σb = 1."""
        from scipy.optimize import linprog
        Q = np.asarray(self.Q)
        S = self.S
        res = linprog(np.r_[-a, 1.0], A_ub=np.hstack([Q, -np.ones((len(Q), 1))]), b_ub=np.zeros(len(Q)),
                      A_eq=np.r_[np.ones(S), 0.0][None], b_eq=[1.0],
                      bounds=[(0, 1)] * S + [(None, None)], method="highs-ipm",
                      options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10})
        self.h.clearSolver()
        if res.status != 0:
            self.failures += 1
            return None
        lam = np.abs(np.asarray(res.ineqlin.marginals, float))
        return self._answer(res.x[:S], lam, -res.fun)


class _Region2:  # noqa: D101 (documented below)
    """δ(α, Q) for two states, exactly: with b = (1 − x, x), α·b − max_Q β·b is concave and
    piecewise linear in x, with kinks at the breakpoints of Q's upper envelope, so its maximum
    is at x = 0, x = 1 or a breakpoint (no LP)."""

    failures = exact = 0
    exact_s = 0.0

    def __init__(self, S: int, shift: float, scale: float):
        self.Q: list[np.ndarray] = []
        self.xs = self.env = None

    def add(self, beta) -> None:
        self.Q.append(np.asarray(beta, float))
        self.xs = None

    def add_many(self, B) -> None:
        self.Q.extend(np.asarray(B, float).reshape(-1, 2))
        self.xs = None

    def _envelope(self) -> None:
        Q = np.asarray(self.Q)
        c, m = Q[:, 0], Q[:, 1] - Q[:, 0]
        hull = _upper_hull(c, m)
        xs = [0.0, 1.0]
        for i, j in zip(hull, hull[1:]):
            x = (c[i] - c[j]) / (m[j] - m[i])
            if 0.0 < x < 1.0:
                xs.append(float(x))
        self.xs = np.array(sorted(xs))
        B = np.stack([1.0 - self.xs, self.xs], axis=1)
        self.env = (B @ Q.T).max(axis=1)
        self.B = B

    def solve(self, alpha):
        if self.xs is None:
            self._envelope()
        gain = self.B @ np.asarray(alpha, float) - self.env
        k = int(np.argmax(gain))
        return self.B[k].copy(), float(gain[k]), None


def _decide(lp, alpha, Qm, epsilon):
    """A certified verdict on α against the vectors ``Qm`` of ``lp``: ``(True, b, margin, None)``
    when the re-evaluated margin at the LP's belief b exceeds ε, ``(False, b, bound, μ)`` when
    the LP's certificate μ ∈ conv(Q) satisfies α ≤ μ + bound with bound ≤ ε; an answer that is
    neither (a HiGHS warm start gone wrong) is re-solved cold, then by scipy, then decided exactly
    (:func:`_exact_verdict`); None only if that refuses the input (the caller keeps the vector)."""
    alpha = np.asarray(alpha, float)
    last = None
    for attempt in range(3):
        if attempt == 0:
            ans = lp.solve(alpha)
        elif attempt == 1 and isinstance(lp, _RegionLP):
            lp.h.clearSolver()
            ans = lp.solve(alpha)
        elif isinstance(lp, _RegionLP):
            ans = lp._fallback((alpha - lp.shift) / lp.scale)
        else:
            ans = None
        if ans is None:
            continue
        last = ans
        b, w, mu = ans
        margin = float((alpha - Qm).dot(b).min())
        if margin > epsilon:
            return True, b, margin, None
        if mu is None:                       # the two-state envelope is exact
            return False, b, margin, None
        bound = float((alpha - mu).max())
        if bound <= epsilon + CERT_SLACK * lp.scale:
            return False, b, bound, mu
    if isinstance(lp, _RegionLP):
        t0 = time.perf_counter()
        verdict = _exact_verdict(alpha, Qm, epsilon, None if last is None else last[0])
        if verdict is not None:
            lp.exact += 1
            lp.exact_s += time.perf_counter() - t0
            return verdict
        lp.failures += 1
    return None


def _exact_verdict(alpha, Qm, epsilon, belief):
    """δ(α, Qm) > ε decided in rational arithmetic (:mod:`solvers.exact_lp`, started from the
    float LP's ``belief``), in :func:`_decide`'s convention: ``(True, b, δ, None)`` or ``(False, b,
    δ, None)``, b the exact optimal belief rounded to float64, δ rounded. μ is None: λᵀQ rounded to
    float64 could make :func:`_lark`'s ``skip_by`` discard a candidate c ≤ μ + ε whose δ exceeds ε by
    a rounding error. None if the input is refused (NaN, inf)."""
    from solvers import exact_lp   # rational arithmetic, rarely needed: imported on first use

    try:
        useful, res = exact_lp.decide(alpha, Qm, epsilon, start=belief)
    except (ValueError, exact_lp.ExactLPError):
        return None
    return useful, res.belief_array(), float(res.delta), None

def find_witnesses(blocks, epsilon: float = DEFAULT_EPSILON, stats: dict | None = None):
    """For each ``(alpha, others)`` pair, ``(belief, margin)`` where α beats every vector of
    ``others`` by margin > ε at that belief, or ``(None, margin)`` with margin ≤ ε (δ ≤ ε).

    margin = min_β b·(α − β) re-evaluated in float64 at the LP's optimum b (+inf when
    ``others`` is empty).
    """
    out = []
    for alpha, others in blocks:
        a = np.asarray(alpha, float)
        o = np.asarray(others, float).reshape(-1, a.size)
        if len(o) == 0:
            out.append((np.full(a.size, 1.0 / a.size), np.inf))
            continue
        shift, scale = _normaliser(np.vstack([a[None], o]))
        lp = _Region2(a.size, shift, scale) if a.size == 2 else _RegionLP.get(a.size, shift, scale)
        lp.add_many(o)
        ans = _decide(lp, a, o, epsilon)
        if stats is not None:
            stats["lps"] = stats.get("lps", 0) + 1
            stats["lp_failures"] = stats.get("lp_failures", 0) + lp.failures
            stats["lp_exact"] = stats.get("lp_exact", 0) + lp.exact
            stats["lp_exact_s"] = stats.get("lp_exact_s", 0.0) + lp.exact_s
        if ans is None:
            out.append((np.full(a.size, 1.0 / a.size), np.nan))
            continue
        useful, b, margin, _ = ans
        out.append((b, margin) if useful else (None, margin))
    return out


def find_witness(alpha, others, epsilon: float = DEFAULT_EPSILON):
    """A belief where ``alpha`` beats every vector of ``others`` by more than ε (or None), and
    the margin there."""
    return find_witnesses([(alpha, others)], epsilon)[0]

def dominated_by_lp(V, epsilon: float = 0.0, batched: bool = True) -> list[tuple[int, float]]:
    """Vectors of ``V`` that an LP finds dominated by the others: ``(index, margin)`` pairs
    (δ ≤ ε). A minimal set gives ``[]``. ``batched`` is accepted for compatibility (the LPs are
    solved one by one)."""
    V = np.asarray(V, float)
    sols = find_witnesses([(V[i], np.delete(V, i, axis=0)) for i in range(len(V))], epsilon)
    return [(i, margin) for i, (b, margin) in enumerate(sols) if b is None]

