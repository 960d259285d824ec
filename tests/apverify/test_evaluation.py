"""Exact values on the belief tree (apverify/evaluation.py)."""

import numpy as np

from apverify import evaluation


def test_back_up_levels_inducts_from_the_terminal_level_of_each_horizon():
    """A chain of levels with n_d = d + 1 beliefs: V_0 = terminal at level t, then `backup` t times."""
    levels = [{"B": np.zeros((d + 1, 2)), "d": d} for d in range(4)]
    seen = []

    def backup(lev, V):
        seen.append((lev["d"], len(V)))
        return np.full(len(lev["B"]), 10 * V.sum() + lev["d"])

    out = evaluation._back_up_levels(levels, [0, 2], lambda B: np.ones(len(B)), backup)
    assert sorted(out) == [0, 2]
    np.testing.assert_array_equal(out[0], [1.0])                       # V_0 at the root: the terminal value
    np.testing.assert_array_equal(out[2], [10 * (2 * (10 * 3 + 1)) + 0])  # level 2 -> 1 -> 0
    assert seen == [(1, 3), (0, 2)]
