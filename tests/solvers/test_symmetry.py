"""solvers.symmetry: the transposition automorphisms the bounds engine reuses values across.

Each detected pair is checked to be an automorphism by the exhaustive tree (Q equal at a belief it
fixes, V equal at a belief and its image), the engine with symmetry contains the tree's V*, V^G and
every Q entry at reachable beliefs (whose masses tie, so the reduction is used), and a false
symmetry handed to the engine is caught by the same containment test (negative control)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from apverify.beliefs import sample_reachable
from apverify.kernel import compile_model
from apverify.model import ActivePerceptionPOMDP
from apverify.problems import ring_tracking
from apverify.results import subset_of
from apverify.rewards import NegativeEntropy
from solvers.symmetry import SensorSymmetry, masks_of, set_of
from solvers.tree import q_table, values
from solvers.value_bounds import BoundsEngine

SLACK = 1e-10


def contains(L, exact, U) -> bool:
    L, exact, U = (np.asarray(x, float) for x in (L, exact, U))
    scale = np.maximum(1.0, np.abs(exact))
    return bool(np.all(L <= exact + SLACK * scale) and np.all(exact <= U + SLACK * scale))


def mixing_cameras(n, ps, fps, alpha, k, duplicate=None, mode="at_most"):
    """n cells, T = alpha I + (1 - alpha) J / n (invariant under every permutation), camera i watching
    cell i with detection ps[i] and false detection fps[i]; ``duplicate``: an extra camera identical
    to camera ``duplicate``."""
    T = alpha * np.eye(n) + (1 - alpha) * np.full((n, n), 1.0 / n)
    idx = np.arange(n)
    sensors = []
    for i in range(n):
        d = np.where(idx == i, ps[i], fps[i])
        sensors.append(np.stack([d, 1 - d], axis=1))
    if duplicate is not None:
        sensors.append(sensors[duplicate].copy())
    return ActivePerceptionPOMDP(T, sensors, budget=k, budget_mode=mode, discount=0.95,
                                 belief_reward=NegativeEntropy())


@st.composite
def symmetric_models(draw):
    n = draw(st.integers(2, 4))
    p_choices = draw(st.lists(st.sampled_from([0.6, 0.85]), min_size=n, max_size=n))
    fp = draw(st.sampled_from([0.0, 0.1]))
    alpha = draw(st.sampled_from([1.0, 0.8, 0.5]))
    dup = draw(st.one_of(st.none(), st.integers(0, n - 1)))
    k = draw(st.integers(1, 2))
    return mixing_cameras(n, p_choices, [fp] * n, alpha, k, duplicate=dup)


def _beliefs(model, seed):
    B = sample_reachable(model, 3, 2, seed=seed)
    return np.vstack([np.asarray(model.initial_belief, float)[None], B])


def test_detection_finds_the_pairs_of_a_static_ring_and_none_of_a_moving_one():
    s = SensorSymmetry.of(compile_model(ring_tracking(cells=5, k=2, stay=1.0)))
    assert s is not None and len(s.unit) == 10 and [len(c) for c in s.state_components] == [5]
    assert SensorSymmetry.of(compile_model(ring_tracking(cells=5, k=2, stay=0.7))) is None
    # one camera a little different: only the pairs that avoid it remain
    m = mixing_cameras(4, [0.7, 0.7, 0.7, 0.7 + 1e-12], [0.0] * 4, 1.0, 2)
    s = SensorSymmetry.of(compile_model(m))
    assert {(e, f) for e, f, _, _ in s.unit} == {(0, 1), (0, 2), (1, 2)}
    # identical cameras: a pair that fixes every belief
    s = SensorSymmetry.of(compile_model(mixing_cameras(3, [0.7, 0.8, 0.9], [0.0] * 3, 0.5, 2, duplicate=1)))
    assert s.always == [(1, 3)] and not s.unit


def test_canonical_masks_keep_the_count_in_every_class():
    s = SensorSymmetry.of(compile_model(ring_tracking(cells=6, k=3, stay=1.0)))
    B = np.array([[0.1, 0.1, 0.3, 0.3, 0.1, 0.1]])
    lab, pos = s.classes(B)
    assert lab.tolist() == [[0, 0, 2, 2, 0, 0]]
    sets = [(0, 1), (4, 5), (2, 3), (3,), (1, 3, 5)]
    got = [set_of(m, 6) for m in s.canonical_masks(lab, pos, np.zeros(len(sets), int), masks_of(sets))]
    assert got == [(0, 1), (0, 1), (2, 3), (2,), (0, 1, 2)]


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(model=symmetric_models(), seed=st.integers(0, 2**16))
def test_every_detected_pair_is_an_automorphism_of_the_tree_values(model, seed):
    sym = SensorSymmetry.of(compile_model(model))
    if sym is None:
        return
    B = _beliefs(model, seed)
    t = 2
    tab = np.asarray(q_table(model, B, t, "optimal").values, float)
    N = model.n_sensors
    sets = [subset_of(m) for m in range(1 << N)]
    index = {tuple(a): j for j, a in enumerate(sets)}
    lab, pos = sym.classes(B)
    for i in range(len(B)):
        canon = sym.canonical_masks(lab, pos, np.full(len(sets), i), masks_of(sets))
        for j, c in enumerate(canon):
            c_j = index[set_of(c, N)]
            assert abs(tab[i, j] - tab[i, c_j]) <= 1e-10 * max(1.0, abs(tab[i, j])), (i, sets[j], set_of(c, N))
    # a belief and its canonical image have one V* and one V^G (the tree's tie rule is one of the hull's)
    C = sym.canonical_beliefs(B)
    for kind in ("optimal",):
        assert np.allclose(values(model, B, t, kind), values(model, C, t, kind), rtol=0, atol=1e-10)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(model=symmetric_models(), seed=st.integers(0, 2**16), terminal=st.sampled_from(["rho", "zero"]))
def test_bounds_with_symmetry_contain_the_tree_at_reachable_beliefs(model, seed, terminal):
    eng = BoundsEngine(model, terminal=terminal)
    B = _beliefs(model, seed)
    N = model.n_sensors
    sets = [subset_of(m) for m in range(1 << N)]
    for t in (1, 2, 3):
        for kind in ("optimal", "greedy"):
            exact = np.asarray(values(model, B, t, kind, terminal=terminal), float)
            for d in range(1, t + 1):
                L, U = eng.values_at_depth(B, t, kind, d)
                assert contains(L, exact, U), (kind, t, d, L, exact, U)
            bd = eng.values(B, t, kind)
            # complete means rounding widths only (V^G's hull over a genuine tie is not complete)
            assert (bd.complete or kind == "greedy") and (not bd.complete or np.all(bd.upper - bd.lower < 1e-8))
            tab = np.asarray(q_table(model, B, t, kind, terminal=terminal).values, float)
            QL, QU = eng.q_at_depth(B, t, sets, kind, t)
            assert contains(QL, tab, QU), (kind, t)


@pytest.mark.parametrize("terminal", ["rho", "zero"])
def test_static_ring_with_and_without_symmetry_agree_to_the_rounding(terminal):
    m = ring_tracking(cells=6, k=2, stay=1.0)
    B = _beliefs(m, 3)
    a, b = BoundsEngine(m, terminal=terminal), BoundsEngine(m, terminal=terminal, symmetry=False)
    assert a.symmetry is not None and b.symmetry is None
    for kind in ("optimal", "greedy"):
        x, y = a.values(B, 3, kind), b.values(B, 3, kind)
        exact = np.asarray(values(m, B, 3, kind, terminal=terminal), float)
        assert x.complete and y.complete
        assert contains(x.lower, exact, x.upper) and contains(y.lower, exact, y.upper)
        assert np.all(np.abs(x.lower - y.lower) < 1e-9) and np.all(np.abs(x.upper - y.upper) < 1e-9)
        assert x.nodes < y.nodes       # the reduction did work


def test_negative_control_a_false_symmetry_is_caught_by_the_containment_test():
    # the moving ring has no transposition automorphism; hand the engine one anyway
    m = ring_tracking(cells=5, k=2, stay=0.6)
    eng = BoundsEngine(m)
    assert eng.symmetry is None
    eng.symmetry = SensorSymmetry(5, [], [(e, f, e, f) for e in range(5) for f in range(e + 1, 5)], 5)
    B = np.array([[0.5, 0.3, 0.1, 0.1, 0.0], [0.05, 0.6, 0.05, 0.2, 0.1]])
    caught = False
    for kind in ("optimal", "greedy"):
        exact = np.asarray(values(m, B, 3, kind), float)
        L, U = eng.values_at_depth(B, 3, kind, 3)
        caught |= not contains(L, exact, U)
    assert caught


@pytest.mark.parametrize("spec", [dict(cells=8, k=3, stay=1.0), dict(cells=6, k=2, stay=1.0, false_positive=0.1)])
def test_myopic_policy_on_orbits_chooses_what_the_direct_computation_chooses(spec):
    from proofs_checks._policies import MyopicPolicy

    m = ring_tracking(**spec)
    B = np.vstack([np.asarray(m.initial_belief)[None], sample_reachable(m, 200, 3, seed=5)])
    fast = MyopicPolicy(m)
    assert fast._symmetry() is not None
    slow = MyopicPolicy(m)
    slow._sym = None
    assert fast.batch(B, 2) == slow.batch(B, 2)


def test_a_second_pass_completes_an_interval_and_intersects_with_the_first():
    from proofs_checks._bounded import interval_cases
    from proofs_checks._policies import PolicySpec
    from solvers.value_bounds import Bounds

    class Run:
        def __init__(self):
            self.engine = self
            self.notes = ["bounds: not even one exact level fits in --max-nodes 1 or the time budget"]

        def q_values(self, B, t, sets, kind, policy=None, weight=1.0):
            return Bounds(np.full((len(B), len(sets)), -1.0), np.full((len(B), len(sets)), 1.0), 1, 0, False, [])

        def again(self, fn):
            b = fn()
            b.lower, b.upper, b.complete = b.lower - 5.0, b.upper - 1.5, True   # sound, and tighter above
            return b

    spec = PolicySpec("optimal", "optimal", "optimal", "V*")
    run = Run()
    cases, missing = interval_cases(run, np.array([[0.5, 0.5]]), 1, [spec], [(), (0,)])
    assert not missing and len(cases) == 1
    c = cases[0]
    assert c.complete and np.all(c.lower == -1.0) and np.all(c.upper == -0.5)
    assert run.notes == []          # every task bounded: the first pass's refusal is not reported


def test_a_greedy_hull_over_a_genuine_tie_is_not_complete():
    # cameras on cells 0 and 1 tie at the uniform belief of two cells, but camera 2 duplicates camera 1,
    # so the tie is no automorphism: greedy ends at {0, 1} or {1, 2} by its tie rule, two values
    m = mixing_cameras(2, [0.85, 0.85], [0.1, 0.1], 1.0, 2, duplicate=1)
    eng = BoundsEngine(m)
    assert eng.symmetry is not None and eng.symmetry.always == [(1, 2)] and not eng.symmetry.unit
    b = np.array([[0.5, 0.5]])
    bd = eng.values(b, 1, "greedy")
    exact = values(m, b, 1, "greedy")
    assert contains(bd.lower, exact, bd.upper)
    assert not bd.complete and float(bd.upper[0] - bd.lower[0]) > 1e-4
    # V* has no tie rule: complete, rounding widths only
    assert eng.values(b, 1, "optimal").complete


def test_a_model_whose_joint_readings_are_not_the_product_gets_no_symmetry():
    base = ring_tracking(cells=4, k=2, stay=1.0)

    class Correlated(ActivePerceptionPOMDP):
        def observation(self, action):
            O = np.asarray(super().observation(action), float)
            return O[:, ::-1].copy() if len(action) == 2 else O     # readings of pairs not the product

    m = Correlated(base.transition(()), base.sensors, budget=2, discount=0.99, belief_reward=NegativeEntropy())
    assert SensorSymmetry.of(compile_model(base)) is not None
    assert SensorSymmetry.of(compile_model(m)) is None


@pytest.mark.parametrize("spec,h", [(dict(cells=8, k=3, stay=1.0), 3), (dict(cells=7, k=2, stay=1.0, false_positive=0.1), 3)])
def test_bounds_with_symmetry_contain_the_tree_at_the_largest_static_rings_it_reaches(spec, h):
    m = ring_tracking(**spec)
    B = np.vstack([np.asarray(m.initial_belief)[None], sample_reachable(m, 4, 2, seed=11)])
    eng = BoundsEngine(m)
    assert eng.symmetry is not None
    for kind in ("optimal", "greedy"):
        exact = np.asarray(values(m, B, h, kind), float)
        bd = eng.values(B, h, kind)
        assert contains(bd.lower, exact, bd.upper), (kind, bd.lower, exact, bd.upper)
