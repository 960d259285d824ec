"""The rounding floor derived from the computation (proofs_checks/_rounding.py; issue 26, deliverable 1)."""

import numpy as np
import pytest

from apverify import setfun
from apverify.problems import from_spec
from proofs_checks._common import lattice_check, q_cases, policy_set
from proofs_checks._rounding import tree_rounding
from solvers.tree import values as tree_values
from tests import naive_tree


def test_the_operation_count_is_the_documented_formula_and_grows_with_the_computation():
    small, big = from_spec("ring:cells=3,k=1"), from_spec("ring:cells=5,k=2")
    # n_t = t (2|S| + N + Z + 3) + |S| + 2 with Z = 2^N joint readings of the full set of binary cameras
    assert tree_rounding(small, 1).n_chain == 1 * (2 * 3 + 3 + 8 + 3) + 3 + 2
    assert tree_rounding(big, 2).n_chain == 2 * (2 * 5 + 5 + 32 + 3) + 5 + 2
    for m in (small, big):
        errs = [tree_rounding(m, t).error for t in (1, 2, 3, 4)]
        assert all(a < b for a, b in zip(errs, errs[1:]))
    assert tree_rounding(big, 2).error > tree_rounding(small, 2).error
    # and the floor a lattice check applies grows with it (same table, longer computation)
    table = np.arange(8, dtype=float)
    floors = [lattice_check(table, "submodular", rounding=tree_rounding(big, t)).figures["rounding_floor"]
              for t in (1, 2, 3)]
    assert floors[0] < floors[1] < floors[2]
    assert floors[0] > setfun.rounding_floor(7.0, tree_rounding(big, 1).n_chain, 4) * 0.999


def _bumped(delta):
    """A modular table over 3 sensors (values about 3) plus a supermodular bump delta on {0, 1}."""
    m = np.arange(8)
    t = 1.0 + 0.5 * (m & 1 > 0) + 0.7 * (m & 2 > 0) + 0.3 * (m & 4 > 0)
    t[3] += delta
    t[7] += delta
    return t


def test_a_violation_just_above_the_derived_floor_is_reported_and_one_below_it_is_not():
    r = tree_rounding(from_spec("ring:cells=4,k=2"), 2)
    floor = lattice_check(_bumped(0.0), "submodular", rounding=r).figures["rounding_floor"]
    tol = floor / (3.5 * 1e4)          # a tolerance whose band lies far below the floor
    above = lattice_check(_bumped(2 * floor), "submodular", tol=tol, rounding=r)
    below = lattice_check(_bumped(0.5 * floor), "submodular", tol=tol, rounding=r)
    assert above.verdict == "violated" and above.figures["max_violation"] == pytest.approx(2 * floor, rel=1e-3)
    assert below.verdict == "holds"
    # a longer computation has a larger floor: the same bump is then within its rounding
    longer = tree_rounding(from_spec("ring:cells=4,k=2"), 12)
    assert lattice_check(_bumped(2 * floor), "submodular", tol=tol, rounding=longer).verdict == "holds"


@pytest.mark.parametrize("spec", ["ring:cells=3,k=1", "random:states=3,sensors=3,k=2,seed=1"])
def test_two_float_computations_differ_by_at_most_twice_the_bound(spec):
    """Soundness, differentially: the tree and the naive tree compute V*_t in different orders; each is within
    E_t of the exact value, so they differ by at most 2 E_t."""
    m = from_spec(spec)
    rng = np.random.default_rng(3)
    B = np.vstack([m.initial_belief, rng.dirichlet(np.ones(m.n_states), size=4)])
    for t in (1, 2, 3):
        a = np.asarray(tree_values(m, B, t, "optimal"), float)
        b = np.asarray(naive_tree.optimal_values(m, [t], beliefs=B)[t], float)
        assert np.max(np.abs(a - b)) <= 2 * tree_rounding(m, t).error


def test_cases_carry_their_rounding():
    m = from_spec("ring:cells=3,k=1")
    cases = q_cases(m, m.initial_belief[None], 2, policy_set(m, 2, 0, families=("optimal",)))
    assert [c.rounding.n_chain for c in cases] == [tree_rounding(m, 1).n_chain, tree_rounding(m, 2).n_chain]
