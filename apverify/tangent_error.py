"""The error η = sup_{b ∈ Δ(S)} |ρ(b) − ρ̃(b)| of a PWLC approximation ρ̃(b) = max_j b·α_j.

This is the reward error behind the ε of the paper's ε-submodularity lemma (Lemma 7, appendix
"Results from subsection 6.3") and Theorem 7: there ‖ρ − ρ̃‖_∞ ≤ η and ‖V − Ṽ‖_∞ ≤ η give
ε' = 4(γ + 1)η (:func:`lemma7_epsilon`).

Split η = max(η₊, η₋), η₊ = sup (ρ − ρ̃) and η₋ = sup (ρ̃ − ρ) (η₋ = 0 for tangents of a convex
ρ, which touch ρ from below).

* η₊: on the cell P_j = {b ∈ Δ : b·α_j ≥ b·α_i ∀i} where α_j is active, the gap ρ(b) − b·α_j is
  *convex* (ρ convex minus linear), so its maximum over the polytope P_j is attained at a vertex
  of P_j. Enumerating the cells' vertices therefore gives η₊ exactly (:func:`eta_certified`;
  the cells are found with a linear program, their vertices with Qhull or by enumeration).
* η₋: ρ̃ − ρ = max_j (b·α_j − ρ(b)) is a maximum of *concave* functions; each is maximised over
  the simplex by convex optimisation (closed form ln Σ_s e^{α_j(s)} for ρ = −H, SLSQP otherwise)
  and bounded above by the Frank–Wolfe duality gap.

For two states, :func:`eta_exact_2state` uses the breakpoints of the upper envelope in closed
form. :func:`eta_sampled` is a sampled lower bound for comparison.

The cells' vertices grow combinatorially with |S| (10 s at 12 states, no answer in 10 minutes at
20). Above :data:`CELLS_MAX_STATES` states, ``"auto"`` takes :func:`eta_simplicial`, an anytime
branch and bound on sub-simplices whose upper bound is proven at every stage (looser, never
unsound): on a simplex with vertices w_i, convexity gives ρ(b) ≤ Σ λ_i ρ(w_i) and every tangent
gives ρ̃(b) ≥ α_j·b, so sup (ρ − ρ̃) ≤ min_j max_i (ρ(w_i) − α_j·w_i).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from apverify.rewards import NegativeEntropy, PWLCReward

__all__ = ["EtaResult", "eta_exact_2state", "eta_certified", "eta_simplicial", "eta_sampled",
           "approximation_error", "lemma7_epsilon", "CELLS_MAX_STATES"]

#: ``approximation_error(method="auto")`` enumerates the cells' vertices up to this many states.
CELLS_MAX_STATES = 12


@dataclass(frozen=True)
class EtaResult:
    """η = sup_b |ρ(b) − ρ̃(b)| as computed by one method.

    Attributes
    ----------
    value : float
        |ρ − ρ̃| at ``argmax``: attained, so a lower bound on η (equal to η for the exact and
        certified methods, up to rounding).
    bound : float
        A proven upper bound on η (``inf`` for the sampled method, which proves none).
    argmax : ndarray, shape (S,)
        A belief where |ρ − ρ̃| = ``value``.
    method : str
        ``"exact-2state"``, ``"certified"`` or ``"sampled"``.
    over, under : float
        sup (ρ − ρ̃) and sup (ρ̃ − ρ) as found (``under`` = 0 up to rounding for tangents of a
        convex ρ, which touch it).
    evaluations : int
        Beliefs at which ρ was evaluated.
    detail : dict
        Method specifics (cells, vertices, tolerances).
    """

    value: float
    bound: float
    argmax: np.ndarray
    method: str
    over: float
    under: float
    evaluations: int
    detail: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        return {"value": self.value, "bound": self.bound if math.isfinite(self.bound) else None,
                "argmax": np.asarray(self.argmax).tolist(), "method": self.method, "over": self.over,
                "under": self.under, "evaluations": self.evaluations, "detail": self.detail}


def lemma7_epsilon(reward_error: float, gamma: float, horizon: int | None = None) -> float:
    """ε' = 4(γ + 1)η of the ε-submodularity lemma (Lemma 7) from the reward error ‖ρ − ρ̃‖_∞.

    The lemma needs ‖V^π_{t−1} − Ṽ^π_{t−1}‖_∞ ≤ η and ρ − ρ̃ ≤ η. For the same policy, a reward
    error e gives a value error of at most e·Σ_{k=0}^{h} γ^k over h decisions (h + 1 rewards,
    V_0 = ρ; ``DESIGN.md`` §2), or e/(1 − γ) without a horizon (γ < 1); η is that value error.
    """
    if horizon is None:
        if not 0 <= gamma < 1:
            raise ValueError(f"lemma7_epsilon: without a horizon expected 0 <= gamma < 1, found {gamma}")
        eta = reward_error / (1 - gamma)
    else:
        eta = reward_error * sum(gamma ** k for k in range(int(horizon) + 1))
    return 4 * (gamma + 1) * eta


def _vectors(gamma) -> np.ndarray:
    V = gamma.vectors if isinstance(gamma, PWLCReward) else np.asarray(gamma)
    V = np.array(V, dtype=float, ndmin=2)
    if V.ndim != 2 or V.shape[0] == 0 or not np.all(np.isfinite(V)):
        raise ValueError(f"tangent set: expected finite vectors of shape (m, S), found shape {V.shape}")
    return V


def _gap(rho, B, V) -> np.ndarray:
    """ρ(b) − ρ̃(b) at each row of B."""
    return np.asarray(rho.value(B), dtype=float) - (B @ V.T).max(axis=-1)


def _to_simplex(B) -> np.ndarray:
    B = np.maximum(np.asarray(B, dtype=float), 0.0)
    return B / B.sum(axis=-1, keepdims=True)


# --------------------------------------------------------------------------- η₋ (concave part)

def _under(rho, V) -> tuple[float, float, np.ndarray, int]:
    """sup_b max_j (b·α_j − ρ(b)): (value, upper bound, argmax, evaluations)."""
    m, n = V.shape
    if isinstance(rho, NegativeEntropy):
        # Convex conjugate of Σ b ln b on the simplex: sup_b b·α − Σ b ln b = ln Σ e^α at softmax(α).
        top = V.max(axis=1, keepdims=True)
        lse = top[:, 0] + np.log(np.exp(V - top).sum(axis=1)) - rho.offset
        j = int(np.argmax(lse))
        b = np.exp(V[j] - top[j])
        return float(lse[j]), float(lse[j]), b / b.sum(), m
    from scipy.optimize import minimize

    best, best_bound, best_b, evals = -np.inf, -np.inf, np.full(n, 1.0 / n), 0
    starts = np.vstack([np.eye(n) * (1 - 1e-9) + 1e-9 / n, np.full((1, n), 1.0 / n),
                        np.random.default_rng(0).dirichlet(np.ones(n), 64)])
    for j in range(m):  # one small convex program per vector; not a loop over states
        a = V[j]
        f0 = starts @ a - rho.value(starts)
        x0 = starts[int(np.argmax(np.where(np.isfinite(f0), f0, -np.inf)))]

        def neg(b, a=a):
            return float(rho.value(b) - b @ a)

        def neg_grad(b, a=a):
            g = np.asarray(rho.gradient(b), dtype=float) - a
            return np.clip(np.nan_to_num(g, nan=0.0), -1e12, 1e12)

        res = minimize(neg, x0, jac=neg_grad, method="SLSQP", bounds=[(0.0, 1.0)] * n,
                       constraints=[{"type": "eq", "fun": lambda b: b.sum() - 1.0, "jac": lambda b: np.ones(n)}],
                       options={"ftol": 1e-14, "maxiter": 500})
        b = _to_simplex(res.x)
        evals += int(res.nfev) + len(starts)
        value = float(b @ a - rho.value(b))
        if not value >= f0.max():
            b, value = x0, float(f0.max())
        grad = a - np.asarray(rho.gradient(b), dtype=float)  # ∇ of the concave b·a − ρ(b)
        # Frank–Wolfe gap: f(b') ≤ f(b) + ∇f(b)·(b' − b) ≤ f(b) + max_s ∇f(b)_s − ∇f(b)·b.
        if np.all(np.isfinite(grad)):
            bound = value + float(grad.max() - grad @ b)
        elif np.all(grad[np.isinf(grad)] < 0):  # −∞ only on coordinates where b(s) = 0
            fin = np.isfinite(grad)
            bound = value + float(grad[fin].max() - grad[fin] @ b[fin])
        else:
            bound = np.inf
        if value > best:
            best, best_b = value, b
        best_bound = max(best_bound, bound)
    return best, max(best_bound, best), best_b, evals


# --------------------------------------------------------------------------- η₊ (cells)

def _cell_constraints(V, j, tau):
    """Cell j in coordinates x = b[:−1] as A x ≤ r (simplex rows first); None when empty."""
    m, n = V.shape
    D = np.delete(V, j, axis=0) - V[j]
    A_t = D[:, :-1] - D[:, -1:]
    r_t = tau - D[:, -1]
    norm = np.linalg.norm(A_t, axis=1)
    flat = norm <= 1e-13 * (1 + np.abs(D).max(axis=1))
    if np.any(flat & (r_t < 0)):  # α_i − α_j is a positive constant on Δ: α_j never active
        return None
    A = np.vstack([-np.eye(n - 1), np.ones((1, n - 1)), A_t[~flat]])
    r = np.concatenate([np.zeros(n - 1), [1.0], r_t[~flat]])
    return A, r


def _vertices_enumerate(A, r) -> np.ndarray:
    """All vertices of {x : A x ≤ r} by solving every d×d subsystem (vectorised)."""
    d = A.shape[1]
    combos = np.array(list(itertools.combinations(range(len(A)), d)), dtype=int)
    M, rhs = A[combos], r[combos]
    ok = np.abs(np.linalg.det(M)) > 1e-12
    X = np.linalg.solve(M[ok], rhs[ok][..., None])[..., 0]
    slack = 1e-9 * (1 + np.abs(r))
    return X[np.all(X @ A.T <= r + slack, axis=1)]


def _vertices_qhull(A, r) -> np.ndarray | None:
    """Vertices of {x : A x ≤ r} with Qhull; None when the cell has no interior."""
    from scipy.optimize import linprog
    from scipy.spatial import HalfspaceIntersection

    norms = np.linalg.norm(A, axis=1)
    d = A.shape[1]
    # Chebyshev centre: max t s.t. A x + t‖A_k‖ ≤ r (a linear program).
    lp = linprog(np.r_[np.zeros(d), -1.0], A_ub=np.hstack([A, norms[:, None]]), b_ub=r,
                 bounds=[(None, None)] * d + [(0, 1)], method="highs")
    if lp.status != 0 or lp.x[-1] <= 1e-9:
        return None
    hs = HalfspaceIntersection(np.hstack([A, -r[:, None]]), lp.x[:d])
    return hs.intersections


def _cell_vertices(V, j, tau, engine) -> np.ndarray:
    cons = _cell_constraints(V, j, tau)
    if cons is None:
        return np.zeros((0, V.shape[1]))
    A, r = cons
    if A.shape[1] == 1:  # two states: an interval of x = b(s1)
        a, rr = A[:, 0], r
        lo = max([0.0] + (rr[a < 0] / a[a < 0]).tolist())
        hi = min([1.0] + (rr[a > 0] / a[a > 0]).tolist())
        X = np.array([[lo], [hi]]) if hi >= lo else np.zeros((0, 1))
    elif engine == "enumerate":
        X = _vertices_enumerate(A, r)
    else:
        try:
            X = _vertices_qhull(A, r)
        except Exception:  # Qhull precision errors: fall back to exhaustive enumeration
            X = _vertices_enumerate(A, r)
        if X is None:  # no interior: covered by the closures of the full-dimensional cells
            return np.zeros((0, V.shape[1]))
    B = np.hstack([X, 1 - X.sum(axis=1, keepdims=True)])
    B[np.abs(B) < 1e-12] = 0.0  # vertices on a face of the simplex have exact zeros
    return _to_simplex(B)


def _over_certified(rho, V, tol, engine):
    m, n = V.shape
    value, argmax, bound, count, cells = -np.inf, None, -np.inf, 0, 0
    for j in range(m):  # one polytope per tangent
        X = _cell_vertices(V, j, 0.0, engine)
        if len(X):
            cells += 1
            g = _gap(rho, X, V)
            count += len(X)
            i = int(np.argmax(g))
            if g[i] > value:
                value, argmax = float(g[i]), X[i]
        # Jensen on the tol-enlarged cell: its vertices' hull contains P_j despite rounding.
        Xb = _cell_vertices(V, j, tol, engine)
        if len(Xb):
            count += len(Xb)
            bound = max(bound, float(np.max(np.asarray(rho.value(Xb), float) - Xb @ V[j])))
    return value, max(bound, value), argmax, count, cells


def eta_certified(rho, gamma, *, tol: float = 1e-9, engine: str = "qhull") -> EtaResult:
    """Certified η = sup_b |ρ(b) − ρ̃(b)| for any number of states.

    η₊ = sup (ρ − ρ̃) is the largest gap at a vertex of a cell P_j (the gap is convex on each
    cell, so this is exact). ``bound`` repeats the vertex evaluation of g_j = ρ − b·α_j on the
    cells enlarged by ``tol`` (b·(α_i − α_j) ≤ tol), whose vertices' convex hull contains P_j
    even with rounding in the vertex coordinates; by Jensen's inequality, max of g_j over those
    vertices ≥ sup_{P_j} g_j ≥ sup_{P_j} (ρ − ρ̃). η₋ is bounded by the Frank–Wolfe gap of its
    concave programs. ``bound`` adds a rounding allowance 1e-12·(1 + max|α|) for the
    floating-point evaluation of ρ and b·α. Cells whose inscribed ball has radius ≤ 1e-9 are
    skipped by Qhull (they lie in the closure of the other cells up to that width). Requires ρ
    convex on the simplex.

    Parameters
    ----------
    rho : BeliefReward
        Convex, vectorised ``value`` (and ``gradient`` for η₋ unless ρ = −H).
    gamma : PWLCReward or array_like (m, S)
    tol : float
        Enlargement of the cells for ``bound``; 1e-9 is far above Qhull's coordinate error
        (≈1e-14) and moves ``bound`` by about tol·max|α|.
    engine : {"qhull", "enumerate"}
        Vertices by :class:`scipy.spatial.HalfspaceIntersection` (cells found by a linear
        program), or by solving every d×d subsystem (small instances; a cross-check).
    """
    V = _vectors(gamma)
    m, n = V.shape
    if n == 1:
        g = float(np.asarray(rho.value(np.ones((1, 1))), float)[0] - V.max())
        return EtaResult(abs(g), abs(g), np.ones(1), "certified", g, -g, 1)
    over, over_bound, b_over, count, cells = _over_certified(rho, V, tol, engine)
    under, under_bound, b_under, evals = _under(rho, V)
    value = max(over, under)
    argmax = b_over if over >= under else b_under
    rounding = 1e-12 * (1.0 + float(np.abs(V).max()))  # floating-point allowance on the bound
    return EtaResult(float(value), float(max(over_bound, under_bound, value) + rounding), argmax, "certified",
                     float(over), float(under), count + evals,
                     {"cells": cells, "tol": tol, "engine": engine, "over_bound": float(over_bound),
                      "under_bound": float(under_bound)})


def eta_exact_2state(rho, gamma) -> EtaResult:
    """Exact η for two states, from the envelope's breakpoints in closed form.

    With p = b(s1), ρ̃(p) = max_j ℓ_j(p), ℓ_j(p) = α_j(s2) + (α_j(s1) − α_j(s2))·p. The gap ρ − ρ̃
    is convex between consecutive breakpoints of the envelope, so sup (ρ − ρ̃) is attained at
    p ∈ {0, 1} or where two lines cross; all pairwise crossings in [0, 1] are evaluated. η₋ =
    sup (ρ̃ − ρ) is a concave 1-D maximisation per line (closed form for −H, otherwise bounded
    Brent search with a tangent-line bound).
    """
    V = _vectors(gamma)
    if V.shape[1] != 2:
        raise ValueError(f"eta_exact_2state: expected 2 states, found {V.shape[1]}")
    slope, icpt = V[:, 0] - V[:, 1], V[:, 1]
    ds = slope[:, None] - slope[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = (icpt[None, :] - icpt[:, None]) / ds
    iu = np.triu_indices(len(V), 1)
    p = cross[iu][np.isfinite(cross[iu]) & (np.abs(ds[iu]) > 1e-15)]
    p = np.unique(np.concatenate([[0.0, 1.0], np.clip(p[(p >= 0) & (p <= 1)], 0, 1)]))
    B = np.stack([p, 1 - p], axis=1)
    g = _gap(rho, B, V)
    i = int(np.argmax(g))
    over, b_over = float(g[i]), B[i]
    if isinstance(rho, NegativeEntropy):
        under, under_bound, b_under, evals = _under(rho, V)
    else:
        under, under_bound, b_under, evals = _under_1d(rho, V)
    value = max(over, under)
    return EtaResult(float(value), float(max(over, under_bound, value)), b_over if over >= under else b_under,
                     "exact-2state", over, float(under), len(p) + evals,
                     {"breakpoints": len(p), "under_bound": float(under_bound)})


def _under_1d(rho, V):
    from scipy.optimize import minimize_scalar

    best, best_bound, best_b, evals = -np.inf, -np.inf, np.array([0.5, 0.5]), 0
    for a in V:  # one concave 1-D maximisation per line
        def f(p, a=a):
            b = np.array([p, 1 - p])
            return float(b @ a - rho.value(b))

        res = minimize_scalar(lambda p: -f(p), bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-12})
        cands = [(f(0.0), 0.0), (f(1.0), 1.0), (-float(res.fun), float(res.x))]
        value, p = max(cands)
        evals += int(res.nfev) + 2
        b = np.array([p, 1 - p])
        dp = float((a - np.asarray(rho.gradient(b), float)) @ np.array([1.0, -1.0]))  # f'(p)
        bound = value + max(dp * (0 - p), dp * (1 - p)) if math.isfinite(dp) else np.inf
        if value > best:
            best, best_b = value, b
        best_bound = max(best_bound, bound)
    return best, max(best_bound, best), best_b, evals


def eta_sampled(rho, gamma, *, n_samples: int = 20000, seed=None) -> EtaResult:
    """A sampled lower bound on η: max |ρ − ρ̃| over Dirichlet(1) and Dirichlet(0.3) beliefs,
    the corners and the centre. ``bound`` is ``inf`` (sampling proves no upper bound)."""
    V = _vectors(gamma)
    n = V.shape[1]
    rng = np.random.default_rng(seed)
    half = max(n_samples // 2, 1)
    B = np.vstack([np.eye(n), np.full((1, n), 1.0 / n), rng.dirichlet(np.ones(n), half),
                   rng.dirichlet(np.full(n, 0.3), n_samples - half)])
    g = _gap(rho, B, V)
    i = int(np.argmax(np.abs(g)))
    return EtaResult(float(abs(g[i])), math.inf, B[i], "sampled", float(g.max()), float(-g.min()), len(B),
                     {"n_samples": len(B)})


def eta_simplicial(rho, gamma, *, budget_seconds: float = 5.0, max_regions: int = 200_000,
                   rtol: float = 1e-3) -> EtaResult:
    """A proven upper bound on η₊ = sup (ρ − ρ̃) for a convex ρ by branch and bound on sub-simplices
    (module docstring), with η₋ as in :func:`eta_certified`.

    Each region's bound min_j max_i (ρ(w_i) − α_j·w_i) is an upper bound on the gap over the region
    (Jensen for ρ, one tangent below ρ̃); the region of largest bound is split at the midpoint of
    its longest edge until the largest bound is within ``rtol`` of the best gap found at a vertex
    or centroid, or ``budget_seconds`` / ``max_regions`` is spent. ``bound`` is the largest bound
    over the regions left (plus a rounding allowance), ``value`` the best gap attained."""
    import heapq
    import time

    V = _vectors(gamma)
    m, n = V.shape
    deadline = time.monotonic() + float(budget_seconds)
    rounding = 1e-12 * (1.0 + float(np.abs(V).max()))

    def rho_at(W):
        return np.asarray(rho.value(W), float)

    def bound_of(W, rw):
        return float(np.min(np.max(rw[:, None] - W @ V.T, axis=0)))

    best, best_b, evals = -np.inf, None, 0

    def attain(X):
        nonlocal best, best_b, evals
        g = _gap(rho, X, V)
        evals += len(X)
        i = int(np.argmax(g))
        if g[i] > best:
            best, best_b = float(g[i]), X[i]

    W0 = np.eye(n)
    r0 = rho_at(W0)
    attain(np.vstack([W0, W0.mean(axis=0, keepdims=True)]))
    heap = [(-bound_of(W0, r0), 0, W0, r0)]
    count, regions = 1, 1
    while heap and regions < max_regions and time.monotonic() < deadline:
        ub = -heap[0][0]
        if ub - best <= rtol * max(1.0, abs(best)):
            break
        _, _, W, rw = heapq.heappop(heap)
        d = ((W[:, None, :] - W[None, :, :]) ** 2).sum(axis=2)
        p, q = np.unravel_index(int(np.argmax(d)), d.shape)
        mid = 0.5 * (W[p] + W[q])
        rm = rho_at(mid[None])[0]
        attain(np.vstack([mid[None], W.mean(axis=0, keepdims=True)]))
        for k in (p, q):
            Wc, rc = W.copy(), rw.copy()
            Wc[k], rc[k] = mid, rm
            heapq.heappush(heap, (-bound_of(Wc, rc), count, Wc, rc))
            count += 1
        regions += 1
    over_bound = max(-heap[0][0] if heap else best, best)
    under, under_bound, b_under, ev2 = _under(rho, V)
    value = max(best, under)
    argmax = best_b if best >= under else b_under
    return EtaResult(float(value), float(max(over_bound, under_bound, value) + rounding), argmax, "simplicial",
                     float(best), float(under), evals + ev2,
                     {"regions": regions, "budget_seconds": float(budget_seconds), "over_bound": float(over_bound),
                      "under_bound": float(under_bound), "rtol": rtol})


def approximation_error(rho, gamma, *, method: str = "auto", seed=None, **options) -> EtaResult:
    """η by ``method``: ``"exact"`` (2 states), ``"certified"`` (the cells' vertices),
    ``"simplicial"`` (:func:`eta_simplicial`, any number of states, a looser proven bound),
    ``"sampled"`` or ``"auto"`` (exact for 2 states, certified up to :data:`CELLS_MAX_STATES`
    states, simplicial above)."""
    n = _vectors(gamma).shape[1]
    if method == "auto":
        method = "exact" if n == 2 else ("certified" if n <= CELLS_MAX_STATES else "simplicial")
    if method == "exact":
        return eta_exact_2state(rho, gamma)
    if method == "certified":
        return eta_certified(rho, gamma, **options)
    if method == "simplicial":
        return eta_simplicial(rho, gamma, **options)
    if method == "sampled":
        return eta_sampled(rho, gamma, seed=seed, **options)
    raise ValueError("approximation_error.method: expected auto, exact, certified, simplicial or sampled, "
                     f"found {method!r}")
