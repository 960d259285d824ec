"""apverify.testing.check_maximizer / check_policy, with negative controls (STYLE.md habit 6)."""

from __future__ import annotations

import numpy as np
import pytest

from apverify import maximize
from apverify.maximize import GreedyResult
from apverify.policy import FunctionPolicy, Policy
from apverify.problems import ring_tracking
from apverify.setfun import mask_to_set
from apverify.testing import check_maximizer, check_policy
from apverify.testing_protocols import maximizer_cases, reference_greedy


@pytest.mark.parametrize("mx, modes", [(maximize.Greedy(), ("at_most",)), (maximize.LazyGreedy(), ("at_most",)),
                                       (maximize.Exhaustive(), ("at_most", "exactly"))], ids=repr)
def test_library_maximizers_pass(mx, modes):
    assert check_maximizer(mx, modes=modes)["passed"]


class HighestIndexGreedy(maximize.Greedy):
    """Negative control: Algorithm 1 with ties broken toward the highest index."""

    def maximize(self, f, K, *, mode="at_most", feasible=None):
        t, Y, order = f.table, 0, []
        for _ in range(K):
            cand = [e for e in range(f.n) if not (Y >> e) & 1]
            vals = np.array([t[Y | (1 << e)] for e in cand])
            tied = np.flatnonzero(vals >= vals.max() - 1e-9 * max(1.0, abs(vals.max())))
            e = cand[int(tied[-1])]
            Y |= 1 << e
            order.append(e)
        return GreedyResult(mask_to_set(Y), tuple(order), t[Y], (), 1 + K * f.n)


class OverBudgetGreedy(maximize.Greedy):
    """Negative control: greedy's set plus one more element (K + 1 of them)."""

    def maximize(self, f, K, *, mode="at_most", feasible=None):
        r = maximize.greedy_argmax(f, K + 1)
        return GreedyResult(r.selected, r.order, r.value, r.gains, r.evaluations)


class PlainArgmaxGreedy(maximize.Greedy):
    """Negative control: no tie tolerance (rounding noise decides)."""

    def maximize(self, f, K, *, mode="at_most", feasible=None):
        t, Y = f.table, 0
        for _ in range(K):
            cand = [e for e in range(f.n) if not (Y >> e) & 1]
            Y |= 1 << cand[int(np.argmax([t[Y | (1 << e)] for e in cand]))]
        return GreedyResult(mask_to_set(Y), (), t[Y], (), 1)


def test_wrong_tie_break_is_flagged():
    with pytest.raises(AssertionError, match=r"check_maximizer\[reference\].*duplicated sensors.*ties to the lowest index"):
        check_maximizer(HighestIndexGreedy())


def test_rounding_noise_tie_break_is_flagged():
    with pytest.raises(AssertionError, match=r"check_maximizer\[reference\].*within 1e-13"):
        check_maximizer(PlainArgmaxGreedy())


def test_over_budget_set_is_flagged():
    with pytest.raises(AssertionError, match=r"check_maximizer\[budget\].*holds 2 elements, outside the budget"):
        check_maximizer(OverBudgetGreedy())


def test_reference_is_independent_and_prefers_low_indices():
    """The tie cases hold real ties, and the reference resolves them to the lowest index."""
    name, table = maximizer_cases()[0]
    assert table[1 << 0] == table[1 << 2] and table[1 << 1] == table[1 << 3]     # sensors 0 = 2, 1 = 3
    assert reference_greedy(table, 2) == (0, 1)


def test_library_policies_pass():
    from solvers.baselines import MyopicExhaustive, MyopicGreedy

    m = ring_tracking(4, 2)
    for pol in (MyopicGreedy(m), MyopicExhaustive(m)):
        assert check_policy(pol, m)["passed"]


def test_infeasible_action_is_flagged():
    m = ring_tracking(4, 2)
    pol = FunctionPolicy(lambda b: (0, 1, 2), ("belief",), "three cameras, budget 2")
    with pytest.raises(AssertionError, match=r"check_policy\[action\].*\(0, 1, 2\).*within the budget"):
        check_policy(pol, m)


class Inconsistent(Policy):
    """Negative control: the batched form disagrees with action()."""

    def action(self, belief, t=None, history=()):
        return (0,)

    def batch(self, B, t=None, histories=None):
        return [(1,)] * len(B)


def test_batch_inconsistent_with_action_is_flagged():
    with pytest.raises(AssertionError, match=r"check_policy\[batch\]"):
        check_policy(Inconsistent(), ring_tracking(4, 1))
