"""Convexity of a belief reward ρ on the simplex Δ(S) (paper Sections 3.1 and 6.3).

Tangents are lower bounds of ρ (ρ̃ ≤ ρ, the premise of the error bound of Theorem 7) only when ρ
is convex on Δ(S). :func:`check_convexity` decides it symbolically from the sympy Hessian where
sympy can (zero, diagonal, or constant Hessians), and otherwise numerically: the Hessian
restricted to the tangent space {d : Σ_s d(s) = 0} at sampled beliefs, and Jensen's inequality on
random pairs (which also covers non-smooth ρ such as max-belief).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from apverify.rewards import BeliefReward, ExpressionReward, NegativeEntropy, PWLCReward

__all__ = ["NotConvexError", "ConvexityResult", "check_convexity", "require_convex", "as_expression"]


class NotConvexError(ValueError):
    """ρ is not convex on the belief simplex, so its tangents are not lower bounds of ρ."""



@dataclass(frozen=True)
class ConvexityResult:
    """Whether ρ is convex on the simplex, how that was decided, and a witness if it is not.

    ``method`` is ``"known"`` (by construction), ``"symbolic"`` (sympy decided the Hessian) or
    ``"numeric"`` (no violation among sampled beliefs: evidence, not proof). ``witness`` is a
    belief (Hessian test) or ``(x, y, λ)`` (Jensen test) where convexity fails.
    """

    convex: bool
    method: str
    detail: str
    witness: tuple | None = None

    def to_json(self) -> dict:
        w = None if self.witness is None else [np.asarray(v).tolist() for v in self.witness]
        return {"convex": self.convex, "method": self.method, "detail": self.detail, "witness": w}


def _simplex_basis(n: int) -> np.ndarray:
    """Orthonormal basis (n, n−1) of the tangent space {d : Σ_s d(s) = 0} of the simplex."""
    from scipy.linalg import null_space

    return null_space(np.ones((1, n)))


def as_expression(rho, n_states: int | None = None) -> ExpressionReward:
    """ρ as an :class:`ExpressionReward` (a string, a sympy expression, or a known reward)."""
    import sympy as sp

    if isinstance(rho, ExpressionReward):
        return rho
    if isinstance(rho, (str, sp.Expr)):
        return ExpressionReward(rho, n_states)
    if n_states is None:
        raise ValueError(f"as_expression: give n_states for {rho!r}")
    if isinstance(rho, NegativeEntropy):
        r = ExpressionReward("sum(b*log(b))", n_states)
        return r if not rho.offset else ExpressionReward(r.expr + sp.nsimplify(rho.offset), n_states)
    if isinstance(rho, PWLCReward) and rho.vectors.shape[1] == n_states:
        b = sp.symbols(f"b1:{n_states + 1}", positive=True)
        rows = [sum(sp.nsimplify(a) * x for a, x in zip(row, b)) for row in rho.vectors.tolist()]
        return ExpressionReward(rows[0] if len(rows) == 1 else sp.Max(*rows), n_states)
    raise ValueError(f"as_expression: no sympy form for {rho!r} over {n_states} states")


def check_convexity(rho, n_states: int | None = None, *, n_samples: int = 2000,
                    tol: float = 1e-9, seed=0) -> ConvexityResult:
    """Decide whether ρ is convex on the belief simplex Δ(S).

    Convexity on Δ(S) means dᵀ∇²ρ(b)d ≥ 0 for directions with Σ_s d(s) = 0 (Jensen's
    inequality ρ(λx + (1−λ)y) ≤ λρ(x) + (1−λ)ρ(y) for non-smooth ρ).

    1. PWLC rewards and negative entropy are convex by construction (``"known"``).
    2. Symbolic (``"symbolic"``): the Hessian is zero (affine ρ); diagonal with entries sympy
       proves non-negative for positive b (convex, e.g. Σ b ln b, Σ b²) or negative (concave
       on Δ, e.g. +H); or constant (eigenvalues on the tangent space).
    3. Numeric (``"numeric"``): ``n_samples`` Dirichlet(1) and Dirichlet(0.3) beliefs; the least
       eigenvalue of the projected Hessian must be ≥ −tol·max(1, |largest|), and Jensen's
       inequality must hold within tol·(1 + |rhs|) on as many random pairs.

    Parameters
    ----------
    rho : BeliefReward, str or sympy.Expr
    n_states : int, optional
        Required unless ρ is an expression that names its states.
    n_samples : int
        Beliefs sampled by the numeric check.
    tol : float
        Relative tolerance of the numeric check; 1e-9 is far above rounding error (≈1e-15) and
        far below any curvature a user means.
    seed : int or numpy.random.Generator

    Returns
    -------
    ConvexityResult
    """
    if isinstance(rho, BeliefReward) and rho.is_pwlc:
        return ConvexityResult(True, "known", "PWLC: a maximum of linear functions is convex")
    if isinstance(rho, NegativeEntropy):
        return ConvexityResult(True, "known", "Σ b ln b: Hessian diag(1/b(s)) is positive definite")
    if isinstance(rho, (ExpressionReward, str)) or not isinstance(rho, BeliefReward):
        rho = as_expression(rho, n_states)
        n_states = rho.n_states
        decided = _symbolic_convexity(rho)
        if decided is not None:
            return decided
    if n_states is None:
        raise ValueError(f"check_convexity: give n_states for {rho!r}")
    return _numeric_convexity(rho, int(n_states), n_samples, tol, np.random.default_rng(seed))


def _symbolic_convexity(rho: ExpressionReward) -> ConvexityResult | None:
    import sympy as sp

    n = rho.n_states
    if n == 1:
        return ConvexityResult(True, "symbolic", "one state: the simplex is a point")
    if not rho.is_smooth:
        return None
    H = rho.sympy_hessian
    if all(h.is_zero for h in H):
        return ConvexityResult(True, "symbolic", f"affine: the Hessian of {rho.text} is zero")
    diagonal = all(H[i, j].is_zero for i in range(n) for j in range(n) if i != j)
    if diagonal:
        entries = [sp.simplify(H[i, i]) for i in range(n)]
        shown = ", ".join(map(str, entries))
        if all(e.is_nonnegative for e in entries):
            return ConvexityResult(True, "symbolic", f"Hessian diag({shown}) >= 0 for b > 0")
        if all(e.is_negative for e in entries):
            return ConvexityResult(False, "symbolic",
                                   f"{rho.text} is not convex: its Hessian diag({shown}) is negative "
                                   f"definite on the simplex (ρ is concave there)",
                                   (np.full(n, 1.0 / n),))
    if not H.free_symbols:
        Q = _simplex_basis(n)
        eig = np.linalg.eigvalsh(Q.T @ np.array(H.evalf(), dtype=float) @ Q)
        if eig.min() >= 0:
            return ConvexityResult(True, "symbolic", f"constant Hessian, eigenvalues on the simplex {eig.tolist()}")
        return ConvexityResult(False, "symbolic", f"{rho.text} is not convex: constant Hessian has eigenvalue "
                               f"{eig.min():.6g} < 0 on the simplex", (np.full(n, 1.0 / n),))
    return None


def _numeric_convexity(rho, n, n_samples, tol, rng) -> ConvexityResult:
    if n == 1:
        return ConvexityResult(True, "numeric", "one state: the simplex is a point")
    P = np.concatenate([rng.dirichlet(np.ones(n), n_samples), rng.dirichlet(np.full(n, 0.3), n_samples),
                        np.full((1, n), 1.0 / n)])
    P = np.maximum(P, 1e-12)
    P /= P.sum(axis=1, keepdims=True)
    if isinstance(rho, ExpressionReward) and rho.is_smooth:
        Q = _simplex_basis(n)
        H = rho.hessian(P)
        ok = np.all(np.isfinite(H), axis=(1, 2))
        if np.any(ok):
            eig = np.linalg.eigvalsh(np.einsum("ki,nkl,lj->nij", Q, H[ok], Q))
            scale = np.maximum(1.0, np.abs(eig).max(axis=1))
            i = int(np.argmin(eig[:, 0] / scale))
            if eig[i, 0] < -tol * scale[i]:
                b = P[ok][i]
                return ConvexityResult(False, "numeric",
                                       f"{rho.text} is not convex: its Hessian on the simplex has eigenvalue "
                                       f"{eig[i, 0]:.6g} < 0 at b = {np.round(b, 6).tolist()}", (b,))
    X, Y = P, P[rng.permutation(len(P))]
    lam = rng.random(len(P))[:, None]
    rx, ry, rm = rho.value(X), rho.value(Y), rho.value(lam * X + (1 - lam) * Y)
    rhs = lam[:, 0] * rx + (1 - lam[:, 0]) * ry
    excess = np.where(np.isfinite(rm) & np.isfinite(rhs), rm - rhs, -np.inf)
    scale = 1.0 + np.abs(np.where(np.isfinite(rhs), rhs, 0.0))
    i = int(np.argmax(excess / scale))
    if excess[i] > tol * scale[i]:
        return ConvexityResult(False, "numeric",
                               f"{getattr(rho, 'text', rho)!s} is not convex: Jensen's inequality fails by "
                               f"{excess[i]:.6g} at x = {np.round(X[i], 6).tolist()}, "
                               f"y = {np.round(Y[i], 6).tolist()}, λ = {lam[i, 0]:.6g}",
                               (X[i], Y[i], np.array(lam[i, 0])))
    return ConvexityResult(True, "numeric", f"no violation among {len(P)} sampled beliefs and pairs "
                           f"(tolerance {tol:g}); evidence, not a proof")


def require_convex(rho, n_states: int | None = None, **kwargs) -> ConvexityResult:
    """:func:`check_convexity`, raising :class:`NotConvexError` (with its detail) if ρ is not convex."""
    result = check_convexity(rho, n_states, **kwargs)
    if not result.convex:
        raise NotConvexError(result.detail)
    return result
