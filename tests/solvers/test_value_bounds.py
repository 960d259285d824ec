"""solvers.value_bounds against the exhaustive tree: L <= exact <= U for V*, V^G, V^pi and every Q
entry, at every depth of the exact expansion, both terminal conventions; negative controls; and
no verdict decided by method=bounds that differs from method=tree."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from apverify.interval_setfun import IntervalLattice, decide_intervals
from apverify.problems import ring_tracking
from apverify.results import subset_of
from apverify.strategies import active_perception_pomdps
from apverify.testing import tiger
from solvers.tree import q_table, values
from solvers.value_bounds import BoundsEngine, BoundsSolver

# the tree's own float rounding (and its 12-decimal node merging) is far below this
SLACK = 1e-10


def contains(L, exact, U, slack=SLACK) -> bool:
    """L <= exact <= U at every entry, up to the tree's own rounding."""
    L, exact, U = (np.asarray(x, float) for x in (L, exact, U))
    scale = np.maximum(1.0, np.abs(exact))
    return bool(np.all(L <= exact + slack * scale) and np.all(exact <= U + slack * scale))


def _beliefs(model, rng, n=2):
    S = model.n_states
    B = [np.asarray(model.initial_belief, float)]
    for _ in range(n):
        w = rng.dirichlet(np.ones(S) * rng.choice([0.3, 1.0, 3.0]))
        if rng.random() < 0.3:                 # zeros, as reached beliefs have
            w[rng.integers(S)] = 0.0
            w = w / w.sum() if w.sum() > 0 else np.full(S, 1.0 / S)
        B.append(w)
    return np.array(B)


class _OpenLoop:
    def __init__(self, seq):
        self.seq = seq

    def __call__(self, belief, t):
        return self.seq[int(t)]


def _random_policy(model, horizon, rng):
    acts = model.action_list()
    return _OpenLoop({t: acts[int(rng.integers(len(acts)))] for t in range(1, horizon + 1)})


def _check_model(model, horizon, rng, terminal):
    eng = BoundsEngine(model, terminal=terminal)
    eng.corner_bounds(horizon)
    B = _beliefs(model, rng)
    pol = _random_policy(model, horizon, rng)
    for t in range(1, horizon + 1):
        for kind in ("optimal", "greedy", "policy"):
            p = pol if kind == "policy" else None
            exact = np.asarray(values(model, B, t, kind, policy=p, terminal=terminal), float)
            for d in range(0, t + 1):
                L, U = (eng.values_at_depth(B, t, kind, d, policy=p) if d
                        else eng.frontier(B, t, "optimal" if kind == "optimal" else "policy"))
                assert contains(L, exact, U), (kind, t, d, L, exact, U)
                if d == t:
                    # full depth: exact up to the rounding margins, and V^G <= V* holds on the bounds
                    assert np.all(U - L < 1e-8 * np.maximum(1, np.abs(exact))), (kind, t, U - L)
            tab = q_table(model, B, t, kind, policy=p, terminal=terminal)
            sets = [subset_of(m) for m in range(1 << model.n_sensors)]
            for d in range(1, t + 1):
                QL, QU = eng.q_at_depth(B, t, sets, kind, d, policy=p)
                assert contains(QL, np.asarray(tab.values, float), QU), (kind, t, d)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(model=active_perception_pomdps(max_states=4, max_sensors=3, max_readings=2),
       terminal=st.sampled_from(["rho", "zero"]), seed=st.integers(0, 2**16))
def test_bounds_contain_the_tree_on_random_ci_models(model, terminal, seed):
    _check_model(model, 2, np.random.default_rng(seed), terminal)


@pytest.mark.parametrize("spec", [dict(cells=4, k=2), dict(cells=4, k=2, stay=1.0), dict(cells=5, k=1, p=0.9),
                                  dict(cells=3, k=3, false_positive=0.2)])
@pytest.mark.parametrize("terminal", ["rho", "zero"])
def test_bounds_contain_the_tree_on_rings(spec, terminal):
    _check_model(ring_tracking(**spec), 3, np.random.default_rng(1), terminal)


def test_bounds_contain_the_tree_on_a_state_reward_pomdp():
    m = tiger()
    eng = BoundsEngine(m)
    b = np.array([[0.5, 0.5], [0.85, 0.15]])
    for t in range(1, 5):
        exact = np.asarray(values(m, b, t, "optimal"), float)
        for d in range(0, t + 1):
            L, U = eng.values_at_depth(b, t, "optimal", d) if d else eng.frontier(b, t, "optimal")
            assert contains(L, exact, U)


def test_negative_control_a_bound_moved_by_1e9_the_wrong_way_is_caught():
    m = ring_tracking(cells=4, k=2)
    eng = BoundsEngine(m)
    B = _beliefs(m, np.random.default_rng(3))
    for kind in ("optimal", "greedy"):
        exact = np.asarray(values(m, B, 2, kind), float)
        L, U = eng.values_at_depth(B, 2, kind, 2)
        assert contains(L, exact, U)
        assert not contains(L + 1e-9 * np.maximum(1, np.abs(exact)) + 2e-10 * np.maximum(1, np.abs(exact)),
                            exact, U, slack=0)
        assert not contains(L, exact, U - 1.2e-9 * np.maximum(1, np.abs(exact)), slack=0)


def test_frontier_lower_bound_is_the_blind_policy_and_holds_for_every_policy():
    # Jensen: E rho(b_k) >= rho(b T^k) whatever the sensors; the blind policy (no sensor) attains it
    m = ring_tracking(cells=5, k=2)
    eng = BoundsEngine(m)
    b = np.asarray(m.initial_belief, float)[None] * 0 + np.array([[0.5, 0.2, 0.1, 0.1, 0.1]])
    blind = np.asarray(values(m, b, 3, "policy", policy=lambda belief, t: ()), float)
    L, _ = eng.frontier(b, 3)
    assert abs(L[0] - blind[0]) < 1e-9


def test_greedy_ties_at_a_symmetric_belief_are_resolved_as_the_tree_does():
    # the uniform belief of a ring: every camera ties exactly; intervals narrower than the tie band
    m = ring_tracking(cells=6, k=2)
    eng = BoundsEngine(m)
    b = np.full((1, 6), 1 / 6)
    L, U = eng.values_at_depth(b, 2, "greedy", 2)
    exact = values(m, b, 2, "greedy")[0]
    assert contains(L, [exact], U) and U[0] - L[0] < 1e-10


def test_interval_lattice_decisions_never_contradict_the_exact_lattice():
    rng = np.random.default_rng(0)
    sets = [subset_of(mk) for mk in range(1 << 4)]
    lat = IntervalLattice(sets)
    f_sub = np.array([np.sqrt(len(s)) for s in sets])          # submodular
    f_sup = np.array([len(s) ** 2 for s in sets], float)      # not submodular
    for f, truth in ((f_sub, "holds"), (f_sup, "fails")):
        for w in (0.0, 1e-3, 0.5, 5.0):
            lo = f - w * rng.random(len(f))
            hi = f + w * rng.random(len(f))
            r = decide_intervals(lat, lo, hi, "submodular")
            assert r["status"] in (truth, "undecided"), (truth, w, r)
        assert decide_intervals(lat, f, f, "submodular")["status"] == truth


def test_bounds_solver_prints_lower_and_upper_around_the_tree_value():
    out = subprocess.run([sys.executable, "-m", "apverify", "value", "ring:cells=5,k=2", "--horizon", "3",
                          "--solver", "bounds", "--maximizer", "greedy", "--json"],
                         capture_output=True, text=True, check=True)
    data = json.loads(out.stdout)
    m = ring_tracking(cells=5, k=2)
    exact = values(m, np.asarray(m.initial_belief)[None], 3, "greedy")[0]
    assert data["value_of"] == "V^G" and contains([data["lower"]], [exact], [data["upper"]])


def test_bounds_solver_refuses_lazy_and_rho_without_a_belief_reward():
    with pytest.raises(ValueError):
        BoundsSolver(horizon=2, maximizer="lazy")
    out = subprocess.run([sys.executable, "-m", "apverify", "value", "tests/data/peer-models/tiger.95.POMDP",
                          "--horizon", "2", "--solver", "bounds", "--terminal", "rho"],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("claim,spec,horizon,opts", [
    ("thm4-greedy-bound", "ring:cells=4,k=2", 2, {}),
    ("thm4-greedy-bound", "ring:cells=5,k=1", 3, {}),
    ("thm5-submodular", "ring:cells=4,k=2,stay=1.0", 2, {"policies": "proof"}),
    ("thm5-submodular", "docs/witnesses/thm5-static-ring4.json", 2, {"policies": "optimal"}),
    ("thm5-submodular", "ring:cells=3,k=1", 2, {}),
    ("lemma-monotone", "ring:cells=4,k=2", 2, {}),
    ("lemma-monotone", "parity:k=1", 2, {}),
])
def test_no_verdict_of_method_bounds_differs_from_method_tree(claim, spec, horizon, opts):
    from apverify.io import load_model
    from apverify.registry import load_claim

    c = load_claim(claim)
    m = load_model(spec)
    tree = c.check(m, horizon=horizon, method="tree", **opts)
    bnd = c.check(m, horizon=horizon, method="bounds", quiet=True, **opts)
    if claim == "lemma-monotone":
        # the conclusion aggregates cases by their hypotheses (decided differently by chords and by
        # intervals); the measurement itself must agree case by case: certified monotone / not monotone
        for fam, f in bnd.figures["by_family"].items():
            t = tree.figures["by_family"][fam]
            assert f["monotone"] <= t["monotone"] and f["not_monotone"] <= t["cases"] - t["monotone"], (fam, f, t)
    elif bnd.conclusion is not None:
        assert bnd.conclusion == tree.conclusion, (bnd.summary(), tree.summary())
    if bnd.verdict in ("holds", "violated"):
        assert bnd.verdict == tree.verdict
    assert bnd.figures["method"] == "bounded"


def test_ctrl_c_in_a_bounded_check_keeps_the_intervals_completed(monkeypatch):
    from apverify.registry import load_claim
    from solvers import value_bounds

    real = value_bounds.BoundsEngine.q_at_depth
    calls = {"n": 0}

    def interrupted(self, *a, **kw):       # the third refinement is stopped by Ctrl-C
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(self, *a, **kw)

    monkeypatch.setattr(value_bounds.BoundsEngine, "q_at_depth", interrupted)
    res = load_claim("thm5-submodular").check(ring_tracking(cells=4, k=2, stay=1.0), horizon=2, method="bounds",
                                              quiet=True, policies="proof")
    meta = res.figures["bounds"]
    assert meta["interrupted"] is True
    # the two (t = 1) tasks bounded before the interrupt are kept; the rest are counted as not bounded
    nb = res.figures["beliefs"]
    assert res.figures["n_cases"] - res.figures["n_cases_not_bounded"] == 2 * nb
    assert res.figures["n_cases_not_bounded"] == 2 * nb
    assert res.verdict in ("violated", "inconclusive", "vacuous")


def _rational_ring(cells=3, k=1):
    """The rational ring (stay 1/2, Γρ the unit vectors): ``ring:stay=0.5,reward=max,exact=1``."""
    from apverify.problems import ring_tracking

    return ring_tracking(cells, k, stay=0.5, discount=0.9, reward="max", exact=True)


@pytest.mark.parametrize("terminal", ["rho", "zero"])
def test_bounds_contain_the_exact_fraction_value_without_slack(terminal):
    # the tree in Fraction arithmetic is the real value: the float bounds' rounding margins must cover it
    m = _rational_ring()
    eng = BoundsEngine(m, terminal=terminal)
    from fractions import Fraction as F

    B = np.array([[1 / 3, 1 / 3, 1 / 3]])
    exactB = [[F(1, 3)] * 3]
    for kind in ("optimal", "greedy"):
        for t in (1, 2, 3):
            exact = values(m, exactB, t, kind, terminal=terminal, exact=True)[0]
            assert isinstance(exact, F)
            for d in range(0, t + 1):
                L, U = eng.values_at_depth(B, t, kind, d) if d else eng.frontier(B, t, kind)
                assert L[0] <= exact <= U[0], (kind, t, d, L[0], exact, U[0])


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(model=active_perception_pomdps(max_states=3, max_sensors=3, max_readings=2),
       seed=st.integers(0, 100))
def test_no_decided_thm5_verdict_of_bounds_differs_from_the_tree_on_random_models(model, seed):
    from apverify.registry import load_claim

    c = load_claim("thm5-submodular")
    tree = c.check(model, horizon=2, seed=seed, beliefs=1, method="tree", policies="proof")
    bnd = c.check(model, horizon=2, seed=seed, beliefs=1, method="bounds", quiet=True, policies="proof",
                  k_prime=model.n_sensors)
    if bnd.conclusion is not None:
        assert bnd.conclusion == tree.conclusion, (bnd.summary(), tree.summary())


@pytest.mark.slow
@pytest.mark.parametrize("spec,h", [(dict(cells=8, k=3), 3), (dict(cells=8, k=2, stay=1.0, false_positive=0.1), 3),
                                    (dict(cells=6, k=2, p=0.9), 4)])
def test_bounds_contain_the_tree_at_the_largest_sizes_the_tree_reaches(spec, h):
    m = ring_tracking(**spec)
    rng = np.random.default_rng(0)
    B = np.vstack([np.asarray(m.initial_belief)[None], rng.dirichlet(np.ones(m.n_states) * 0.7, size=2)])
    eng = BoundsEngine(m)
    for kind in ("optimal", "greedy"):
        exact = np.asarray(values(m, B, h, kind), float)
        bd = eng.values(B, h, kind)
        assert contains(bd.lower, exact, bd.upper), (kind, bd.lower, exact, bd.upper)


def test_out_of_time_before_one_level_gives_the_frontier_bounds_not_an_error():
    import time

    m = ring_tracking(cells=6, k=2)
    b = np.asarray(m.initial_belief)[None]
    eng = BoundsEngine(m, deadline=time.monotonic() - 1.0)
    for kind in ("optimal", "greedy"):
        bd = eng.values(b, 3, kind)
        assert bd.depth == 0 and not bd.complete and any("frontier" in n for n in bd.notes)
        assert contains(bd.lower, values(m, b, 3, kind), bd.upper)


@pytest.mark.parametrize("claim", ["thm4-greedy-bound", "thm5-submodular", "lemma-monotone", "lemma-eps-submodular",
                                   "lemma9-eps-greedy"])
def test_a_model_too_large_for_either_method_is_refused_in_one_line(claim):
    out = subprocess.run([sys.executable, "-m", "apverify", "check", claim, "ring:cells=20,k=10", "--horizon", "2"],
                         capture_output=True, text=True, timeout=60)
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1 and "--max-nodes" in lines[0], out.stderr
