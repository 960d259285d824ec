"""A protocol-only model is solved like the model it copies (issue 23).

:class:`tests._protocol_objects.ProtocolCopy` shows a built-in model through the
:class:`apverify.model.Model` protocol alone (plus, for sensor selection, the attributes
:mod:`apverify.kernel` documents): no apverify type, no ``T``/``O``/``R`` arrays. The exhaustive
tree (V*, V^G, Q, V^π; float and Fraction), exact value iteration, PBVI (exhaustive and greedy)
and the ``thm4-greedy-bound`` check must return the built-in model's numbers bit for bit; a copy
whose first transition row is perturbed is the negative control (each comparison must see it).
"""

from fractions import Fraction

import numpy as np
import pytest

from apverify import registry
from apverify.io import load_model
from apverify.model import Model
from apverify.problems import ring_tracking
from solvers import tree
from solvers.exact_vi import ExactVISolver
from solvers.pbvi import PBVISolver
from tests._protocol_objects import ProtocolCopy

PEER = "tests/data/peer-models/"


def exact_ring(N=3, K=2):
    """The rational ring (Fractions, Γρ the unit vectors): ``ring:reward=max,exact=1`` of apverify.problems."""
    return ring_tracking(N, K, discount=0.9, reward="max", exact=True)


@pytest.fixture(scope="module")
def ring():
    return load_model("ring:cells=4,k=2")


@pytest.fixture(scope="module")
def tiger():
    return load_model(PEER + "tiger.95.POMDP")


def test_the_copy_is_a_protocol_object_and_nothing_else(ring):
    f = ProtocolCopy(ring)
    assert isinstance(f, Model)
    assert not any(c.__module__.startswith(("apverify", "solvers")) for c in type(f).__mro__[:-1])
    assert not hasattr(f, "T") and not hasattr(f, "O") and not hasattr(f, "R")


def _tree_numbers(model, beliefs):
    out = {}
    for kind in ("optimal", "greedy"):
        vals = tree.values_by_horizon(model, [0, 1, 2, 3], kind, beliefs=beliefs)
        out[kind] = np.stack([vals[t] for t in range(4)])
    out["Q*_2"] = tree.q_table(model, beliefs, 2).values
    acts = model.action_list()
    out["V^pi_3"] = tree.values(model, beliefs, 3, "policy", lambda b: acts[int(np.argmax(b)) % len(acts)])
    return out


def test_tree_values_are_the_built_in_models(ring):
    B = np.array([ring.initial_belief, [0.7, 0.1, 0.1, 0.1], [0.25, 0.25, 0.5, 0.0]])
    want = _tree_numbers(ring, B)
    got = _tree_numbers(ProtocolCopy(ring), B)
    for key in want:
        np.testing.assert_array_equal(got[key], want[key], err_msg=key)
    bad = _tree_numbers(ProtocolCopy(ring, perturb=0.05), B)
    assert not np.array_equal(bad["optimal"], want["optimal"])     # negative control


def test_tree_exact_values_are_the_built_in_models_fractions():
    m = exact_ring()
    want = tree.optimal_values(m, [1, 2, 3])
    got = tree.optimal_values(ProtocolCopy(m), [1, 2, 3])
    assert all(isinstance(v, Fraction) for t in got for v in got[t])
    assert all(list(got[t]) == list(want[t]) for t in want)
    assert tree.greedy_value(ProtocolCopy(m), t=2) == tree.greedy_value(m, t=2)


def test_tree_state_reward_model(tiger):
    want = tree.optimal_values(tiger, [1, 2, 3, 4])
    got = tree.optimal_values(ProtocolCopy(tiger), [1, 2, 3, 4])
    for t in want:
        np.testing.assert_array_equal(got[t], want[t])
    bad = tree.optimal_values(ProtocolCopy(tiger, perturb=0.1), [4])
    assert not np.array_equal(bad[4], want[4])


def _vi(model, h=4):
    return ExactVISolver(h).solve(model)


def _assert_same_policies(a, b):
    """Both results hold the same α-vectors with the same actions, step by step, bit for bit."""
    assert len(a.policies) == len(b.policies)
    for p, q in zip(a.policies, b.policies):
        np.testing.assert_array_equal(q.vectors, p.vectors)
        assert q.actions == p.actions


@pytest.mark.parametrize("name", ["tiger.95.POMDP", "ring"])
def test_exact_vi_vectors_are_the_built_in_models(name, tiger):
    m = tiger if name != "ring" else exact_ring(3, 1)      # a sensor model with a PWLC ρ, flattened
    a, b = _vi(m), _vi(ProtocolCopy(m))
    assert a.params["terminal"] == b.params["terminal"]
    _assert_same_policies(a, b)
    bad = _vi(ProtocolCopy(m, perturb=0.1))
    assert not all(np.array_equal(p.vectors, q.vectors) for p, q in zip(a.policies, bad.policies))


@pytest.mark.parametrize("maximizer", ["exhaustive", "greedy", "lazy"])
def test_pbvi_is_the_built_in_models(ring, maximizer):
    def run(m):
        return PBVISolver(3, maximizer=maximizer, tangents="per-state:2", n_beliefs=30, seed=1).solve(m)

    a, b = run(ring), run(ProtocolCopy(ring))
    assert b.stats["value_b0"] == a.stats["value_b0"]
    _assert_same_policies(a, b)
    bad = run(ProtocolCopy(ring, perturb=0.05))
    assert bad.stats["value_b0"] != a.stats["value_b0"]


def test_pbvi_state_reward_model(tiger):
    def run(m):
        return PBVISolver(4, n_beliefs=20, seed=0).solve(m)

    a, b = run(tiger), run(ProtocolCopy(tiger))
    assert b.stats["value_b0"] == a.stats["value_b0"] and b.params["terminal"] == a.params["terminal"] == "zero"


def _thm4(model):
    res = registry.get("check", "thm4-greedy-bound")().check(model, horizon=2, seed=0)
    return res.verdict, res.figures, [(h.name, h.holds, h.method) for h in res.hypotheses]


@pytest.mark.parametrize("spec", ["ring:cells=3,k=1", "ring:cells=4,k=2"])
def test_thm4_checks_the_copy_with_the_built_in_models_numbers(spec):
    m = load_model(spec)
    want = _thm4(m)
    got = _thm4(ProtocolCopy(m))
    assert got == want
    bad = _thm4(ProtocolCopy(m, perturb=0.05))
    assert bad[1] != want[1]                                # negative control: the figures move


@pytest.mark.parametrize("framework", ["rho", "ir"])
def test_framework_views_of_the_copy_are_the_views_of_the_built_in_model(framework):
    from apverify.frameworks import POMDPIR, RhoPOMDP

    m = load_model("ring:cells=3,k=1")
    make = (lambda x: RhoPOMDP(x)) if framework == "rho" else (lambda x: POMDPIR(x, np.eye(3)))
    want = tree.optimal_values(make(m), [1, 2, 3])
    got = tree.optimal_values(make(ProtocolCopy(m)), [1, 2, 3])
    for t in want:
        np.testing.assert_array_equal(got[t], want[t])
    bad = tree.optimal_values(make(ProtocolCopy(m, perturb=0.05)), [3])
    assert not np.array_equal(bad[3], want[3])
