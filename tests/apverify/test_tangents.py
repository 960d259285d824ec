"""Tangents of convex belief rewards, tangent-set strategies, the error η, ``apverify tangents``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import comb, xlogy

from apverify.cli import main
from apverify.convexity import NotConvexError, check_convexity
from apverify.rewards import (ExpressionReward, NegativeEntropy, PWLCReward, max_belief_reward,
                              quadratic_reward, renyi_reward)
from apverify.tangent_error import (approximation_error, eta_certified, eta_exact_2state, eta_sampled, eta_simplicial,
                                    lemma7_epsilon)
from apverify.tangents import (STRATEGIES, BoundaryTangentError, corners_centre_points, greedy_points,
                               grid_points, per_state_points, prediction_actions, reachable_points,
                               strategy_points, symbolic_tangent, tangent_set, tangent_vectors)

NEG_H = NegativeEntropy()


def belief(n, min_mass=1e-3):
    """Hypothesis strategy: beliefs over n states with every weight >= min_mass before normalising."""
    weights = st.lists(st.floats(min_mass, 1.0), min_size=n, max_size=n).filter(lambda w: sum(w) > 0.1)
    return weights.map(lambda w: np.asarray(w) / np.sum(w))


def belief_sets(n, lo=1, hi=5, min_mass=1e-3):
    return st.lists(belief(n, min_mass), min_size=lo, max_size=hi).map(np.array)


def hand_neg_entropy(B):
    return xlogy(B, B).sum(axis=-1)


def hand_quadratic_tangent(C):
    """Tangent of ρ = Σ b² − 1 by hand: ∇ρ = 2c, ρ(c) − 2c·c = −‖c‖² − 1, so α = 2c − 1 − ‖c‖²."""
    return 2 * C - 1 - (C ** 2).sum(axis=1, keepdims=True)


# --------------------------------------------------------------------------- the paper's example

def test_paper_example_prediction_rewards():
    """Section 4, Eq. (ex): tangents at b(s1) = 0.3 and 0.7 ⇒ R = ln 0.7 if s = a_p, ln 0.3 otherwise."""
    gamma = tangent_set(NEG_H, [[0.7, 0.3], [0.3, 0.7]])
    R, names = prediction_actions(gamma)
    assert R.shape == (2, 2) and names == ["predict-s1", "predict-s2"]
    correct, wrong = math.log(0.7), math.log(0.3)
    np.testing.assert_allclose(np.diag(R), [correct, correct], rtol=0, atol=1e-15)
    np.testing.assert_allclose(R[[0, 1], [1, 0]], [wrong, wrong], rtol=0, atol=1e-15)
    assert round(correct, 4) == -0.3567 and round(wrong, 4) == -1.2040
    assert abs(correct - (-0.35)) < 0.01 and abs(wrong - (-1.21)) < 0.01  # the paper's printed values


def test_paper_example_via_per_state_strategy_and_its_exact_eta():
    P = per_state_points(2, 1, q=[0.7])
    np.testing.assert_allclose(P, [[0.7, 0.3], [0.3, 0.7]])
    res = eta_exact_2state(NEG_H, tangent_set(NEG_H, P))
    # By hand: gap at a corner is 0 − ln 0.7; at the centre −ln 2 − ½ ln 0.21 ≈ 0.087 < 0.357.
    assert res.value == pytest.approx(-math.log(0.7), abs=1e-12)
    assert min(res.argmax) == 0.0


def test_exact_eta_at_the_centre_when_tangents_are_far_out():
    # Tangents at q = 0.9: corner gap −ln 0.9 ≈ 0.105, centre gap −ln 2 − ½ ln(0.09) ≈ 0.511.
    res = eta_exact_2state(NEG_H, tangent_set(NEG_H, per_state_points(2, 1, q=[0.9])))
    assert res.value == pytest.approx(-math.log(2) - 0.5 * math.log(0.09), abs=1e-12)
    np.testing.assert_allclose(res.argmax, [0.5, 0.5], atol=1e-12)


# --------------------------------------------------------------------------- symbolic tangents

def test_symbolic_tangent_of_negative_entropy_is_log_c():
    tan = symbolic_tangent(NEG_H, 4)
    for a, c in zip(tan.alpha, tan.point_symbols):
        assert sp.simplify(a - sp.log(c)) == 0
    assert r"\log{\left(c_{1} \right)}" in tan.latex()


@settings(max_examples=40, deadline=None)
@given(C=belief_sets(3, 1, 6))
def test_symbolic_and_numeric_tangents_of_entropy_equal_log_c(C):
    sym = symbolic_tangent(ExpressionReward("sum(b*log(b))", 3)).vectors(C)
    num = tangent_vectors(NEG_H, C, method="numeric")
    np.testing.assert_allclose(sym, np.log(C), rtol=0, atol=1e-12)
    np.testing.assert_allclose(num, np.log(C), rtol=0, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(C=belief_sets(4, 1, 6, min_mass=0.0))
def test_symbolic_and_numeric_tangents_of_quadratic_agree_with_hand_formula(C):
    rho = quadratic_reward(4)
    expected = hand_quadratic_tangent(C)
    np.testing.assert_allclose(tangent_vectors(rho, C, method="symbolic"), expected, atol=1e-12)
    np.testing.assert_allclose(tangent_vectors(rho, C, method="numeric"), expected, atol=1e-12)


def test_symbolic_tangent_prints_and_lambdifies_a_renyi_reward():
    rho = renyi_reward(3, 0.5)
    tan = symbolic_tangent(rho)
    C = np.random.default_rng(5).dirichlet(np.ones(3), 8)
    np.testing.assert_allclose(tan.vectors(C), tangent_vectors(rho, C, method="numeric"), atol=1e-10)
    assert "alpha_c(s1)" in str(tan) and tan.latex().count(r"\alpha_c") == 3
    np.testing.assert_allclose((C * tan.vectors(C)).sum(1), rho.value(C), atol=1e-12)  # touches ρ at c


def test_max_belief_tangent_is_the_unit_vector_of_the_argmax():
    C = np.array([[0.6, 0.3, 0.1], [0.2, 0.1, 0.7]])
    np.testing.assert_allclose(symbolic_tangent(max_belief_reward(3)).vectors(C), [[1, 0, 0], [0, 0, 1]], atol=1e-15)


# --------------------------------------------------------------------------- convexity

@pytest.mark.parametrize("rho, n, method", [
    (NEG_H, 3, "known"), (PWLCReward(np.eye(3)), 3, "known"), (quadratic_reward(3), 3, "symbolic"),
    ("sum(b**(1/2))*(-1)", 3, "symbolic"), (renyi_reward(3, 0.5), 3, "numeric"), (max_belief_reward(3), 3, "numeric"),
])
def test_convex_rewards_are_accepted(rho, n, method):
    res = check_convexity(rho, n)
    assert res.convex and res.method == method


@pytest.mark.parametrize("text, method", [("-sum(b*log(b))", "symbolic"), ("sum(log(b))", "symbolic"),
                                          ("log(sum(b**2))", "numeric"), ("min(b)", "numeric"),
                                          ("sum(b**3) - 3*b1**2", "numeric")])
def test_non_convex_rewards_are_refused_with_a_witness(text, method):
    rho = ExpressionReward(text, 3)
    res = check_convexity(rho)
    assert not res.convex and res.method == method and "not convex" in res.detail
    if len(res.witness) == 3:  # a Jensen witness: check it by evaluating ρ directly
        x, y, lam = res.witness
        assert rho.value(lam * x + (1 - lam) * y) > lam * rho.value(x) + (1 - lam) * rho.value(y)
    with pytest.raises(NotConvexError, match="not convex"):
        tangent_set(rho, per_state_points(3, 1))
    with pytest.raises(NotConvexError):
        symbolic_tangent(rho)


def test_renyi_two_is_not_convex_at_the_corner_by_hand():
    # ρ = ln Σ b²; along b = (t/2, t/2, 1 − t), Σb² = 1 − 2t + 1.5t², so ρ''(0) = 3 − 4 = −1 < 0.
    rho = ExpressionReward("log(sum(b**2))", 3)
    t, h = 0.01, 1e-3
    line = lambda t: rho.value(np.array([t / 2, t / 2, 1 - t]))
    assert line(t + h) - 2 * line(t) + line(t - h) < 0
    assert not check_convexity(rho).convex


# --------------------------------------------------------------------------- tangent sets

@settings(max_examples=40, deadline=None)
@given(C=belief_sets(3, 1, 6), B=belief_sets(3, 1, 30, min_mass=0.0))
@pytest.mark.parametrize("rho", [NEG_H, quadratic_reward(3)], ids=["negH", "quadratic"])
def test_envelope_is_below_rho_and_touches_it_at_the_tangent_points(rho, C, B):
    gamma = tangent_set(rho, C)
    assert np.all(gamma.value(B) <= rho.value(B) + 1e-12)
    np.testing.assert_allclose(gamma.value(C), rho.value(C), atol=1e-12)


def test_boundary_tangent_is_an_error_or_a_documented_clip():
    with pytest.raises(BoundaryTangentError, match="gradient of ρ is infinite"):
        tangent_set(NEG_H, [[1.0, 0.0]])
    gamma = tangent_set(NEG_H, [[1.0, 0.0], [0.5, 0.5]], clip=1e-6)
    np.testing.assert_allclose(gamma.points[0], np.array([1.0, 1e-6]) / (1 + 1e-6))
    np.testing.assert_allclose(gamma.points[1], [0.5, 0.5])  # interior points are untouched
    B = np.stack([np.linspace(0, 1, 101), 1 - np.linspace(0, 1, 101)], axis=1)
    assert np.all(gamma.value(B) <= NEG_H.value(B) + 1e-12)
    with pytest.raises(ValueError, match="summing to 1"):
        tangent_set(NEG_H, [[0.5, 0.6]])


def test_prediction_actions_reward_matrix_is_the_transposed_tangent_set():
    gamma = tangent_set(NEG_H, per_state_points(3, 2))
    R, names = prediction_actions(gamma, state_names=["a", "b", "c"])
    np.testing.assert_array_equal(R, gamma.vectors.T)
    assert names == ["predict-a", "predict-a-2", "predict-b", "predict-b-2", "predict-c", "predict-c-2"]
    B = np.random.default_rng(6).dirichlet(np.ones(3), 10)
    np.testing.assert_allclose((B @ R).max(axis=1), gamma.value(B))  # max_{a_p} Σ_s b(s) R(s, a_p) = ρ̃(b)
    assert prediction_actions(np.eye(2))[1] == ["predict-0", "predict-1"]


# --------------------------------------------------------------------------- strategies

def test_per_state_points_put_mass_q_on_one_state():
    P = per_state_points(4, 3)
    assert P.shape == (12, 4)
    np.testing.assert_allclose(P.sum(1), 1)
    q = P.max(axis=1).reshape(4, 3)
    np.testing.assert_allclose(q, np.tile(1 / 4 + 0.75 * np.arange(1, 4) / 4, (4, 1)))
    assert list(np.argmax(P, axis=1)) == [0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3]
    with pytest.raises(ValueError, match="masses in"):
        per_state_points(2, 1, q=[1.0])


@pytest.mark.parametrize("n, r", [(2, 5), (3, 4), (4, 6)])
def test_grid_points_are_the_interior_lattice(n, r):
    P = grid_points(n, r)
    assert len(P) == comb(r - 1, n - 1, exact=True)
    np.testing.assert_allclose(P.sum(1), 1)
    np.testing.assert_allclose(P * r, np.round(P * r), atol=1e-12)
    assert P.min() >= 1 / r - 1e-12
    assert len(np.unique(P, axis=0)) == len(P)
    assert len(grid_points(n, r, interior=False)) == comb(r + n - 1, n - 1, exact=True)


def test_corners_centre_points():
    P = corners_centre_points(3, inset=0.3)
    np.testing.assert_allclose(P[:3], 0.7 * np.eye(3) + 0.1)
    np.testing.assert_allclose(P[3], 1 / 3)


def test_reachable_points_from_an_array_a_function_and_a_model():
    B = np.array([[0.2, 0.8], [0.2, 0.8], [0.5, 0.5]])
    np.testing.assert_allclose(reachable_points(B), [[0.2, 0.8], [0.5, 0.5]])
    got = reachable_points(lambda n, rng: rng.dirichlet(np.ones(3), n), n=7, seed=3)
    np.testing.assert_allclose(got, np.random.default_rng(3).dirichlet(np.ones(3), 7))
    from apverify.problems import from_spec

    model = from_spec("ring:cells=3")
    P = reachable_points(model=model, n=40, depth=2, max_points=5, seed=1)
    assert P.shape[1] == 3 and len(P) <= 5
    np.testing.assert_allclose(P.sum(1), 1)
    np.testing.assert_array_equal(P, reachable_points(model=model, n=40, depth=2, max_points=5, seed=1))


def test_greedy_adds_the_candidate_of_largest_error():
    rng = np.random.default_rng(7)
    cand = np.vstack([rng.dirichlet(np.ones(3), 300), per_state_points(3, 1, q=[0.9])])
    P = greedy_points(NEG_H, 3, n_states=3, candidates=cand, seed=0)
    np.testing.assert_allclose(P[0], 1 / 3)
    # By hand: after the centre tangent α = ln(1/3)·1, the error is ρ(b) − ln(1/3).
    err = hand_neg_entropy(cand) - math.log(1 / 3)
    np.testing.assert_allclose(P[1], cand[np.argmax(err)])
    err2 = hand_neg_entropy(cand) - np.maximum(cand @ np.log(P[0]), cand @ np.log(P[1]))
    np.testing.assert_allclose(P[2], cand[np.argmax(err2)])


@pytest.mark.parametrize("method", ["candidates", "vertices"])
def test_greedy_error_is_non_increasing(method):
    P = greedy_points(NEG_H, 8, n_states=3, method=method, seed=2)
    etas = [eta_certified(NEG_H, tangent_set(NEG_H, P[:m])).value for m in range(1, len(P) + 1)]
    assert all(b <= a + 1e-12 for a, b in zip(etas, etas[1:]))
    assert etas[-1] < etas[0] - 0.3


def test_strategy_registry():
    assert set(STRATEGIES) == {"per-state", "grid", "corners-centre", "reachable", "greedy"}
    np.testing.assert_array_equal(strategy_points("per-state", 2, 2), per_state_points(2, 2))
    with pytest.raises(ValueError, match="unknown 'nope'"):
        strategy_points("nope", 2, 1)


# --------------------------------------------------------------------------- η

@settings(max_examples=30, deadline=None)
@given(C=belief_sets(2, 1, 7, min_mass=1e-4))
@pytest.mark.parametrize("rho", [NEG_H, quadratic_reward(2)], ids=["negH", "quadratic"])
def test_eta_2_states_non_increasing_certified_equals_exact(rho, C):
    prev = math.inf
    for m in range(1, len(C) + 1):
        gamma = tangent_set(rho, C[:m])
        exact = eta_exact_2state(rho, gamma)
        cert = eta_certified(rho, gamma)
        assert abs(cert.value - exact.value) <= 1e-9
        assert exact.value <= prev + 1e-12
        prev = exact.value
    p = np.linspace(0, 1, 2001)
    dense = np.max(np.abs(rho.value(np.stack([p, 1 - p], 1)) - gamma.value(np.stack([p, 1 - p], 1))))
    assert dense <= exact.value + 1e-12  # the exact value is the supremum


@settings(max_examples=25, deadline=None)
@given(C=belief_sets(3, 1, 5, min_mass=1e-3))
def test_eta_3_states_non_increasing_and_certified_above_sampled(C):
    prev = math.inf
    for m in range(1, len(C) + 1):
        gamma = tangent_set(NEG_H, C[:m])
        cert = eta_certified(NEG_H, gamma)
        assert cert.value <= prev + 1e-12
        assert cert.bound >= cert.value
        prev = cert.value
    sampled = eta_sampled(NEG_H, gamma, n_samples=3000, seed=0)
    assert cert.value >= sampled.value - 1e-12 and cert.bound >= sampled.value
    # the certified argmax is a belief whose gap really is the certified value
    b = cert.argmax
    assert abs(hand_neg_entropy(b) - gamma.value(b) - cert.value) <= 1e-12


@pytest.mark.parametrize("n, strategy, count", [(3, "per-state", 2), (4, "per-state", 1), (4, "grid", 6),
                                                (5, "corners-centre", 1)])
def test_certified_at_least_sampled_and_engines_agree(n, strategy, count):
    gamma = tangent_set(NEG_H, strategy_points(strategy, n, count))
    cert = eta_certified(NEG_H, gamma)
    brute = eta_certified(NEG_H, gamma, engine="enumerate")
    sampled = eta_sampled(NEG_H, gamma, n_samples=20000, seed=1)
    assert cert.value == pytest.approx(brute.value, abs=1e-9)
    assert cert.value >= sampled.value - 1e-12
    assert cert.bound >= cert.value and cert.bound - cert.value < 1e-6
    assert cert.under == pytest.approx(0.0, abs=1e-12)  # tangents touch ρ: ρ̃ − ρ ≤ 0


def test_per_state_eta_for_three_states_by_hand():
    # q = 2/3, c = (2/3, 1/6, 1/6) and permutations, α_c = ln c. At a corner the gap is
    # 0 − ln(2/3); at an edge midpoint (½, ½, 0) it is −ln 2 − ½(ln 2/3 + ln 1/6) (both ln 1.5).
    gamma = tangent_set(NEG_H, per_state_points(3, 1))
    res = eta_certified(NEG_H, gamma)
    by_hand_corner = -math.log(2 / 3)
    by_hand_edge = -math.log(2) - 0.5 * (math.log(2 / 3) + math.log(1 / 6))
    assert res.value == pytest.approx(max(by_hand_corner, by_hand_edge), abs=1e-12)


def test_eta_counts_overestimates_of_a_set_that_is_not_tangent():
    # Γ = {0}: ρ̃ = 0 ≥ ρ = −H, so η = sup (ρ̃ − ρ) = ln |S| at the centre (an η₋ case).
    for n in (2, 3):
        for res in (approximation_error(NEG_H, np.zeros((1, n))), eta_certified(NEG_H, np.zeros((1, n)))):
            assert res.value == pytest.approx(math.log(n), abs=1e-12)
            np.testing.assert_allclose(res.argmax, 1 / n, atol=1e-9)
    rho = quadratic_reward(3)  # SLSQP path: sup_b (0 − Σb² + 1) = 1 − 1/3 at the centre
    res = eta_certified(rho, np.zeros((1, 3)))
    assert res.value == pytest.approx(2 / 3, abs=1e-9) and res.bound >= res.value - 1e-12


def test_lemma7_epsilon_from_the_reward_error():
    assert lemma7_epsilon(0.1, 0.5) == pytest.approx(4 * 1.5 * 0.1 / 0.5)
    assert lemma7_epsilon(0.1, 1.0, horizon=2) == pytest.approx(4 * 2 * 0.3)
    with pytest.raises(ValueError):
        lemma7_epsilon(0.1, 1.0)


# --------------------------------------------------------------------------- CLI

def run_cli(capsys, *argv):
    code = main(["tangents", *argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("n", [2, 3])
def test_cli_refuses_a_non_convex_rho(capsys, n):
    code, out, err = run_cli(capsys, "--states", str(n), "--rho=-sum(b*log(b))")
    assert code == 2 and out == ""
    assert "not convex" in err and len(err.strip().splitlines()) == 1


def test_cli_refuses_a_numerically_non_convex_rho(capsys):
    code, _, err = run_cli(capsys, "--states", "3", "--rho", "log(sum(b**2))")
    assert code == 2 and "not convex" in err and "numeric" in err


def test_cli_json_per_state(capsys):
    code, out, _ = run_cli(capsys, "--states", "2", "--strategy", "per-state", "--count", "1", "--q", "0.7", "--json")
    assert code == 0
    d = json.loads(out)
    np.testing.assert_allclose(d["vectors"], [[math.log(0.7), math.log(0.3)], [math.log(0.3), math.log(0.7)]])
    np.testing.assert_allclose(d["prediction_actions"]["R"], np.array(d["vectors"]).T)
    assert d["eta"]["exact"]["value"] == pytest.approx(-math.log(0.7), abs=1e-12)
    assert d["eta"]["certified"]["value"] == pytest.approx(d["eta"]["exact"]["value"], abs=1e-9)
    assert d["eta"]["sampled"]["value"] <= d["eta"]["certified"]["bound"]
    assert d["tangent"]["alpha"] == ["log(c1)", "log(c2)"]


def test_cli_eta_decreases_with_count_and_plot(capsys, tmp_path):
    etas = []
    for k in (1, 2, 3, 4):
        code, out, _ = run_cli(capsys, "--states", "2", "--count", str(k), "--json")
        assert code == 0
        etas.append(json.loads(out)["eta_value"])
    assert all(b < a for a, b in zip(etas, etas[1:]))
    png = tmp_path / "fig1.png"
    code, out, _ = run_cli(capsys, "--states", "2", "--count", "2", "--plot", str(png))
    assert code == 0 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and "eta exact" in out


@pytest.mark.parametrize("argv, message", [
    (["--states", "3", "--plot", "x.png"], "only for 2 states"),
    (["--states", "1"], "--states"),
    (["--states", "2", "--count", "0"], "--count"),
    (["--states", "2", "--rho", "b1 + y"], "unknown symbols"),
    (["--states", "3", "--strategy", "corners-centre", "--q", "0.5"], "--q"),
    (["--states", "3", "--strategy", "corners-centre", "--clip", "0", "--count", "1"], "clip"),
    (["--states", "3", "--strategy", "reachable"], "--model"),
])
def test_cli_bad_input_exits_2(capsys, argv, message):
    code, out, err = run_cli(capsys, *argv)
    assert code == 2 and message in err and out == ""


def test_cli_greedy_three_states_quadratic(capsys):
    code, out, _ = run_cli(capsys, "--states", "3", "--strategy", "greedy", "--count", "6",
                           "--rho=-sum(b*(1-b))", "--json")
    assert code == 0
    d = json.loads(out)
    assert d["n_tangents"] == 6 and d["convexity"]["method"] == "symbolic"
    np.testing.assert_allclose(d["vectors"], hand_quadratic_tangent(np.array(d["points"])), atol=1e-12)
    assert d["eta"]["certified"]["value"] >= d["eta"]["sampled"]["value"] - 1e-12


# --------------------------------------------------------------------------- size of the symbolic work

def test_the_expansion_estimate_bounds_sympy_s_expansion():
    """Differential: the estimate is at least the number of terms sympy's expand produces."""
    from apverify.tangents import _expanded_terms

    x, y, z = sp.symbols("x y z")
    for expr in [(x + y + z) ** 10, (x + y) ** 7 * (y + z) ** 3, (x + 1) ** 5 + sp.log((y + z) ** 4)]:
        assert _expanded_terms(expr) >= len(sp.Add.make_args(sp.expand(expr)))
    assert _expanded_terms((x + y + z) ** 64) > comb(66, 2) - 1


def test_a_tangent_whose_expansion_is_huge_is_kept_unexpanded_and_exact():
    """(b1 + b2 + b3)^64 is 1 on the simplex, so α_c = 1 at every point; expanding it first took
    half a minute (2145 terms per power), now its α is kept as derived."""
    import time

    rho = ExpressionReward("(b1+b2+b3)**64", 3)
    start = time.perf_counter()
    tangent = symbolic_tangent(rho, check=False)
    assert time.perf_counter() - start < 5.0
    C = np.array([[0.7, 0.15, 0.15], [0.2, 0.3, 0.5], [1 / 3, 1 / 3, 1 / 3]])
    np.testing.assert_allclose(tangent.vectors(C), np.ones((3, 3)), rtol=1e-12)
    def has_power_of_sum(e):
        return any(isinstance(p, sp.Pow) and p.base.is_Add for p in sp.preorder_traversal(e))

    assert has_power_of_sum(tangent.alpha[0])   # kept as derived
    small = symbolic_tangent(ExpressionReward("(b1+b2+b3)**2", 3), check=False)   # control: still expanded
    assert not has_power_of_sum(small.alpha[0])
    np.testing.assert_allclose(small.vectors(C), np.ones((3, 3)), rtol=1e-12)


@settings(max_examples=20, deadline=None)
@given(n=st.integers(3, 5), k=st.integers(1, 3), seed=st.integers(0, 1000))
def test_simplicial_eta_bound_contains_the_certified_eta_and_every_sample(n, k, seed):
    # the branch and bound must never give a bound below the true sup |rho - rho~| (vertices of the cells)
    rng = np.random.default_rng(seed)
    pts = rng.dirichlet(np.ones(n), size=k * n) * 0.98 + 0.02 / n
    rho = NegativeEntropy()
    gamma = PWLCReward(np.log(pts))          # tangents of -H at pts: alpha = log p
    cert = eta_certified(rho, gamma)
    simp = eta_simplicial(rho, gamma, budget_seconds=1.0)
    samp = eta_sampled(rho, gamma, n_samples=4000, seed=seed)
    assert simp.bound >= cert.value - 1e-9 and simp.bound >= samp.value - 1e-12
    assert simp.value <= cert.bound + 1e-9          # the attained gap is a real gap


def test_simplicial_eta_is_tight_where_the_cells_are_cheap_and_auto_switches_above_their_limit():
    from apverify.tangent_error import CELLS_MAX_STATES

    rho = NegativeEntropy()
    gamma = PWLCReward(np.log(np.full((1, 4), 0.25)))
    simp = eta_simplicial(rho, gamma, budget_seconds=2.0)
    assert simp.bound == pytest.approx(math.log(4), abs=1e-9)    # one tangent at the centre: eta = log |S|
    big = CELLS_MAX_STATES + 2
    res = approximation_error(NegativeEntropy(), PWLCReward(np.log(np.full((1, big), 1.0 / big))), budget_seconds=1.0)
    assert res.method == "simplicial" and res.bound >= math.log(big) - 1e-9
