r"""The rounding of a value computed by the exhaustive tree, bounded from the model and the computation,
so that a lattice inequality on Q tables is never judged finer than it (issue 26, deliverable 1).

:func:`apverify.setfun.rounding_floor` bounds a difference of k values of magnitude ≤ M, each produced
by n float operations, by :math:`(k\gamma_n + \gamma_{k-1})kM` (:math:`\gamma_n = nu/(1-nu)`,
u = 2⁻⁵³), with n = 256 when nobody says. :func:`tree_rounding` derives n and a proven bound on the
error of each value of :math:`Q_t(b, \cdot)` or :math:`V_t(b)` as the tree computes them.

**Operations along a path** (the standard model :math:`\mathrm{fl}(x\circ y) = (x\circ y)(1+\delta)`,
:math:`|\delta| \le u`; Higham, *Accuracy and Stability of Numerical Algorithms*, Lemmas 3.1 and 3.3:
a product of n factors :math:`(1+\delta_i)^{\pm 1}` is :math:`1+\theta_n`, :math:`|\theta_n| \le \gamma_n`,
and :math:`(1+\theta_j)(1+\theta_k) = 1+\theta_{j+k}`). One decision from a belief b with a set 𝔞
(|𝔞| ≤ N sensors, at most Z joint observations):

* prediction :math:`(bT)(s') = \sum_s b(s)T(s,s')`: an inner product of |S| terms, |S| roundings;
* the joint observation :math:`O_{\mathfrak a}(s', \mathbf z) = \prod_{i\in\mathfrak a} O_i(s', z_i)`:
  at most N − 1; the unnormalised posterior :math:`u_{\mathbf z} = (bT)\odot O_{\mathfrak a,\mathbf z}`: 1;
* :math:`\Pr(\mathbf z) = \sum_{s'} u_{\mathbf z}(s')`: |S| − 1 (non-negative terms: a relative error);
  the posterior :math:`u_{\mathbf z}/\Pr(\mathbf z)`: 1.

So every posterior component at depth d carries a relative error :math:`\theta_{d(2|S|+N)}` (its
inputs' errors propagate through non-negative linear maps and divisions). Backing up one level,
:math:`\rho(b) + \gamma\sum_{\mathbf z}\Pr(\mathbf z)V(b^{\mathbf z})` adds Z + 2 roundings (the products,
the sum of Z terms, γ, ρ); a max over actions or a greedy comparison adds none (the choices are taken
as made: a float comparison may pick another set among near ties, which is a different computation, not
its rounding). ρ = −H at a belief: |S| + 2 (the log, the product, |S| − 1 additions). Every term of
the expanded expression for a value with t decisions therefore carries at most

.. math:: n_t = t\,(2|S| + N + Z + 3) + |S| + 2

factors :math:`(1+\delta)^{\pm1}`, and the sum of the terms' magnitudes is at most
:math:`W_t R` with :math:`W_t = \sum_{k\le t}\gamma^k` (t + 1 rewards with V_0 = ρ, t with V_0 = 0) and
R a bound on |ρ(b)| + |R(s, 𝔞)| (ln|S| + |offset| for −H, the largest entry for a PWLC ρ or a state
reward). The logarithm of a perturbed argument adds an *absolute* error: :math:`\ln(x(1+\theta)) =
\ln x + \ln(1+\theta)`, at most :math:`\gamma` times the probability mass, 1 per reward. Hence each
computed value is off by at most

.. math:: E_t = \gamma_{n_t}\, W_t\, (R + 1),

and a difference of k values by :math:`kE_t + \gamma_{k-1} k M` (M the largest |value| compared; the
shift a check adds is one more rounding of at most uM per value). :meth:`TreeRounding.n_ops` is the
operation count that makes :func:`~apverify.setfun.rounding_floor` at least that bound for a table of
magnitude M, so the lattice checks of :mod:`apverify.setfun` use it unchanged.

**Scalar comparisons of values** (Theorems 3, 4, 6, 7, matroid-greedy, Lemmas 8, 9 and eoptimal2: their
conclusions and Q's sign; the convexity gaps).
A comparison :math:`x \le y` of two computed quantities is decided on the float difference
:math:`\hat x - \hat y`, whose error is at most :math:`e_x + e_y + u(|\hat x| + |\hat y|)` (each
operand's error and the subtraction's rounding; :func:`difference_error`). For a tree value with t
decisions plus a shift c (the check's constant times :math:`W_t`, formed by t + 1 powers within one ulp,
t additions and one product: :math:`\gamma_{3t+3}|c|W_t`) the operand error is
:math:`E_t + \gamma_{3t+3}|c|W_t + u|\hat v|` (:func:`value_error`); a multiple :math:`r\hat v` of it
adds :math:`r` times that, the constant's own relative error times :math:`r|\hat v|` and one rounding
(:func:`scaled_error`). :func:`ops_for` turns that absolute bound into the operation count n with
``rounding_floor(max(1, |scale|), n, 2)`` at least the bound, which :func:`apverify.setfun.decide_at_most`
takes as ``n_ops``; :func:`at_most` does both. A value at a belief formed as a float mixture of beliefs
(:math:`\lambda b_1 + (1-\lambda)b_2`: three roundings per component, a relative perturbation of the
input) is covered by the count of t + 1 decisions (:math:`2|S|+N+Z+3 \ge 3` more factors, and the
larger :math:`W_{t+1}`): :func:`mixture_rounding`.

Assumptions stated: beliefs merged by the tree at 12 decimals are the same belief (the merge is exact
when they are mathematically equal, as in every model here). A ρ other than −H or a PWLC ρ (a
:class:`~apverify.rewards.ExpressionReward` (a sympy ρ), :class:`~apverify.variants.MarginalNegativeEntropy`, ...) gets no
derived count: :func:`tree_rounding` returns ``None`` and setfun's default n = 256 applies. That default
is **not** a proven bound there: a user's ρ may take any number of operations, and its error is not
relative (an expression with cancellation has none), so no count from its expression tree alone bounds
it (e.g. ``log(sum(b**q))`` near q = 1 loses digits no operation count shows, and ``max(b)`` or a
piecewise ρ has no smooth chain at all). Bounding it would need a forward error analysis of the
lambdified expression at each belief (running error bounds or interval arithmetic), not a count. Those
models keep the fixed floor, and their verdicts rely on ``tol``'s band (1e-12 relative by default,
above the 256-operation floor) as before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from apverify.rewards import NegativeEntropy, PWLCReward
from apverify.setfun import UNIT_ROUNDOFF, gamma_n

__all__ = ["TreeRounding", "tree_rounding", "FLOOR_TEXT", "VALUES_FLOOR_TEXT", "value_error", "scaled_error", "difference_error",
           "ops_for", "at_most", "mixture_rounding", "worst_status", "ratio_error", "sign_status"]

#: The ``floor`` line of a result's tolerance where the lattice checks use :func:`tree_rounding`.
FLOOR_TEXT = ("rounding floor of each lattice inequality derived from the computation (proofs_checks._rounding): "
              "n_t = t(2|S| + N + Z + 3) + |S| + 2 operations per value, E_t = gamma_(n_t) W_t (R + 1) per value")
#: The ``floor`` line where the comparisons of values and bounds (:func:`at_most`) also use it.
VALUES_FLOOR_TEXT = ("rounding floor of each lattice inequality and each comparison of values or bounds derived from "
                     "the computation (proofs_checks._rounding): E_t = gamma_(n_t) W_t (R + 1) per tree value with t "
                     "decisions, n_t = t(2|S| + N + Z + 3) + |S| + 2, plus the shift's, the constants' and the "
                     "comparison's own roundings; n = 256 operations per value where the reward's rounding is not "
                     "derived (a rho other than -H or PWLC)")


@dataclass(frozen=True)
class TreeRounding:
    """A proven bound on the rounding of each tree value: ``n_chain`` operations along any term's path,
    ``error`` = E_t the absolute bound per value (module docstring)."""

    n_chain: int
    error: float

    def n_ops(self, scale: float, n_terms: int) -> int:
        r"""The n with :math:`(k\gamma_n + \gamma_{k-1})kM \ge kE_t + \gamma_{k-1}kM + kuM` for M = ``scale``,
        k = ``n_terms``: :math:`\gamma_n \ge E_t/(kM) + u/k` (γ grows at least linearly in n)."""
        k, M = max(int(n_terms), 1), abs(float(scale))
        if M == 0:
            return self.n_chain
        need = self.error / (k * M) + UNIT_ROUNDOFF / k
        n = max(self.n_chain + 1, int(math.ceil(need / UNIT_ROUNDOFF)) + 1)
        while gamma_n(n) < need:   # pragma: no cover - the ceil above already suffices for nu << 1
            n *= 2
        return n


def _reward_bound(model):
    """R: a bound on |ρ(b)| plus |R(s, 𝔞)| over beliefs and sets, or None when it is not derived here."""
    rho = getattr(model, "belief_reward", None)
    if rho is None:
        total, extra = 0.0, 0
    elif isinstance(rho, NegativeEntropy):
        total, extra = math.log(model.n_states) + abs(float(rho.offset)), 0
    elif isinstance(rho, PWLCReward):
        total, extra = float(np.max(np.abs(np.asarray(rho.vectors, float)))), model.n_states
    else:
        return None
    R = getattr(model, "state_reward", None)
    if R is not None:
        total += float(np.max(np.abs(np.asarray(R, float))))
    return total, extra


def tree_rounding(model, t: int, *, terminal=None) -> TreeRounding | None:
    """The :class:`TreeRounding` of the tree's V_t(b) and Q_t(b, ·) on ``model`` (module docstring), or
    ``None`` when the reward is of a kind the derivation does not cover."""
    rb = _reward_bound(model)
    if rb is None or not hasattr(model, "n_sensors"):
        return None
    R, extra = rb
    S, N = int(model.n_states), int(model.n_sensors)
    Z = int(np.prod([np.asarray(o).shape[1] for o in model.sensors])) if N else 1
    t = max(int(t), 0)
    n = t * (2 * S + N + Z + 3) + S + 2 + extra
    g = float(model.discount)
    W = float(sum(g ** k for k in range(t if terminal == "zero" else t + 1)))
    return TreeRounding(n, gamma_n(n) * W * (R + 1.0))


def mixture_rounding(model, t: int, *, terminal=None) -> TreeRounding | None:
    """The rounding of the tree's value with t decisions at a belief computed as a float mixture of two
    beliefs (module docstring): :func:`tree_rounding` with t + 1 decisions."""
    return tree_rounding(model, int(t) + 1, terminal=terminal)


def value_error(rounding: TreeRounding | None, values, *, shift: float = 0.0, t: int = 0):
    r"""Per value, a bound on the error of a computed tree value plus a computed shift ``shift``
    (:math:`c W_t`, already multiplied): :math:`E_t + \gamma_{3t+3}|c W_t| + u|\hat v|`; ``None`` when
    ``rounding`` is ``None`` (no derived count)."""
    if rounding is None:
        return None
    v = np.abs(np.asarray(values, float))
    return rounding.error + gamma_n(3 * max(int(t), 0) + 3) * abs(float(shift)) + UNIT_ROUNDOFF * v


def scaled_error(error, values, ratio: float, rel: float = 0.0):
    r"""The error of :math:`\mathrm{fl}(r\hat v)` for operands ``values`` with errors ``error``:
    :math:`r e + (\mathrm{rel} + u)\,r|\hat v|` (``rel``: the computed r's relative error); ``None`` passes."""
    if error is None:
        return None
    r = abs(float(ratio))
    return r * np.asarray(error, float) + (float(rel) + UNIT_ROUNDOFF) * r * np.abs(np.asarray(values, float))


def difference_error(e_x, e_y, x, y):
    r"""A bound on the error of :math:`\mathrm{fl}(\hat x - \hat y)`: :math:`(e_x + e_y + u(|\hat x| + |\hat y|))`
    times :math:`1 + 10^{-6}` for the second-order terms the first-order sum leaves out; ``None`` passes."""
    if e_x is None or e_y is None:
        return None
    tot = (np.asarray(e_x, float) + np.asarray(e_y, float)
           + UNIT_ROUNDOFF * (np.abs(np.asarray(x, float)) + np.abs(np.asarray(y, float))))
    return tot * (1.0 + 1e-6)


def ops_for(error, scale) -> int | None:
    r"""The smallest n (power of two above the ceiling) with
    ``rounding_floor(max(1, |scale|), n, 2)`` :math:`= (2\gamma_n + \gamma_1)\,2\,s \ge` ``error``,
    the operation count that makes :func:`apverify.setfun.decide_at_most`'s floor at least a proven
    bound on the compared difference's error; ``None`` or NaN passes (setfun's default), an infinite
    error gives an infinite floor."""
    if error is None or math.isnan(float(error)):
        return None
    if math.isinf(float(error)):
        return int(1 / UNIT_ROUNDOFF)          # gamma_n = inf: nothing is finer than an unbounded error
    s, e = max(1.0, abs(float(scale))), float(error)
    need = e / (4.0 * s)
    n = max(1, int(math.ceil(need / UNIT_ROUNDOFF)) + 1)
    while gamma_n(n) < need:   # pragma: no cover - the ceil above already suffices for nu << 1
        n *= 2
    return n


def at_most(x, y, scale, error, *, tol=None) -> str:
    """:func:`apverify.setfun.decide_at_most` of ``x <= y`` whose floor is at least ``error`` (an absolute
    bound on the rounding of x − y, e.g. from :func:`difference_error`; ``None``: setfun's default)."""
    from apverify import setfun

    return setfun.decide_at_most(x, y, scale, tol=tol, n_ops=ops_for(error, scale))


def worst_status(gaps, scales, errors, *, tol=None) -> tuple[str, int]:
    """Decide ``gap <= 0`` for each gap (floor at least its ``errors`` entry, ``None``: setfun's default) and
    return ``(status, index)``: ``fails`` at the largest failing gap if any fails, else ``undecided`` at the
    largest undecided one, else ``holds`` at the largest gap."""
    gaps = np.asarray(gaps, float)
    errs = [None] * len(gaps) if errors is None else list(np.broadcast_to(np.asarray(errors, float), gaps.shape))
    sc = np.broadcast_to(np.asarray(scales, float), gaps.shape)
    st = [at_most(float(g), 0.0, float(s), e, tol=tol) for g, s, e in zip(gaps, sc, errs)]
    for word in ("fails", "undecided"):
        idx = [i for i, w in enumerate(st) if w == word]
        if idx:
            return word, max(idx, key=lambda i: gaps[i])
    return "holds", int(np.argmax(gaps))


def ratio_error(rounding: TreeRounding | None, t: int, a, g, shift: float, ratio: float, rel: float,
                offset: float = 0.0, offset_rel: float = 0.0):
    r"""Per value, a proven bound on the rounding of :math:`(r\hat a - d) - \hat g` for shifted tree values
    a, g with t decisions (``shift`` = the added :math:`cW_t`): both values' errors (:func:`value_error`),
    the product by the computed r (relative error ``rel``), the computed d = ``offset`` (relative error
    ``offset_rel``) and its subtraction, and the comparison's subtraction; ``None`` where the rounding is
    not derived."""
    ea, eg = value_error(rounding, a, shift=shift, t=t), value_error(rounding, g, shift=shift, t=t)
    if ea is None:
        return None
    ra = ratio * np.asarray(a, float)
    lower = ra - offset
    e_lower = (scaled_error(ea, a, ratio, rel) + float(offset_rel) * abs(float(offset))
               + (UNIT_ROUNDOFF * np.abs(lower) if offset else 0.0))
    return difference_error(e_lower, eg, lower, g)


def sign_status(rounding: TreeRounding | None, t: int, vmin: float, shift: float, scale, *, tol=None) -> str:
    """``vmin >= 0`` (``-vmin <= 0``) for a shifted tree value with t decisions, never finer than its proven
    rounding (:func:`value_error`)."""
    e = value_error(rounding, vmin, shift=shift, t=t)
    return at_most(-float(vmin), 0.0, scale, None if e is None else float(e) * (1.0 + 1e-6), tol=tol)
