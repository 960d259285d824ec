r"""Two states: pruning without LPs. On b = (1 − x, x) a vector is a line in x, the value function
its upper envelope, and a line's margin over the others is in closed form."""

from __future__ import annotations

import numpy as np

__all__: list[str] = []


def _upper_hull(c: np.ndarray, m: np.ndarray) -> list[int]:
    """Indices of the lines y = c + m x on the upper envelope over ℝ, slope ascending."""
    hull: list[int] = []
    for k in np.lexsort((c, m)):                # slope ascending, then intercept ascending
        while hull and m[hull[-1]] == m[k]:
            hull.pop()                           # same slope: the larger intercept comes later
        while len(hull) >= 2:
            i, j = hull[-2], hull[-1]
            # j is useless if the line k overtakes i no later than j does
            if (c[i] - c[k]) * (m[j] - m[i]) <= (c[i] - c[j]) * (m[k] - m[i]):
                hull.pop()
            else:
                break
        hull.append(int(k))
    return hull


def _prune2(V: np.ndarray, epsilon: float, stats) -> dict:
    """Two states, without LPs: {index: witness belief} of the lines of the upper envelope on
    x = b(s_1) ∈ [0, 1] whose margin over the other kept lines exceeds ε.

    Lines off the envelope never rise above it (δ ≤ 0). On the envelope, taken in slope order,
    the kept lines other than k lie below max(f_{k−1}, f_{k+1}) on k's interval, so
    δ_k = max_x f_k − max(f_{k−1}, f_{k+1}) (concave: the maximum is where the two neighbours
    meet, clipped to k's interval within [0, 1]) — exact, in closed form. Lines with δ ≤ ε leave
    in slope order, as a one-at-a-time pass would drop them: a failed line leaves unless a
    neighbour left before it in the same pass (then its δ is recomputed in the next pass; the
    others' neighbours, and so their δ, are unchanged).
    """
    c, m = V[:, 0], V[:, 1] - V[:, 0]
    h = np.asarray(_upper_hull(c, m), dtype=np.intp)
    while True:
        ch, mh = c[h], m[h]
        n = len(h)
        if n == 1:
            return {int(h[0]): np.array([0.5, 0.5])}
        xb = (ch[:-1] - ch[1:]) / (mh[1:] - mh[:-1])        # where line t meets line t+1
        lo = np.maximum(np.r_[-np.inf, xb], 0.0)
        hi = np.minimum(np.r_[xb, np.inf], 1.0)
        x = np.empty(n)
        x[0], x[-1] = lo[0], hi[-1]                          # one neighbour: the far end is best
        if n > 2:
            cl, ml, cr, mr = ch[:-2], mh[:-2], ch[2:], mh[2:]
            x[1:-1] = (cl - cr) / (mr - ml)
        x = np.minimum(np.maximum(x, lo), hi)
        own = ch + mh * x
        left = np.r_[-np.inf, ch[:-1] + mh[:-1] * x[1:]]
        right = np.r_[ch[1:] + mh[1:] * x[:-1], -np.inf]
        delta = np.where(hi >= lo, own - np.maximum(left, right), -np.inf)
        fail = np.flatnonzero(~(delta > epsilon))
        if not fail.size:
            return {int(k): np.array([1.0 - xk, xk]) for k, xk in zip(h, x)}
        drop = np.zeros(n, bool)
        for t in fail:                                       # in slope order
            if not (t > 0 and drop[t - 1]) and not (t < n - 1 and drop[t + 1]):
                drop[t] = True
        h = h[~drop]

