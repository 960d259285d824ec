"""Tests for apverify.maximize: greedy, lazy greedy, the partition matroid, exhaustive search, Minoux's bound."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

from apverify.maximize import (
    exhaustive_argmax, greedy_argmax, greedy_argmax_partition_matroid, lazy_greedy_argmax, online_upper_bound,
    partition_matroid,
)
from apverify.setfun import SetFunction, check_submodular
from tests.apverify._setfun_cases import coverage, covers_st, facility_location, from_fn

BETA = 1 - math.exp(-1)


# --------------------------------------------------------------------------- instance builders

def concave_of_modular(w):
    """f(X) = sqrt(sum_{i in X} w_i): monotone submodular, values with rounding."""
    n = len(w)
    s = np.zeros(1 << n)
    for i in range(n):
        s[1 << i: 2 << i] = s[: 1 << i] + w[i]
    return SetFunction(np.sqrt(s))


def with_rounding_noise(f, seed):
    """Relative noise 1e-13, far below the default tolerance 1e-10: exact ties become near-ties."""
    noise = np.random.default_rng(seed).uniform(-1e-13, 1e-13, f.table.size) * f.scale()
    return SetFunction(f.table + noise)


monotone_submodular_st = st.one_of(
    covers_st.map(lambda cw: coverage(*cw)),
    st.tuples(covers_st, st.integers(0, 2 ** 32)).map(lambda a: with_rounding_noise(coverage(*a[0]), a[1])),
    st.integers(2, 6).flatmap(lambda n: st.lists(st.lists(st.integers(0, 9), min_size=3, max_size=3),
                                                 min_size=n, max_size=n)).map(facility_location),
    st.lists(st.integers(0, 9), min_size=2, max_size=7).map(concave_of_modular),
)


# --------------------------------------------------------------------------- greedy and lazy greedy

def test_greedy_breaks_ties_toward_lowest_index_and_counts_evaluations():
    f = from_fn(lambda X: len(X), 5)
    for run in (greedy_argmax, lazy_greedy_argmax):
        r = run(f, 3)
        assert r.selected == (0, 1, 2) and r.order == (0, 1, 2) and r.gains == (1, 1, 1)
    assert greedy_argmax(f, 3).evaluations == 1 + 5 + 4 + 3
    assert lazy_greedy_argmax(f, 3).evaluations == 1 + 5 + 1 + 1


@settings(max_examples=80)
@given(monotone_submodular_st, st.integers(1, 4))
def test_greedy_meets_nemhauser_and_online_bound_dominates_opt(f, K):
    K = min(K, f.n)
    g = greedy_argmax(f, K)
    opt = exhaustive_argmax(f, K).value
    assert g.value >= BETA * opt - 1e-9
    assert g.value >= (1 - (1 - 1 / K) ** K) * opt - 1e-9
    assert g.value == f(g.selected) and len(g.selected) == K
    assert sum(g.gains) == pytest.approx(g.value - f(()))
    b = online_upper_bound(f, g)
    assert b.bound >= opt - 1e-9 and b.bound >= g.value - 1e-9
    if opt > 0:
        assert b.certified_ratio <= g.value / opt + 1e-9
    assert b.evaluations == f.n - K  # only the final set's gains are new


@settings(max_examples=150)
@given(monotone_submodular_st, st.integers(1, 5))
def test_lazy_greedy_equals_greedy_on_submodular(f, K):
    """Includes near-ties from rounding noise, where plain Minoux can pick another element."""
    K = min(K, f.n)
    assert check_submodular(f).verdict == "holds"
    g, lz = greedy_argmax(f, K), lazy_greedy_argmax(f, K)
    assert (lz.selected, lz.order, lz.gains, lz.value) == (g.selected, g.order, g.gains, g.value)
    assert lz.evaluations <= g.evaluations
    assert online_upper_bound(f, lz).bound == pytest.approx(online_upper_bound(f, g).bound)


def test_lazy_greedy_differs_on_non_submodular_function():
    # f({0,2}) jumps: Δ(2|{0}) = 100 > Δ(2|∅) = 4, so the stale bound of 2 hides it from lazy greedy
    f = SetFunction.from_dict({(): 0, (0,): 10, (1,): 5, (2,): 4, (0, 1): 14.5, (0, 2): 110,
                               (1, 2): 9, (0, 1, 2): 120}, 3)
    assert check_submodular(f).verdict == "violated"
    assert greedy_argmax(f, 2).selected == (0, 2)
    assert lazy_greedy_argmax(f, 2).selected == (0, 1)


def test_online_bound_needs_submodularity():
    f = from_fn(lambda X: len(X) ** 2, 4)
    b = online_upper_bound(f, greedy_argmax(f, 3))
    # chain ∅, {0}, {0,1}, {0,1,2}: 0 + 3*1, 1 + 3*3, 4 + 2*5, 9 + 7; the minimum 3 is below OPT = 9
    assert b.per_step == (3, 10, 14, 16) and (b.bound, b.step) == (3, 0)
    assert b.bound < exhaustive_argmax(f, 3).value


def test_exhaustive_modes():
    f = from_fn(lambda X: len(X) * (4 - len(X)), 4)  # peaks at |X| = 2
    assert exhaustive_argmax(f, 3).value == 4 and len(exhaustive_argmax(f, 3).selected) == 2
    r = exhaustive_argmax(f, 3, mode="exactly")
    assert r.value == 3 and r.selected == (0, 1, 2) and r.n_candidates == 4
    with pytest.raises(ValueError, match="mode"):
        exhaustive_argmax(f, 2, mode="some")


@settings(max_examples=60)
@given(monotone_submodular_st, st.integers(1, 3), st.booleans())
def test_partition_matroid_greedy_half_of_opt(f, K, lazy):
    """Section 6.4: sensors 0..n-3 (capacity K) plus movements n-2, n-1 (capacity 1)."""
    n = f.n
    assume(n >= 3)
    blocks, caps = [0] * (n - 2) + [1, 1], [min(K, n - 2), 1]
    r = greedy_argmax_partition_matroid(f, blocks, caps, lazy=lazy)
    chosen = np.array(blocks)[list(r.selected)]
    assert (chosen == 0).sum() == caps[0] and (chosen == 1).sum() == 1
    opt = exhaustive_argmax(f, n, feasible=partition_matroid(blocks, caps)).value
    assert r.value >= 0.5 * opt - 1e-9
    # Minoux's bound uses the gains of all elements, also those the matroid excluded from the run
    assert online_upper_bound(f, r).bound >= opt - 1e-9
    assert r.selected == greedy_argmax_partition_matroid(f, blocks, caps, lazy=not lazy).selected


def test_partition_matroid_tight_half_example_and_bound():
    # blocks {0, 1} and {2}, capacity 1 each; 0 and 2 cover x, 1 covers y: greedy takes 0 (lowest
    # index among tied gains), then only 2 is feasible and adds nothing: 1 = OPT / 2 with OPT = {1, 2}
    f = coverage([[0], [1], [0]], [1, 1], exact=True)
    blocks, caps = [0, 0, 1], [1, 1]
    r = greedy_argmax_partition_matroid(f, blocks, caps)
    opt = exhaustive_argmax(f, 3, feasible=partition_matroid(blocks, caps))
    assert (r.selected, r.value, opt.selected, opt.value) == ((0, 2), 1, (1, 2), 2)
    b = online_upper_bound(f, r)
    assert b.per_step == (2, 2, 2) and b.bound == opt.value  # element 1's gain counts after step 1



# -- the protocol's base and the one name lookup -------------------------------------------------------

def test_the_protocol_base_is_abstract_and_every_registered_maximizer_implements_it():
    from apverify import maximize
    from solvers import backup

    class NoMaximize(maximize.SetMaximizer):          # negative control: a method missing
        def set_evaluations(self, n, k, mode="at_most", movements=0):
            return 1

    with pytest.raises(TypeError, match="abstract"):
        NoMaximize()
    with pytest.raises(TypeError, match="abstract"):
        maximize.SetMaximizer()
    for registry in (maximize.MAXIMIZERS, backup.MAXIMIZERS):
        for name, cls in registry.items():
            mx = cls()
            assert isinstance(mx, maximize.SetMaximizer) and mx.name == name


@pytest.mark.parametrize("lookup,method", [("set", "set_evaluations"), ("pbvi", "select")])
def test_one_name_lookup_serves_both_registries(lookup, method):
    from apverify import maximize
    from solvers import backup

    find = maximize.as_set_maximizer if lookup == "set" else backup.as_maximizer
    registry = maximize.MAXIMIZERS if lookup == "set" else backup.MAXIMIZERS
    for name, cls in registry.items():
        assert type(find(name)) is cls
    obj = find("greedy")
    assert find(obj) is obj                                   # an object with the method is itself
    with pytest.raises(ValueError, match=r"^maximizer: expected one of exhaustive, greedy, lazy, found 'gredy'$"):
        find("gredy")
    with pytest.raises(ValueError, match=r"^maximizer: expected a name \(exhaustive, greedy, lazy\) or "):
        find(object())
