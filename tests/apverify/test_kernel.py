"""apverify.kernel: the counts it derives without listing sets agree with listing them."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from apverify.kernel import n_sets_up_to, readings_sum, sets_up_to


@given(st.lists(st.integers(1, 4), max_size=7), st.integers(0, 7))
def test_readings_sum_is_the_sum_over_listed_sets(counts, k):
    listed = sum(math.prod(counts[i] for i in c) for j in range(min(k, len(counts)) + 1)
                 for c in itertools.combinations(range(len(counts)), j))
    assert readings_sum(counts, k) == listed
    exactly = sum(math.prod(counts[i] for i in c) for c in itertools.combinations(range(len(counts)), k))
    assert readings_sum(counts, k, [k]) == exactly


@pytest.mark.parametrize("n,k", [(5, 2), (6, 6), (4, 0), (7, 3)])
def test_sets_up_to_walks_every_set_once_in_blocks(n, k):
    walked = [s for block in sets_up_to(n, k, block=3) for s in block]
    assert len(walked) == len(set(walked)) == n_sets_up_to(n, k)
    assert all(len(s) <= k and list(s) == sorted(s) for s in walked)


# -- the compiled model: terminal values, the one Bayes update, the one level expansion ---------------

from fractions import Fraction  # noqa: E402

import numpy as np  # noqa: E402

from apverify.beliefs import belief_tree, update  # noqa: E402
from apverify.conventions import ConventionError  # noqa: E402
from apverify.errors import TreeTooLarge  # noqa: E402
from apverify.frameworks import POMDPIR, RhoPOMDP  # noqa: E402
from apverify.io import load_model  # noqa: E402
from apverify.kernel import bayes_update, compile_model  # noqa: E402
from apverify.rewards import PWLCReward  # noqa: E402

TIGER = "tests/data/peer-models/tiger.95.POMDP"


def test_rho_without_a_belief_reward_is_refused_alike_by_every_solver():
    from solvers.exact_vi import ExactVISolver
    from solvers.pbvi import PBVISolver
    from solvers.tree import TreeSolver

    m = load_model(TIGER)
    messages = set()
    for solver in (TreeSolver(2, terminal="rho"), ExactVISolver(2, terminal="rho"),
                   PBVISolver(2, terminal="rho", n_beliefs=5)):
        with pytest.raises(ConventionError) as err:
            solver.solve(m)
        messages.add(str(err.value))
    assert len(messages) == 1 and "\n" not in messages.pop()
    # the control: the same model with a belief reward is accepted, V_0 = ρ
    k = compile_model(RhoPOMDP(m, PWLCReward(np.eye(2))), "rho", views=True)
    assert k.terminal == "rho" and not k.zero_terminal
    np.testing.assert_array_equal(k.terminal_vectors(), np.eye(2))


def test_terminal_vectors_are_one_value_function_for_tree_exact_vi_and_pbvi():
    from solvers import tree
    from solvers.exact_vi import ExactVISolver
    from solvers.pbvi import PBVISolver

    m = load_model(TIGER)
    V0 = np.array([[1.0, -2.0], [0.5, 0.5]])
    B = np.array([[0.5, 0.5], [0.85, 0.15], [0.2, 0.8]])
    t = tree.values(m, B, 2, terminal=V0)
    vi = ExactVISolver(2, terminal=V0).solve(m)
    np.testing.assert_allclose(vi.policies[2].values(B), t, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(vi.policies[0].vectors, V0)
    pb = PBVISolver(2, terminal=V0, beliefs=B).solve(m)
    assert pb.params["terminal"] == "vectors"
    assert np.all(pb.policies[2].values(B) <= t + 1e-12)
    # the negative control: another V_0 moves the value
    assert not np.allclose(tree.values(m, B, 2, terminal=V0 + 1.0), t)


def test_terminal_zero_and_rho_values():
    ring = load_model("ring:cells=3,k=1")
    B = np.array([[0.2, 0.3, 0.5], [1.0, 0.0, 0.0]])
    k = compile_model(ring)
    assert k.terminal == "rho"
    np.testing.assert_array_equal(k.terminal_values(B), ring.belief_reward.value(B))
    z = compile_model(ring, "zero")
    assert z.zero_terminal and not np.any(z.terminal_values(B))
    np.testing.assert_array_equal(z.terminal_vectors(), np.zeros((1, 3)))
    with pytest.raises(ValueError, match="no α-vectors"):
        k.terminal_vectors()                      # −H is not PWLC: values only


def test_views_are_read_by_their_framework_attribute():
    m = load_model("ring:cells=3,k=1")
    ir = POMDPIR(m, np.eye(3))
    k = compile_model(ir, views=True)
    assert k.framework == "ir" and k.belief_reward is None and k.has_belief_reward and k.terminal == "rho"
    np.testing.assert_array_equal(k.rho_vectors, np.eye(3))
    with pytest.raises(Exception, match="view of another model"):
        compile_model(ir)                          # the bounds engine's refusal is kept


def test_bayes_update_float_and_fraction_agree_and_impossible_observations_get_the_prediction():
    F = Fraction
    T = np.array([[F(1, 2), F(1, 2)], [F(0), F(1)]], dtype=object)
    O = np.array([[F(1), F(0)], [F(1, 3), F(2, 3)]], dtype=object)
    B = np.array([[F(1), F(0)], [F(0), F(1)]], dtype=object)
    post, probs = bayes_update(B, T, O)
    fpost, fprobs = bayes_update(B.astype(float), T.astype(float), O.astype(float))
    np.testing.assert_allclose(fpost, post.astype(float), atol=1e-15)
    np.testing.assert_allclose(fprobs, probs.astype(float), atol=1e-15)
    assert probs[1, 0] == F(1, 3) and list(post[1, 0]) == [F(0), F(1)]
    # an impossible observation (z = 1 never happens in state 1): its posterior is the prediction
    post0, probs0 = bayes_update(np.array([[0.0, 1.0]]), np.eye(2), np.array([[1.0, 0.0], [1.0, 0.0]]))
    assert probs0[0, 1] == 0 and list(post0[0, 1]) == [0.0, 1.0]     # the prediction b T
    # beliefs.update is this function
    a, p = update(B, T, O)
    assert (a == post).all() and (p == probs).all()


def test_belief_tree_is_the_kernels_expansion_with_a_node_limit():
    m = load_model("ring:cells=3,k=1")
    tr = belief_tree(m, 2)
    k = compile_model(m)
    kids, children = k.expand(m.initial_belief[None], k.action_list())
    np.testing.assert_array_equal(tr.beliefs[1], kids)
    assert len(tr.beliefs[2]) == sum(int((p > 0).sum()) for _, p in k.expand(kids, k.action_list())[1])
    with pytest.raises(TreeTooLarge):
        belief_tree(m, 2, max_nodes=len(tr.beliefs[2]) - 1)
    assert belief_tree(m, 2, max_nodes=len(tr.beliefs[2])).n_nodes() == tr.n_nodes()


@pytest.mark.parametrize("make", ["robot", "ring-exactly", "ring"])
def test_the_kernels_feasibility_rule_is_the_models(make):
    from apverify.problems import ring_tracking
    from apverify.variants import robot_tracking

    m = {"robot": lambda: robot_tracking(cells=4, k=1), "ring-exactly": lambda: ring_tracking(4, 2, mode="exactly"),
         "ring": lambda: ring_tracking(4, 2)}[make]()
    k = compile_model(m)
    n = k.n_elements
    subsets = [tuple(e for e in range(n) if (mask >> e) & 1) for mask in range(1 << n)]
    assert [k.is_feasible(s) for s in subsets] == [m.is_feasible(s) for s in subsets]
    assert sum(map(k.is_feasible, subsets)) == m.n_actions          # not a rule that accepts everything


def test_a_state_reward_over_sensor_sets_is_read_in_action_list_order():
    """A hybrid ρPOMDP over a sensor model: R's columns follow action_list(); the tree agrees with
    the naive oracle, and a column permutation (the negative control) changes the value."""
    from solvers import tree
    from tests.naive_tree import optimal_value as naive

    m = load_model("ring:cells=3,k=1")
    acts = m.action_list()
    R = np.arange(3 * len(acts), dtype=float).reshape(3, len(acts)) / 10
    view = RhoPOMDP(m, state_reward=R)
    k = compile_model(view, views=True)
    for i, a in enumerate(acts):
        np.testing.assert_array_equal(k.kernel(a)[2], R[:, i])
    with pytest.raises(ValueError, match="not an action"):
        k.kernel((0, 1))                           # two sensors: no column of R
    want = naive(view, 2)
    assert tree.optimal_value(view, t=2) == pytest.approx(want, abs=1e-12)
    assert tree.optimal_value(RhoPOMDP(m, state_reward=R[:, ::-1]), t=2) != pytest.approx(want, abs=1e-6)
