"""The bounded methods of thm6, thm7, lemma-eps-submodular and lemma9 (``-o method=bounds``):
interval primitives against the exact lattice (differential and property tests, negative
controls), and no decided verdict or conclusion of the bounds that differs from the tree's."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from apverify import setfun
from apverify.interval_setfun import IntervalLattice, epsilon_intervals, greedy_sets
from apverify.io import load_model
from apverify.maximize import greedy_argmax
from apverify.registry import load_claim
from apverify.results import subset_of
from apverify.strategies import active_perception_pomdps


def _lattice(n):
    sets = [subset_of(mk) for mk in range(1 << n)]
    return sets, IntervalLattice(sets)


def _table(sets, vals, n):
    t = np.zeros(1 << n)
    for s, v in zip(sets, vals):
        t[sum(1 << e for e in s)] = v
    return setfun.SetFunction(t)


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 5), seed=st.integers(0, 10_000), width=st.sampled_from([0.0, 1e-6, 0.05, 1.0]))
def test_epsilon_interval_contains_the_exact_epsilon_and_is_exact_on_points(n, seed, width):
    rng = np.random.default_rng(seed)
    sets, lat = _lattice(n)
    f = rng.normal(size=len(sets))
    exact = float(setfun.epsilon_submodularity(_table(sets, f, n)).figures["epsilon"])
    point = epsilon_intervals(lat, f, f)
    assert point["eps_lower"] == pytest.approx(exact, abs=1e-12) and point["eps_upper"] == pytest.approx(exact, abs=1e-12)
    lo, hi = f - width * rng.random(len(f)), f + width * rng.random(len(f))
    r = epsilon_intervals(lat, lo, hi)
    assert r["eps_lower"] - 1e-12 <= exact <= r["eps_upper"] + 1e-12
    # every function inside the intervals has its epsilon inside the interval too
    g = lo + rng.random(len(f)) * (hi - lo)
    eg = float(setfun.epsilon_submodularity(_table(sets, g, n)).figures["epsilon"])
    assert r["eps_lower"] - 1e-12 <= eg <= r["eps_upper"] + 1e-12


def test_epsilon_interval_negative_controls():
    sets, lat = _lattice(3)
    sub = np.array([np.sqrt(len(s)) for s in sets])           # submodular: epsilon 0
    sup = np.array([len(s) ** 2 for s in sets], float)        # supermodular: epsilon > 0
    assert epsilon_intervals(lat, sub, sub)["eps_upper"] == pytest.approx(0.0, abs=1e-12)
    r = epsilon_intervals(lat, sup, sup)
    assert r["eps_lower"] > 1 and "witness" in r
    w = r["witness"]
    assert set(w["M"]) < set(w["N"]) and w["e"] not in w["N"]
    # an interval shifted so that it no longer contains f must be able to exclude f's epsilon
    shifted = epsilon_intervals(lat, sup + 10 * np.array([len(s) == 0 for s in sets]),
                                sup + 10 * np.array([len(s) == 0 for s in sets]))
    assert shifted["eps_lower"] != pytest.approx(r["eps_lower"])


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 5), K=st.integers(1, 4), seed=st.integers(0, 10_000),
       width=st.sampled_from([0.0, 0.01, 0.5]), ties=st.booleans())
def test_greedy_sets_contain_greedy_on_every_function_inside_the_intervals(n, K, seed, width, ties):
    rng = np.random.default_rng(seed)
    sets, lat = _lattice(n)
    f = rng.integers(0, 3, size=len(sets)).astype(float) if ties else rng.normal(size=len(sets))
    lo, hi = f - width * rng.random(len(f)), f + width * rng.random(len(f))
    found = greedy_sets(lat, lo, hi, K, tau=1e-9)
    for _ in range(5):
        g = lo + rng.random(len(f)) * (hi - lo)
        assert tuple(greedy_argmax(_table(sets, g, n), K).selected) in found
    if width == 0.0 and not ties:
        assert found == [tuple(greedy_argmax(_table(sets, f, n), K).selected)]


CASES = [
    ("thm6-nonnegative", "ring:cells=2,k=2,mode=exactly,stay=1.0", 3, {}),          # violated (the paper's shift)
    ("thm6-nonnegative", "ring:cells=3,k=1", 2, {"shift": "corrected"}),
    ("thm6-nonnegative", "ring:cells=4,k=2,stay=1.0", 2, {}),
    ("thm7-approx-bound", "ring:cells=2,k=2,mode=exactly,stay=1.0", 3, {}),        # holds
    ("thm7-approx-bound", "ring:cells=4,k=2", 2, {}),
    ("lemma-eps-submodular", "ring:cells=3,k=1", 2, {}),
    ("lemma-eps-submodular", "ring:cells=4,k=2", 3, {"policies": "proof"}),
    ("lemma-eps-submodular", "ring:cells=4,k=2,stay=1.0", 2, {"eta": "horizon"}),
    ("lemma9-eps-greedy", "ring:cells=4,k=2", 3, {}),
    ("lemma9-eps-greedy", "ring:cells=3,k=2,stay=1.0", 2, {"eps": "lemma"}),
    ("lemma9-eps-greedy", "ring:cells=4,k=2", 2, {"shift": "none"}),                 # Q~ < 0: vacuous
]


@pytest.mark.parametrize("claim,spec,horizon,opts", CASES)
def test_no_decided_verdict_of_the_bounds_differs_from_the_tree(claim, spec, horizon, opts):
    c, m = load_claim(claim), load_model(spec)
    tree = c.check(m, horizon=horizon, method="tree", **opts)
    bnd = c.check(m, horizon=horizon, method="bounds", quiet=True, **opts)
    assert bnd.figures["method"] == "bounded"
    if bnd.conclusion is not None:
        assert bnd.conclusion == tree.conclusion, (bnd.summary(), tree.summary())
    if bnd.verdict != "inconclusive":
        assert bnd.verdict == tree.verdict, (bnd.summary(), tree.summary())
    for hb, ht in zip(bnd.hypotheses, tree.hypotheses):
        assert hb.name == ht.name
        if hb.holds is not None and ht.holds is not None:
            assert hb.holds == ht.holds, (hb, ht)


def test_the_paper_violation_of_theorem_6_is_certified_by_the_bounds():
    res = load_claim("thm6-nonnegative").check(load_model("ring:cells=2,k=2,mode=exactly,stay=1.0"), horizon=3,
                                               method="bounds", quiet=True)
    assert res.verdict == "violated" and res.witness["V*"][1] < 0


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(model=active_perception_pomdps(max_states=3, max_sensors=3, max_readings=2), seed=st.integers(0, 100),
       claim=st.sampled_from(["lemma9-eps-greedy", "lemma-eps-submodular"]))
def test_no_decided_lemma_conclusion_of_the_bounds_differs_from_the_tree_on_random_models(model, seed, claim):
    assume(model.n_states >= 2)        # tangents of -H need two states or more (both methods refuse one)
    c = load_claim(claim)
    kw = dict(horizon=2, seed=seed, beliefs=1, policies="proof")
    tree = c.check(model, method="tree", **kw)
    bnd = c.check(model, method="bounds", quiet=True, **kw)
    if bnd.conclusion is not None:
        assert bnd.conclusion == tree.conclusion, (bnd.summary(), tree.summary())
    if bnd.verdict in ("holds", "violated"):
        assert bnd.verdict == tree.verdict


@pytest.mark.parametrize("claim", ["thm6-nonnegative", "thm7-approx-bound"])
def test_value_checks_decide_where_the_tree_cannot_go(claim):
    out = subprocess.run([sys.executable, "-m", "apverify", "check", claim, "ring:cells=20,k=3", "--horizon", "2",
                          "--json", "--quiet"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["figures"]["method"] == "bounded"
    # on the moving ring a constructed switching policy refutes "V^pi convex for all pi", so it is decided
    assert data["verdict"] == "vacuous"
    conv = [h for h in data["hypotheses"] if h["name"] == "V^pi_t convex for all t, pi"][0]
    assert conv["holds"] is False and conv["method"] == "bounded"


@pytest.mark.parametrize("opt", ["eps=measured", "inject=x"])
def test_tree_only_options_are_refused_in_one_line_with_method_bounds(opt):
    out = subprocess.run([sys.executable, "-m", "apverify", "check", "thm7-approx-bound", "ring:cells=3,k=1",
                          "--horizon", "2", "-o", "method=bounds", "-o", opt], capture_output=True, text=True)
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1 and "Traceback" not in out.stderr, out.stderr


def test_complete_intervals_decide_an_exact_equality_as_the_tree_does_and_still_refute_only_certainly():
    from apverify.interval_setfun import decide_intervals

    sets, lat = _lattice(3)
    modular = np.array([float(len(s)) for s in sets])     # every local inequality holds with equality
    w = 5e-12                                              # a rounding allowance, 4 widths > the band
    assert decide_intervals(lat, modular - w, modular + w, "submodular")["status"] == "undecided"
    assert decide_intervals(lat, modular - w, modular + w, "submodular", rounding_only=True)["status"] == "holds"
    # negative control: a real violation stays a violation, and a wide interval is not a rounding allowance
    sup = np.array([len(s) ** 2 for s in sets], float)
    assert decide_intervals(lat, sup - w, sup + w, "submodular", rounding_only=True)["status"] == "fails"
    assert decide_intervals(lat, modular - 0.5, modular + 0.5, "submodular", rounding_only=False)["status"] == "undecided"
