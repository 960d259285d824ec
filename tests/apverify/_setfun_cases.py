"""Set-function instances shared by the tests of apverify.setfun and apverify.maximize."""

from fractions import Fraction

import numpy as np
from hypothesis import strategies as st

from apverify.setfun import SetFunction, set_to_mask


def coverage(covers, weights, exact=False):
    """Weighted coverage f(X) = sum of weights of items covered by the sets of X (monotone submodular)."""
    n = len(covers)
    cov = np.zeros(1 << n, dtype=np.int64)
    for i, items in enumerate(covers):
        cov[1 << i: 2 << i] = cov[: 1 << i] | set_to_mask(items)
    vals = [sum(w for j, w in enumerate(weights) if (c >> j) & 1) for c in cov.tolist()]
    return SetFunction(np.array(vals, dtype=object if exact else float))


def facility_location(W):
    """f(X) = sum_j max_{i in X} W[i, j] (0 for the empty set): monotone submodular for W >= 0."""
    W = np.asarray(W, dtype=float)
    n = W.shape[0]
    best = np.zeros((1 << n, W.shape[1]))
    for i in range(n):
        best[1 << i: 2 << i] = np.maximum(best[: 1 << i], W[i])
    return SetFunction(best.sum(axis=1))


def from_fn(fn, n, exact=True):
    return SetFunction.from_callable(lambda X: Fraction(fn(X)) if exact else fn(X), n, exact=exact)


covers_st = st.integers(2, 6).flatmap(lambda n: st.tuples(
    st.lists(st.lists(st.integers(0, 7), max_size=4), min_size=n, max_size=n),
    st.lists(st.integers(0, 5), min_size=8, max_size=8)))
