r"""Exact (rational) region LP: is α useful against Q, decided without rounding.

.. math::

    δ(α, Q) = \max_{b \in Δ} \min_{q \in Q} (α − q)·b
            = \min_{λ \in Δ_Q} \max_s \big(α − λ^\top Q\big)_s          (LP duality)

:func:`exact_region_lp` computes δ exactly, as a :class:`~fractions.Fraction`, with an optimal
belief b ∈ Δ and an optimal λ ∈ Δ_Q; :func:`decide` answers δ > ε. The inputs are taken as
the exact rationals they are (a float is a dyadic rational; ε too), so a verdict comes with an
exact certificate:

* useful (δ > ε): the witness b, rational, in Δ, with min_q (α − q)·b = δ > ε exactly;
* dominated (δ ≤ ε): λ ∈ Δ_Q with α ≤ λᵀQ + δ·1 ≤ λᵀQ + ε·1 componentwise, exactly; for every
  b ∈ Δ, α·b ≤ (λᵀQ)·b + ε ≤ max_q q·b + ε, so δ ≤ ε.

This is the last step of :func:`solvers.prune.region_lp._decide`: the float64 LPs leave ε-ties open
(δ within ~1e-9 of ε on values of ~20 is at the limit of a float64 certificate).

Method (as exact LP solvers do: QSopt_ex, SoPlex's iterative refinement; D. Applegate, W. Cook,
S. Dash, D. Espinoza, "Exact solutions to linear programming problems", Oper. Res. Lett. 35(6),
2007): the LP is the dual form of :class:`solvers.prune.region_lp._RegionLP`,

.. math::

    \min W \ \text{s.t.}\ \sum_k λ_k q_k + W\,\mathbf 1 − σ = α,\ \ \sum_k λ_k = 1,\ \ λ, σ ≥ 0,

S + 1 rows, W free (always basic; the duals of the state rows are the belief). A basis is
guessed from a floating-point answer (``start``: the belief of HiGHS's or scipy's optimum, and
λ if known — its active vectors and positive states) and factored exactly. If it is primal
feasible the primal simplex continues from it, if it is only dual feasible the dual simplex;
otherwise (or without a start) the primal simplex starts from a closed-form feasible basis
(λ = e_k for the k with the least max_s (α − q_k)(s)). Pivots follow Dantzig's rule, and
Bland's rule (least index enters; ties in the ratio test to the least index) after a degenerate
pivot until a pivot makes progress. The method terminates: a cycle consists of degenerate pivots
only, all but its first taken by Bland's rule, which does not cycle (Bland 1977); a
non-degenerate pivot strictly improves the objective, so no basis recurs across one.

Arithmetic is over Python integers: the data are multiplied by their common denominator L (a
power of two for float input), and the basis inverse is kept as B⁻¹ = M/d with d = ±det B > 0
and M = ±adj B, updated by integer pivoting (Edmonds 1967; as in lrs): M'_i = (ū_r M_i −
ū_i M_r)/d, an exact division. Checked after every pivot: B·M = d·I; primal feasibility and a
non-increasing objective (primal simplex), or dual feasibility and a non-decreasing one (dual
simplex); and that Bland's rule leaves no basis twice in one run of degenerate pivots — so that
a wrong pivot raises instead of looping. Prices and ratio tests are integer dot products over
numpy object arrays, so a pivot costs O(|Q|·S) integer operations (a few milliseconds at
|Q| = 2000, S = 8).

Every answer is verified before it is returned, independently of the pivots: b ∈ Δ with
min_q (α − q)·b = δ and λ ∈ Δ_Q with max_s (α − λᵀQ)_s = δ, exactly; the two equalities prove
both optimal (weak duality). A failed verification raises :class:`ExactLPError` (a bug, not
expected on any valid input). Input with NaN or ±inf is refused with a ``ValueError`` that names
the entry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from numbers import Rational

import numpy as np

__all__ = ["ExactLPResult", "ExactLPError", "exact_region_lp", "decide", "check_verdict"]


class ExactLPError(RuntimeError):
    """The exact method's own verification failed (a bug; never expected on valid input)."""


@dataclass(frozen=True)
class ExactLPResult:
    """The exact optimum of the region LP.

    Attributes
    ----------
    delta : Fraction
        δ(α, Q).
    belief : tuple of Fraction, length S
        An optimal b ∈ Δ: min_k (α − q_k)·b = δ.
    lam : tuple of Fraction, length |Q|
        An optimal λ ∈ Δ_Q: max_s (α − λᵀQ)_s = δ.
    pivots : int
        Simplex pivots made after the starting basis.
    start : str
        ``"given"`` (the basis guessed from ``start`` was primal feasible), ``"given-dual"`` (it was
        dual feasible; dual simplex), or ``"closed-form"``.
    """

    delta: Fraction
    belief: tuple
    lam: tuple
    pivots: int
    start: str

    def belief_array(self) -> np.ndarray:
        """The belief in float64 (rounded; the exact one is :attr:`belief`)."""
        return np.array([float(x) for x in self.belief])

    def mu(self, Q) -> tuple:
        """λᵀQ, exactly (a tuple of Fractions): the point of conv(Q) that certifies δ."""
        Qr = _rational_matrix(Q, "Q")
        return tuple(sum((lk * row[s] for lk, row in zip(self.lam, Qr) if lk), Fraction(0))
                     for s in range(len(self.belief)))


# --------------------------------------------------------------------------------------------
# input: exact rationals on a common denominator


def _rational(v, name: str) -> Fraction:
    if isinstance(v, (bool, np.bool_)):
        raise TypeError(f"{name}: expected a number, found {v!r}")
    if isinstance(v, Rational):                       # int, Fraction
        return Fraction(v)
    if isinstance(v, np.integer):
        return Fraction(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if not math.isfinite(f):
            raise ValueError(f"{name}: expected a finite number, found {f!r}")
        return Fraction(f)
    raise TypeError(f"{name}: expected a float, int or Fraction, found {type(v).__name__}")


def _rational_matrix(X, name: str) -> list:
    """Rows of the 2-D array X as lists of Fractions (floats exactly); NaN/inf refused by position."""
    arr = np.asarray(X)
    if arr.ndim != 2:
        raise ValueError(f"{name}: expected a 2-D array, found shape {arr.shape}")
    if arr.dtype.kind == "f":
        bad = np.argwhere(~np.isfinite(arr))
        if bad.size:
            i, s = (int(v) for v in bad[0])
            raise ValueError(f"{name}: expected finite entries, found {arr[i, s]!r} at [{i}, {s}]")
        return [[Fraction(v) for v in row] for row in arr.tolist()]
    return [[_rational(v, f"{name}[{i}, {s}]") for s, v in enumerate(row)] for i, row in enumerate(arr.tolist())]


def _rational_vector(x, name: str) -> list:
    arr = np.asarray(x)
    if arr.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D array, found shape {arr.shape}")
    return _rational_matrix(arr.reshape(1, -1), name)[0]


def _integers(alpha, Q):
    """(A, Qi, L): α·L and Q·L as Python ints (object arrays), L the least common denominator of
    their entries (a power of two for floats)."""
    a = _rational_vector(alpha, "alpha")
    Qr = _rational_matrix(Q, "Q")
    S = len(a)
    if S == 0:
        raise ValueError("alpha: expected at least one state, found 0")
    if not Qr:
        raise ValueError("Q: expected at least one vector, found none")
    if len(Qr[0]) != S:
        raise ValueError(f"Q: expected rows of {S} entries (as alpha), found {len(Qr[0])}")
    L = math.lcm(*({x.denominator for x in a} | {x.denominator for row in Qr for x in row}))
    A = np.empty(S, dtype=object)
    A[:] = [x.numerator * (L // x.denominator) for x in a]
    Qi = np.empty((len(Qr), S), dtype=object)
    for k, row in enumerate(Qr):
        Qi[k] = [x.numerator * (L // x.denominator) for x in row]
    return A, Qi, L


# --------------------------------------------------------------------------------------------
# the simplex on integers

_W = -1                                              # the free variable W: basic, at position 0


class _Simplex:
    """Variables: λ_k (id k < n), σ_s (id n + s), W (id −1, basic at position 0). Rows: the S
    states, then Σλ = 1. Basis inverse B⁻¹ = M/d, d > 0."""

    def __init__(self, A, Qi):
        self.n, self.S = Qi.shape
        self.m = self.S + 1
        self.A, self.Qi = A, Qi
        self.Cl = np.concatenate([Qi, np.ones((self.n, 1), dtype=object)], axis=1)    # λ columns
        self.rhs = np.concatenate([A, np.ones(1, dtype=object)])
        self.pivots = 0

    def column(self, j: int) -> np.ndarray:
        if j == _W:
            return np.array([1] * self.S + [0], dtype=object)
        if j < self.n:
            return self.Cl[j]
        c = np.zeros(self.m, dtype=object)
        c[j - self.n] = -1
        return c

    def factor(self, basis: list) -> bool:
        """Make ``basis`` current (M, d exactly); False if it is singular."""
        m = self.m
        B = [[Fraction(int(v)) for v in self.column(j)] for j in basis]     # columns
        B = [[B[c][r] for c in range(m)] for r in range(m)]                  # rows
        inv = [[Fraction(int(r == c)) for c in range(m)] for r in range(m)]
        det = Fraction(1)
        for c in range(m):                            # Gauss-Jordan with exact pivots
            p = next((r for r in range(c, m) if B[r][c] != 0), None)
            if p is None:
                return False
            if p != c:
                B[c], B[p] = B[p], B[c]
                inv[c], inv[p] = inv[p], inv[c]
                det = -det
            piv = B[c][c]
            det *= piv
            B[c] = [v / piv for v in B[c]]
            inv[c] = [v / piv for v in inv[c]]
            for r in range(m):
                if r != c and B[r][c] != 0:
                    f = B[r][c]
                    B[r] = [x - f * y for x, y in zip(B[r], B[c])]
                    inv[r] = [x - f * y for x, y in zip(inv[r], inv[c])]
        d = abs(det)
        M = np.empty((m, m), dtype=object)
        for r in range(m):
            for c in range(m):
                v = inv[r][c] * d
                if v.denominator != 1:
                    raise ExactLPError("basis factorisation: d·B⁻¹ is not integral")
                M[r, c] = v.numerator
        self.basis, self.M, self.d = list(basis), M, d.numerator
        self.B = np.array([self.column(j) for j in basis], dtype=object).T
        self._check_inverse("basis factorisation")
        self.basic = np.zeros(self.n + self.S, bool)
        self.basic[[j for j in basis if j != _W]] = True
        self.X = M.dot(self.rhs)
        return True

    def _check_inverse(self, where: str) -> None:
        """B·M = d·I exactly (m³ integer operations: less than one pricing when |Q| > S²)."""
        if not (self.B.dot(self.M) == self.d * self._eye).all():
            raise ExactLPError(f"{where}: B·M ≠ d·I")

    @property
    def _eye(self) -> np.ndarray:
        return np.eye(self.m, dtype=int).astype(object)

    # prices, x, feasibility (all scaled by d > 0)
    def reduced_costs(self) -> np.ndarray:
        y = self.M[0]
        rc = np.concatenate([-self.Cl.dot(y), y[:self.S]])
        rc[self.basic] = 0
        return rc

    def primal_feasible(self) -> bool:
        return all(x >= 0 for x in self.X[1:])

    def pivot(self, r: int, j: int) -> None:
        """Column j enters at basis position r (≥ 1)."""
        u = self.M.dot(self.column(j))
        ur = u[r]
        if ur == 0:
            raise ExactLPError("pivot on a zero element")
        num = ur * self.M - np.multiply.outer(u, self.M[r])
        M = num // self.d
        if not (M * self.d == num).all():
            raise ExactLPError("integer pivot: inexact division (the adjugate invariant is broken)")
        M[r] = self.M[r]
        if ur < 0:
            M, ur = -M, -ur
        self.M, self.d = M, ur
        old = self.basis[r]
        if old != _W:
            self.basic[old] = False
        self.basic[j] = True
        self.basis[r] = j
        self.B[:, r] = self.column(j)
        self._check_inverse("pivot")
        self.X = M.dot(self.rhs)
        self.pivots += 1

    def primal(self) -> None:
        """Primal simplex from a primal feasible basis to an optimal one."""
        bland, seen = False, set()
        while True:
            rc = self.reduced_costs()
            neg = np.flatnonzero(rc < 0)
            if not neg.size:
                return
            if bland:
                self._no_bland_cycle(seen)
            j = int(neg[0]) if bland else int(min(neg, key=lambda t: (rc[t], t)))
            u = self.M.dot(self.column(j))
            best = None
            for i in range(1, self.m):
                if u[i] > 0:
                    key = (Fraction(self.X[i], u[i]), self.basis[i])
                    if best is None or key < best[0]:
                        best = (key, i)
            if best is None:
                raise ExactLPError("primal simplex: unbounded (impossible: W ≥ min over λ ∈ Δ)")
            before = Fraction(self.X[0], self.d)
            self.pivot(best[1], j)
            if not self.primal_feasible() or Fraction(self.X[0], self.d) > before:
                raise ExactLPError("primal simplex: a pivot lost feasibility or raised the objective")
            bland = best[0][0] == 0
            if not bland:
                seen.clear()

    def dual(self) -> None:
        """Dual simplex from a dual feasible basis to an optimal one."""
        bland, seen = False, set()
        before = Fraction(self.X[0], self.d)
        while True:
            rows = [i for i in range(1, self.m) if self.X[i] < 0]
            if not rows:
                return
            if bland:
                self._no_bland_cycle(seen)
            r = (min(rows, key=lambda i: self.basis[i]) if bland
                 else min(rows, key=lambda i: (self.X[i], self.basis[i])))
            rho = self.M[r]
            arow = np.concatenate([self.Cl.dot(rho), -rho[:self.S]])     # row r of B⁻¹N, times d
            rc = self.reduced_costs()
            if (rc < 0).any() or Fraction(self.X[0], self.d) < before:
                raise ExactLPError("dual simplex: a pivot lost dual feasibility or lowered the objective")
            cand = np.flatnonzero((arow < 0) & ~self.basic)
            if not cand.size:
                raise ExactLPError("dual simplex: primal infeasible (impossible: λ = e_k, W large)")
            key, j = min(((Fraction(rc[t], -arow[t]), int(t)) for t in cand))
            before = Fraction(self.X[0], self.d)
            self.pivot(r, j)
            bland = key == 0
            if not bland:
                seen.clear()

    def _no_bland_cycle(self, seen: set) -> None:
        """A basis left twice by Bland's rule within one run of degenerate pivots is a cycle,
        which Bland's rule excludes (its choices depend on the basis alone): a bug, raised
        rather than looped."""
        key = frozenset(self.basis)
        if key in seen:
            raise ExactLPError("Bland's rule cycled (impossible with exact pivots)")
        seen.add(key)

    def result(self, start: str) -> ExactLPResult:
        """The current (optimal) basis' answer, verified exactly."""
        d, S, n = self.d, self.S, self.n
        bnum = self.M[0, :S]
        lnum = np.zeros(n, dtype=object)
        for i, j in enumerate(self.basis):
            if 0 <= j < n:
                lnum[j] = self.X[i]
        W = self.X[0]
        ok = (all(v >= 0 for v in bnum) and sum(bnum) == d and all(v >= 0 for v in lnum) and sum(lnum) == d)
        # min_k (A − Qi_k)·b = W and max_s (A·d − λᵀQi)_s = W (everything times d)
        ok = ok and min((self.A[None, :] - self.Qi).dot(bnum)) == W
        ok = ok and max(self.A * d - lnum.dot(self.Qi)) == W
        if not ok:
            raise ExactLPError("the optimal basis does not verify (witness and certificate disagree)")
        return ExactLPResult(delta=Fraction(W, d), belief=tuple(Fraction(v, d) for v in bnum),
                             lam=tuple(Fraction(v, d) for v in lnum), pivots=self.pivots, start=start)

    # starting bases
    def closed_form_basis(self) -> list:
        """λ = e_{k0} with k0 the least max_s (α − q_k)(s); W that maximum; every surplus basic
        but the tight state's (feasible by construction)."""
        G = (self.A[None, :] - self.Qi).max(axis=1)
        k0 = int(min(range(self.n), key=lambda k: (G[k], k)))
        g = self.A - self.Qi[k0]
        s0 = int(min(range(self.S), key=lambda s: (-g[s], s)))
        return [_W, k0] + [self.n + s for s in range(self.S) if s != s0]

    def guessed_basis(self, alpha_f, Q_f, belief, lam) -> list | None:
        """A basis from a floating-point answer: W, the surpluses of the states where the belief
        is ~0, and as many λ's (the support of ``lam``, then the vectors with the least slack
        (α − q)·b) as keep the basis nonsingular (a float Gram–Schmidt test; the exact factor
        decides)."""
        S = self.S
        b = None if belief is None else np.asarray(belief, float).reshape(-1)
        if b is not None and (b.shape != (S,) or not np.isfinite(b).all() or b.max() <= 0):
            b = None
        lam_f = None if lam is None else np.asarray(lam, float).reshape(-1)
        if lam_f is not None and (lam_f.shape != (self.n,) or not np.isfinite(lam_f).all()):
            lam_f = None
        if b is None and lam_f is None:
            return None
        if b is None:                                  # the belief is unknown: guess by λ's support
            k = np.argsort(-lam_f, kind="stable")[:S]
            order = list(k[lam_f[k] > 0])
            T = np.arange(S)
        else:
            T = np.flatnonzero(b > 1e-9 * b.max())
            slack = (alpha_f[None, :] - Q_f) @ b
            order = []
            if lam_f is not None:
                sup = np.flatnonzero(lam_f > 1e-12 * max(lam_f.max(), 1e-300))
                order = list(sup[np.argsort(-lam_f[sup], kind="stable")])
            near = np.argsort(slack, kind="stable")[:4 * S + 16]
            order += [int(k) for k in near if k not in set(order)]
        # columns restricted to the rows of T and the convexity row; W's is (1, …, 1, 0)
        w = np.r_[np.ones(len(T)), 0.0]
        E = [w / np.linalg.norm(w)]
        chosen: list = []
        for k in order:
            if len(chosen) == len(T):
                break
            v = np.r_[Q_f[k][T], 1.0]
            r = v - sum((e @ v) * e for e in E)
            if np.linalg.norm(r) > 1e-9 * max(np.linalg.norm(v), 1.0):
                E.append(r / np.linalg.norm(r))
                chosen.append(int(k))
        if len(chosen) != len(T):
            return None
        return [_W] + chosen + [self.n + s for s in range(S) if s not in set(T.tolist())]


def _split_start(start):
    if start is None:
        return None, None
    if isinstance(start, tuple) and len(start) == 2:
        return start
    return start, None


def exact_region_lp(alpha, Q, start=None) -> ExactLPResult:
    """δ(α, Q) exactly, with an optimal belief and an optimal λ (see the module docstring).

    Parameters
    ----------
    alpha : array_like, shape (S,)
        Floats (taken as the exact rationals they are), ints or Fractions.
    Q : array_like, shape (n, S), n ≥ 1
        The other vectors, same types.
    start : None, belief, or (belief, lam)
        A floating-point (approximate) optimum to start from: a belief of length S and/or λ of
        length n (either may be None). Only a guess: a wrong or inconsistent start costs pivots,
        never the answer.

    Returns
    -------
    ExactLPResult

    Raises
    ------
    ValueError
        On NaN/inf entries, empty or mismatched shapes. Never on valid input (an
        :class:`ExactLPError` would be a bug: the answer is verified before it is returned).
    """
    A, Qi, L = _integers(alpha, Q)
    return _solve(A, Qi, L, alpha, Q, start)


def _solve(A, Qi, L, alpha, Q, start) -> ExactLPResult:
    lp = _Simplex(A, Qi)
    belief, lam = _split_start(start)
    basis = None
    if belief is not None or lam is not None:
        with np.errstate(all="ignore"):
            af, Qf = np.asarray(alpha, dtype=float), np.asarray(Q, dtype=float)
        basis = lp.guessed_basis(af, Qf, belief, lam)
    if basis is not None and lp.factor(basis):
        if lp.primal_feasible():
            lp.primal()
            return _rescale(lp.result("given"), L)
        if (lp.reduced_costs() >= 0).all():
            lp.dual()
            return _rescale(lp.result("given-dual"), L)
    if not lp.factor(lp.closed_form_basis()):
        raise ExactLPError("the closed-form basis is singular (impossible)")
    lp.primal()
    return _rescale(lp.result("closed-form"), L)


def _rescale(res: ExactLPResult, L: int) -> ExactLPResult:
    """W = L·δ: back to the data's units (b and λ are unscaled)."""
    return ExactLPResult(delta=res.delta / L, belief=res.belief, lam=res.lam, pivots=res.pivots, start=res.start)


def decide(alpha, Q, epsilon, start=None) -> tuple[bool, ExactLPResult]:
    """``(useful, result)``: useful iff δ(α, Q) > ε, exactly.

    ε (float, int or Fraction, finite) is taken exactly. When useful, ``result.belief`` is an
    exact witness (min_q (α − q)·b = δ > ε); otherwise ``result.lam`` is an exact certificate
    (α ≤ λᵀQ + ε componentwise). ``start`` as in :func:`exact_region_lp`.
    """
    eps = _rational(epsilon, "epsilon")
    res = exact_region_lp(alpha, Q, start)
    return res.delta > eps, res


def check_verdict(alpha, Q, epsilon, useful: bool, result: ExactLPResult) -> bool:
    """Check a verdict from its certificate alone, in Fractions (no LP): for ``useful`` the
    belief is in Δ and min_q (α − q)·b > ε; otherwise λ ∈ Δ_Q and α ≤ λᵀQ + ε componentwise."""
    a = _rational_vector(alpha, "alpha")
    Qr = _rational_matrix(Q, "Q")
    eps = _rational(epsilon, "epsilon")
    if useful:
        b = result.belief
        if len(b) != len(a) or any(x < 0 for x in b) or sum(b) != 1:
            return False
        return min(sum((ai - qi) * bi for ai, qi, bi in zip(a, q, b)) for q in Qr) > eps
    lam = result.lam
    if len(lam) != len(Qr) or any(x < 0 for x in lam) or sum(lam) != 1:
        return False
    mu = result.mu(Q)
    return all(ai <= ms + eps for ai, ms in zip(a, mu))
