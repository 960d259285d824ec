"""apverify/conventions.py: the terminal resolver, budget sizes, horizon counting and the tie rule,
and the tie rule as every maximizer applies it (symmetric rings at the uniform belief)."""

from __future__ import annotations

import json
from fractions import Fraction as F

import numpy as np
import pytest

from apverify.cli import main
from apverify.conventions import (TIE_RTOL, as_horizons, check_horizon, feasible_sizes, first_max,
                                  resolve_terminal, tie_tolerance)
from apverify.maximize import exhaustive_argmax, greedy_argmax, lazy_greedy_argmax
from apverify.problems import ring_tracking
from apverify.setfun import SetFunction
from solvers._tree_core import GreedyMaximizer, ModelView, exhaustive_max
from solvers.tree import q_table


def test_terminal_resolver():
    assert resolve_terminal(None, True) == "rho" and resolve_terminal(None, False) == "zero"
    assert resolve_terminal("zero", True) == "zero" and resolve_terminal("rho", True) == "rho"
    with pytest.raises(ValueError, match="terminal"):
        resolve_terminal("one", True)
    # V_0 = rho without a belief reward is refused in the one resolver, so by every solver (issue 26)
    from apverify.errors import INPUT_ERRORS
    with pytest.raises(INPUT_ERRORS, match="needs a belief reward"):
        resolve_terminal("rho", False)


def test_budget_sizes_and_horizons():
    assert list(feasible_sizes(2, "at_most")) == [0, 1, 2] and list(feasible_sizes(2, "exactly")) == [2]
    with pytest.raises(ValueError, match="budget_mode"):
        feasible_sizes(2, "some")
    assert check_horizon(np.int64(3)) == 3 and as_horizons([3, 1, 3]) == [1, 3] and as_horizons(2) == [2]
    for bad in (-1, True, 1.5):
        with pytest.raises(ValueError, match="horizon"):
            check_horizon(bad)


def test_first_max_ties_nan_and_exact():
    top = 10.0
    q = np.array([top - 0.5 * TIE_RTOL * top, top, np.nan])
    assert int(first_max(q)) == 0                          # within the tolerance: the lower index
    assert int(first_max(np.array([top - 2 * TIE_RTOL * top, top]))) == 1   # beyond it: the max
    assert int(first_max(np.array([np.nan, -np.inf, -5.0]))) == 2           # NaN never wins
    assert int(first_max(np.array([F(1, 3) - F(1, 10**30), F(1, 3)], dtype=object))) == 1   # exact
    assert first_max(np.array([[1.0, 1.0 + 1e-15], [0.0, 2.0]]), axis=1).tolist() == [0, 1]
    # a NaN in one row is −inf there and changes no other row, along either axis
    Q = np.array([[np.nan, 3.0, 1.0], [2.0, 5.0, np.nan], [4.0, 4.0, -np.inf]])
    assert first_max(Q, axis=1).tolist() == [1, 1, 0]
    assert first_max(Q, axis=0).tolist() == [2, 1, 0]
    assert tie_tolerance(np.array([-np.inf]))[0] == TIE_RTOL
    # gains compared on the scale of the values: 1e-8 apart is a tie at scale 100, not at scale 1
    g = np.array([0.3, 0.3 + 1e-8])
    assert int(first_max(g, scale=100.0)) == 0 and int(first_max(g)) == 1


@pytest.mark.parametrize("cells,k", [(4, 1), (5, 2), (6, 2)])
def test_symmetric_ring_at_uniform_belief_every_maximizer_names_the_lowest_index(cells, k):
    m = ring_tracking(cells=cells, k=k)
    b = np.full(cells, 1 / cells)
    q = q_table(m, b, 2)
    row = q.values[0]
    f = SetFunction(row)
    want = tuple(range(k))
    assert greedy_argmax(f, k).selected == want
    assert lazy_greedy_argmax(f, k).selected == want
    singles = [1 << i for i in range(cells)]
    assert exhaustive_argmax(f, 1, mode="exactly").selected == (0,)
    best, _ = q.best_feasible(0)
    if k == 1:
        assert best == (0,)
    view = ModelView(m)
    g = GreedyMaximizer(view)
    _, col = g(row[g.masks][None, :])
    assert g.actions[int(col[0])] == want
    _, arg = exhaustive_max(row[singles][None, :])
    assert int(arg[0]) == 0


def test_the_ring_needs_the_tolerance():
    """Negative control: the symmetric cameras' Q values differ by rounding noise, so a strict
    argmax would not name cam0 on this instance (the test above could fail)."""
    m = ring_tracking(cells=4, k=1)
    row = q_table(m, np.full(4, 0.25), 3).values[0]
    singles = row[[1, 2, 4, 8]]
    assert np.ptp(singles) > 0 and int(np.argmax(singles)) != 0
    assert int(first_max(singles, rtol=0.0)) != 0 and int(first_max(singles)) == 0


def test_qtable_command_names_cam0(capsys):
    assert main(["qtable", "ring:cells=4,k=1", "--horizon", "3", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["best_feasible"]["subset"] == ["cam0"]


# -- the budget rule, stated once (issue 23) ------------------------------------------------------------

from math import comb  # noqa: E402

from hypothesis import given, strategies as st  # noqa: E402

from apverify.conventions import (EXACT_TIES, TIE_RULE, admissible_elements, feasible_set_count,  # noqa: E402
                                  greedy_rank, within_budget)


@given(st.integers(0, 8), st.integers(0, 9), st.sampled_from(["at_most", "exactly"]))
def test_feasible_set_count_counts_the_sets(n, k, mode):
    brute = sum(1 for m in range(1 << n) if bin(m).count("1") in feasible_sizes(k, mode))
    assert feasible_set_count(n, k, mode) == brute


@given(st.integers(1, 5), st.integers(0, 3), st.integers(0, 4), st.data())
def test_admissible_elements_is_the_partition_matroid(N, M, K, data):
    """To an independent set, an element may be added iff the set with it holds <= K sensors and
    <= 1 movement (brute force over the set with it)."""
    rows = data.draw(st.lists(st.lists(st.booleans(), min_size=N + M, max_size=N + M), min_size=1, max_size=4))
    chosen = np.array(rows, bool).reshape(len(rows), N + M)
    chosen = chosen[(chosen[:, :N].sum(axis=1) <= K) & (chosen[:, N:].sum(axis=1) <= 1)]
    if not len(chosen):
        return
    ok = admissible_elements(chosen, N, K)
    for r, row in enumerate(chosen):
        for e in range(N + M):
            bigger = row.copy()
            bigger[e] = True
            want = not row[e] and bigger[:N].sum() <= K and bigger[N:].sum() <= 1
            assert ok[r, e] == want
    assert list(within_budget([0, K, K + 1], [0, 1, 2], K)) == [True, True, False]
    assert greedy_rank(K, False) == K and greedy_rank(K, True) == K + 1


def test_tie_rules():
    q = np.array([1.0, 1.0 + 1e-12, 0.5])
    assert int(TIE_RULE.first(q)) == 0            # within the tolerance: the lowest index
    assert int(EXACT_TIES.first(q)) == 1          # exact: the true maximum
    assert int(EXACT_TIES.first(np.array([2.0, 3.0, 3.0]))) == 1 == int(np.argmax([2.0, 3.0, 3.0]))
