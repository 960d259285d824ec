r"""Every bound of Satsangi, Whiteson, Oliehoek & Spaan as a function of its parameters.

Each function names the theorem, lemma or equation of the paper it evaluates and writes it as math.
Numbers follow the paper's own references (Theorems 1-7; the corollary and the appendix lemmas share a
counter: Corollary 1, Lemma 2 ``eoptimal2``, ..., Lemma 8 ``etasubmod``, Lemma 9 ``oneappG``); the
LaTeX label is given alongside.
Where the paper's statement or proof has a gap, the docstring says what the code computes instead and
why; the checks in ``proofs_checks`` measure instances against these numbers. Logarithms are natural.

Findings recorded here (see the docstrings for details):

- Theorem 6's shift :math:`\rho(b) = -H_b(s) + \log(1/|S|)` makes :math:`\rho` **non-positive**
  (:math:`\le -\log|S|`), not non-negative; the shift that makes :math:`-H` non-negative is
  :math:`+\log|S|` (:func:`entropy_shift`, :func:`nonnegativity_shift`).
- Theorem 7 states only that the error "is bounded"; :func:`theorem7_bound` evaluates the recursion its
  proof implies when written out along the lines of the proof of Theorem 4.
- Lemma 9's proof, carried out with the paper's own definition of ε-submodularity, gives the
  additive term :math:`\chi_K \varepsilon`, four times smaller than the stated :math:`4\chi_K\varepsilon`
  (:func:`eps_greedy_bound_derived`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "nemhauser_ratio", "greedy_bellman_ratio", "conjectured_greedy_bellman_ratio", "chi",
    "eps_greedy_bound", "eps_greedy_bound_derived", "eps_prime", "tangent_error",
    "AffineBound", "theorem7_bound", "entropy_shift", "nonnegativity_shift",
    "partition_matroid_ratio", "curvature_ratio",
]

_BETA = 1.0 - math.exp(-1.0)


def nemhauser_ratio(K: int | None = None) -> float:
    r"""Greedy approximation ratio of Nemhauser, Wolsey & Fisher (1978), Theorem 3 (eq. greedyGuarantee).

    For non-negative, monotone, submodular :math:`Q^\pi_t(b, \cdot)`,

    .. math:: Q^\pi_t(b, \mathfrak a^G) \ \ge\ (1 - e^{-1})\, Q^\pi_t(b, \mathfrak a^*).

    Parameters
    ----------
    K : int, optional
        With a budget ``K`` the sharper finite form :math:`1 - (1 - 1/K)^K \ge 1 - e^{-1}` is returned.
    """
    if K is None:
        return _BETA
    if K < 1:
        raise ValueError(f"K: expected an integer >= 1, found {K}")
    return 1.0 - (1.0 - 1.0 / K) ** K


def greedy_bellman_ratio(t: int) -> float:
    r"""Theorem 4 (eq. bound) and Theorem 6: greedy Bellman value against the optimum,

    .. math:: V^G_t(b) \ \ge\ (1 - e^{-1})^{2t}\, V^*_t(b),

    for non-negative, monotone, submodular :math:`Q^\pi_t` for all :math:`\pi`. The exponent :math:`2t`
    comes from applying Lemma 2 (``eoptimal2``) and Corollary 1 (``Lemma1``) once each per backup.
    """
    if t < 0:
        raise ValueError(f"t: expected an integer >= 0, found {t}")
    return _BETA ** (2 * t)


def conjectured_greedy_bellman_ratio(t: int) -> float:
    r"""The tighter ratio :math:`(1 - e^{-1})^{t}` (one factor per backup), **not** proved in the paper.

    For comparison with :func:`greedy_bellman_ratio`: measured ratios between
    :math:`(1-e^{-1})^{2t}` and :math:`(1-e^{-1})^{t}` are consistent with Theorem 4 but would refute
    this conjecture.
    """
    if t < 0:
        raise ValueError(f"t: expected an integer >= 0, found {t}")
    return _BETA ** t


def chi(K: int) -> float:
    r"""The constant of Lemma 9 (``oneappG``),

    .. math:: \chi_K = \sum_{p=0}^{K-1} \left(1 - \tfrac1K\right)^p = K\left[1 - (1 - \tfrac1K)^K\right],

    with :math:`0^0 = 1`, so :math:`\chi_1 = 1`, :math:`\chi_2 = 1.5`; :math:`\chi_K < K` and
    :math:`\chi_K / K \to 1 - e^{-1}`.
    """
    if K < 1:
        raise ValueError(f"K: expected an integer >= 1, found {K}")
    return float(sum((1.0 - 1.0 / K) ** p for p in range(K)))


def eps_greedy_bound(opt: float, eps: float, K: int) -> float:
    r"""Lemma 9 as stated: for non-negative, monotone, ε-submodular :math:`\tilde Q^\pi_t(b,\cdot)`,

    .. math:: \tilde Q^\pi_t(b, \mathfrak a^G) \ \ge\ (1 - e^{-1})\, \tilde Q^\pi_t(b, \mathfrak a^*)
              - 4 \chi_K \varepsilon.

    Parameters
    ----------
    opt : float
        :math:`\tilde Q^\pi_t(b, \mathfrak a^*)`, the optimum over sets of size ``K``.
    eps : float
        The ε of ε-submodularity (e.g. :func:`eps_prime`).
    K : int
        The budget.

    Notes
    -----
    The proof's step "using Lemma (ε-submodularity)" bounds each of the ``K`` telescoping terms by
    :math:`\Delta(a^*_j | \mathfrak a^l) + \varepsilon`, which gives :math:`+K\varepsilon`, not the
    :math:`+4K\varepsilon` written; the 4 seems to carry over the factor of
    :math:`\varepsilon' = 4(\gamma+1)\eta`. The stated bound is therefore valid but loose by a factor 4
    in the additive term; :func:`eps_greedy_bound_derived` gives what the steps prove.
    """
    return _BETA * opt - 4.0 * chi(K) * eps


def eps_greedy_bound_derived(opt: float, eps: float, K: int) -> float:
    r"""What the proof of Lemma 9 derives with the paper's definition of ε-submodularity.

    With :math:`\delta_l = \mathrm{opt} - \tilde Q(\mathfrak a^l)` the proof's steps give
    :math:`\delta_{l+1} \le (1 - \tfrac1K)\,\delta_l + \varepsilon`, hence

    .. math:: \tilde Q(\mathfrak a^G) \ \ge\ \left[1 - (1 - \tfrac1K)^K\right]\mathrm{opt}
              + (1 - \tfrac1K)^K\, \tilde Q(\emptyset) - \chi_K\, \varepsilon
              \ \ge\ \left[1 - (1 - \tfrac1K)^K\right]\mathrm{opt} - \chi_K\, \varepsilon
              \ \ge\ (1 - e^{-1})\,\mathrm{opt} - \chi_K\, \varepsilon,

    using monotonicity, :math:`\tilde Q(\emptyset) \ge 0` and :math:`\mathrm{opt} \ge 0`.
    Returns the middle expression, :math:`[1-(1-1/K)^K]\,\mathrm{opt} - \chi_K\varepsilon`.
    """
    return nemhauser_ratio(K) * opt - chi(K) * eps


def eps_prime(gamma: float, eta: float) -> float:
    r"""Lemma 8 (``etasubmod``, ε-submodularity of tangent approximations): if
    :math:`\|V^\pi_{t-1} - \tilde V^\pi_{t-1}\|_\infty \le \eta` and :math:`Q^\pi_t` is submodular,
    :math:`\tilde Q^\pi_t(b,\cdot)` is ε'-submodular with

    .. math:: \varepsilon' = 4(\gamma + 1)\eta,

    each of the four values in the diminishing-returns inequality being off by at most
    :math:`(\gamma+1)\eta`. (The proof also uses :math:`\rho - \tilde\rho \le \eta` and bounds only one
    side of :math:`|Q - \tilde Q|`; the worst case it then considers needs both sides, which hold since
    the norm bound is two-sided.)
    """
    return 4.0 * (gamma + 1.0) * eta


def tangent_error(C: float, delta: float, alpha: float, gamma: float) -> float:
    r"""Eq. (nipseq), from Araya-López et al. (2010): tangent (PWLC) approximation of an α-Hölder ρ,

    .. math:: \|V^*_t - \tilde V^*_t\|_\infty \le \eta = \frac{C\,\delta^\alpha}{1 - \gamma},

    with :math:`\delta` the density of the tangent points; the appendix lemma of Section 6.3 states the
    same bound for :math:`\|V^G_t - \tilde V^G_t\|_\infty`. Requires :math:`0 \le \gamma < 1`.
    """
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma: expected 0 <= gamma < 1, found {gamma}")
    return C * delta ** alpha / (1.0 - gamma)


@dataclass(frozen=True)
class AffineBound:
    r"""A bound :math:`\tilde V^G_t \ge \text{ratio}\cdot\tilde V^*_t - \text{offset}`; call it on
    :math:`\tilde V^*_t` to get the lower bound."""

    ratio: float
    offset: float

    def __call__(self, v_opt):
        return self.ratio * np.asarray(v_opt, dtype=float) - self.offset


def theorem7_bound(t: int, eps: float, K: int, gamma: float = 1.0) -> AffineBound:
    r"""Theorem 7 (approximated belief entropy) made explicit.

    The paper states only that :math:`\tilde V^G_t - \tilde V^*_t` "is bounded" and its proof ends with
    "it is easy to see". Writing the proof out along the lines of Theorem 4, with Lemma 9 in place of
    Theorem 3, gives :math:`\tilde V^G_t(b) \ge c_t\, \tilde V^*_t(b) - d_t` with

    .. math::
        c_t = (1 - e^{-1})^{2t}, \qquad
        d_t = (1 - e^{-1})\,\gamma\, d_{t-1} + 4\chi_K\varepsilon\left[1 + (1 - e^{-1})\, c_{t-1}\right],
        \qquad c_0 = 1,\ d_0 = 0.

    One backup: (a) as in Lemma 2 (``eoptimal2``), :math:`\tilde Q^G_t(b,\mathfrak a) \ge c_{t-1}\tilde Q^*_t(b,\mathfrak a)
    - \gamma d_{t-1}` for every :math:`\mathfrak a` (needs :math:`\tilde\rho \ge 0`, :math:`c \le 1`);
    (b) Lemma 9 on :math:`\tilde Q^G_t` and :math:`\tilde Q^G_t(\mathfrak a^*_G) \ge \tilde Q^G_t(\mathfrak a^G_*)`;
    (c) Lemma 9 on :math:`\tilde Q^*_t`, i.e. :math:`\tilde Q^*_t(\mathfrak a^G_*) \ge (1-e^{-1})\tilde V^*_t
    - 4\chi_K\varepsilon`. This is what this function computes; it is not printed in the paper.

    Parameters
    ----------
    t : int
        Horizon (number of backups).
    eps : float
        ε of ε-submodularity of :math:`\tilde Q^G_t` and :math:`\tilde Q^*_t` for all steps, e.g.
        ``eps_prime(gamma, eta)``.
    K : int
        Budget (enters through :func:`chi`).
    gamma : float
        Discount; the paper's Section 6.3 displays omit it (``gamma=1``).

    Notes
    -----
    Hypotheses the proof uses without establishing them: (c) needs :math:`\tilde Q^*_t` ε-submodular,
    which follows from Lemma 8 (``etasubmod``) with :math:`\pi = *` and eq. (nipseq), but the proof only argues it for
    :math:`\tilde Q^G_t`; (a) and Lemma 9 need :math:`\tilde\rho \ge 0`, yet tangents to :math:`-H`
    lie below it, so :math:`\tilde\rho \le -H \le 0` unless shifted by :math:`+\log|S|` (see
    :func:`nonnegativity_shift`). With the additive term of :func:`eps_greedy_bound_derived` every
    :math:`4\chi_K` becomes :math:`\chi_K`.
    """
    if t < 0:
        raise ValueError(f"t: expected an integer >= 0, found {t}")
    c, d, x = 1.0, 0.0, chi(K)
    for _ in range(t):
        d = _BETA * gamma * d + 4.0 * x * eps * (1.0 + _BETA * c)
        c = _BETA ** 2 * c
    return AffineBound(c, d)


def entropy_shift(n_states: int) -> float:
    r"""The constant of Theorem 6, :math:`\log(1/|S|) = -\log|S|`, as printed.

    Theorem 6 takes :math:`\rho(b) = -H_b(s) + \log(1/|S|)` and claims non-negativity "as entropy is
    always positive and is maximum when :math:`b` is uniform". Since :math:`0 \le H_b \le \log|S|`,

    .. math:: -2\log|S| \ \le\ -H_b(s) + \log\tfrac{1}{|S|} \ \le\ -\log|S| \ \le\ 0:

    the printed shift makes ρ **non-positive** (strictly negative for :math:`|S| \ge 2`), moving it away
    from zero. The shift that gives non-negativity is the opposite sign, :func:`nonnegativity_shift`.
    """
    if n_states < 1:
        raise ValueError(f"n_states: expected an integer >= 1, found {n_states}")
    return math.log(1.0 / n_states)


def nonnegativity_shift(n_states: int) -> float:
    r"""The shift that makes negative entropy non-negative: :math:`+\log|S|`, since

    .. math:: 0 \ \le\ -H_b(s) + \log|S| \ \le\ \log|S|,

    zero exactly at the uniform belief and :math:`\log|S|` at a point mass. A constant shift leaves
    submodularity and monotonicity of :math:`Q^\pi_t` in :math:`\mathfrak a` unchanged.
    """
    if n_states < 1:
        raise ValueError(f"n_states: expected an integer >= 1, found {n_states}")
    return math.log(n_states)


def partition_matroid_ratio() -> float:
    r"""Greedy under a matroid constraint (Fisher, Nemhauser & Wolsey 1978), cited in Section 6.4 for
    the partition matroid of "``K`` sensors plus one movement": for non-negative monotone submodular
    ``f``, :math:`f(\mathfrak a^G) \ge \tfrac12 \max_{\mathfrak a \in \mathcal I} f(\mathfrak a)`.
    The paper leaves the resulting bound for greedy PBVI open."""
    return 0.5


def curvature_ratio(c: float) -> float:
    r"""Curvature-dependent greedy ratio (Conforti & Cornuéjols 1984), not in the paper:
    :math:`\frac{1}{c}\left(1 - e^{-c}\right)` for total curvature :math:`c \in (0, 1]`, and 1 at
    :math:`c = 0`; it equals Theorem 3's :math:`1 - e^{-1}` at :math:`c = 1`."""
    if not 0.0 <= c <= 1.0:
        raise ValueError(f"c: expected 0 <= c <= 1, found {c}")
    return 1.0 if c == 0 else (1.0 - math.exp(-c)) / c
