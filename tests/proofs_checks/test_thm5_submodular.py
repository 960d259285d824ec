"""thm5-submodular: Theorem 5 (submodularity of Q^pi_t under conditional independence, rho = -H)."""

import math

import numpy as np

import pytest

from apverify.problems import from_spec
from proofs_checks.thm5_submodular import Theorem5Submodular, lemma4_terms
from tests.proofs_checks._claim_helpers import bad_greedy_table, replace_rows, run_cli

CLAIM = Theorem5Submodular()


STATIC_WITNESS = "ring:cells=3,k=2,p=0.8,stay=1.0,false_positive=0.3"


def test_holds_on_a_static_ring():
    r = CLAIM.check(from_spec("ring:cells=3,k=1,stay=1.0"), horizon=3, seed=0)
    assert r.verdict == "holds", r.summary()
    assert all(h.holds and h.method == "exact" for h in r.hypotheses)
    assert r.figures["n_violating_cases"] == 0
    assert set(r.figures["max_violation_by_family"]) == {"optimal", "greedy", "open-loop", "adaptive"}


def test_moving_ring_is_vacuous_because_the_multistep_independence_fails():
    r = CLAIM.check(from_spec("ring:cells=3,k=1"), horizon=3, seed=0)
    assert r.verdict == "vacuous"
    h = r.hypotheses[0]
    assert h.name.startswith("z^{t:k}") and h.status == "fails" and h.method == "exact"


def test_parity_dynamics_break_the_conclusion_but_the_hypothesis_fails_there():
    """The README's old headline: the conclusion fails by gamma^2 ln 2, yet the world moves, so the
    multi-step independence hypothesis fails and the verdict is vacuous, not violated."""
    m = from_spec("parity:k=1")
    r = CLAIM.check(m, horizon=2, seed=0, policies="proof")
    assert r.verdict == "vacuous"
    assert r.conclusion is False
    failed = [h for h in r.hypotheses if h.status == "fails"]
    assert [h.name for h in failed] == ["z^{t:k} conditionally independent given s^k"]
    w = r.witness
    assert w["t"] == 2 and w["q"] in ("Q*", "QG")
    assert len(w["X"]) == 0 and len(w["Y"]) == 1 and w["e"] not in w["Y"]
    assert w["violation"] == pytest.approx(0.9 ** 2 * math.log(2), rel=1e-9)
    assert r.figures["t1_submodular"] is True  # Lemma 4 (t = 1) holds


def test_static_world_witness_violates_theorem5_with_every_hypothesis_exact():
    """A valid counterexample: T = I (hypothesis holds structurally), rho = -H, and Q* itself is
    not submodular at t = 2 (docs/witnesses/thm5-static-ring.json replays it)."""
    r = CLAIM.check(from_spec(STATIC_WITNESS), horizon=2, seed=0, policies="optimal")
    assert r.verdict == "violated", r.summary()
    assert all(h.status == "holds" and h.method == "exact" for h in r.hypotheses)
    assert r.witness["q"] == "Q*" and r.witness["t"] == 2 and r.witness["violation"] > 1e-3


def test_terminal_zero_shifts_the_failing_horizon_of_parity():
    """With V_0 = 0 one reading fewer is rewarded: horizon 2 is eq. 16 only (holds), 3 fails."""
    r2 = CLAIM.check(from_spec("parity:k=1"), horizon=2, seed=0, policies="optimal", terminal="zero")
    r3 = CLAIM.check(from_spec("parity:k=1"), horizon=3, seed=0, policies="optimal", terminal="zero")
    assert r2.hypotheses[0].status == "holds" and r2.verdict == "holds", r2.summary()
    assert r3.conclusion is False and r3.verdict == "vacuous"


def test_negative_control_injected_supermodular_table_is_flagged():
    r = CLAIM.check(from_spec("ring:cells=3,k=2"), horizon=1, seed=0, beliefs=0, policies="optimal",
                    inject=replace_rows(bad_greedy_table(3)))
    assert r.verdict == "violated"
    assert r.witness["e"] in (1, 2) and r.witness["numbers"]["violation"] == pytest.approx(0.9)


def test_cli_xor_is_vacuous_with_exit_0(capsys):
    code, res = run_cli(capsys, "check", "thm5-submodular", "xor:states=2,k=2")
    assert code == 0
    assert res["verdict"] == "vacuous"
    hyp = {h["name"]: h["status"] for h in res["hypotheses"]}
    assert hyp["z^{t:k} conditionally independent given s^k"] == "fails"
    assert res["conclusion"] is False  # measured: Q is not submodular
    assert res["figures"]["max_violation"] > 0


def test_cli_violation_exits_1_with_witness(capsys, tmp_path):
    out = tmp_path / "witness.json"
    code, res = run_cli(capsys, "check", "thm5-submodular", STATIC_WITNESS, "--horizon", "2",
                        "-o", "policies=optimal", "--save-witness", str(out))
    assert code == 1 and res["verdict"] == "violated"
    assert res["witness"]["model_file"] == str(out) and out.is_file()
    code2, res2 = run_cli(capsys, "check", "thm5-submodular", str(out), "--horizon", "2", "-o", "policies=optimal")
    assert code2 == 1 and res2["verdict"] == "violated"


def test_cli_parity_is_vacuous_exit_0_and_names_the_failed_hypothesis(capsys):
    code, res = run_cli(capsys, "check", "thm5-submodular", "parity:k=1", "--horizon", "2")
    assert code == 0 and res["verdict"] == "vacuous"
    assert "z^{t:k} conditionally independent given s^k" in res["reason"]
    assert res["conclusion"] is False and res["figures"]["max_violation"] == pytest.approx(0.9 ** 2 * math.log(2))


def test_lemma4_proof_identity_is_off_by_the_intersection_entropy():
    m = from_spec("ring:cells=4,k=2,p=0.8")
    d = lemma4_terms(m, m.initial_belief, (0, 1), (1, 2))
    assert d["inequality_holds"]
    assert abs(d["true_identity_error"]) < 1e-12
    assert d["paper_identity_error"] < -1e-3  # the spurious + H(z_{M∩N} | s)
    d0 = lemma4_terms(m, m.initial_belief, (0,), (1,))
    assert abs(d0["paper_identity_error"]) < 1e-12  # disjoint sets: the two identities agree


def test_the_papers_moving_ring_breaks_q_star_but_is_vacuous():
    r = CLAIM.check(from_spec("ring:cells=5,k=2"), horizon=3, seed=0, policies="proof")
    assert r.verdict == "vacuous" and r.conclusion is False
    assert r.witness["q"] in ("Q*", "QG") and r.witness["t"] >= 2
    assert r.figures["t1_submodular"] is True


@pytest.mark.slow
def test_random_instances_break_theorem5s_conclusion_but_are_vacuous():
    import io

    from proofs_checks.sweep import thm5_random_scan
    res = thm5_random_scan(seeds=20, out=io.StringIO())
    assert sum(res["violating"].values()) > 0
    assert set(res["verdicts"]) <= {"vacuous", "holds"}  # random dynamics: the hypothesis fails


def test_cli_bad_options_exit_2(capsys):
    from apverify.cli import main
    assert main(["check", "thm5-submodular", "ring:cells=3,k=1", "-o", "bogus=1"]) == 2
    assert main(["check", "thm5-submodular", "ring:cells=3,k=1", "-o", "policies=bogus"]) == 2
    assert "unknown family" in capsys.readouterr().err


def _literal_dependence_brute_force(model, spec, h):
    """Theorem 5's literal features computed from the sensor model alone (static world, T = I): draw the
    state s ~ b0 and every sensor's reading at every step independently from O_i[s, .]; the policy (asked
    through policy_action) selects sets from beliefs updated here by Bayes' rule on the selected readings;
    a feature is the selected reading or none. Returns the largest |Pr(f, f'|s) - Pr(f|s)Pr(f'|s)| and every
    (Pr(f, f'|s), Pr(f|s)Pr(f'|s)) by ((sensor, step, value), (sensor, step, value), state)."""
    import itertools
    from proofs_checks._literal_features import policy_action

    N, S = model.n_sensors, model.n_states
    O = [np.asarray(o, float) for o in model.sensors]
    b0 = np.asarray(model.initial_belief, float)
    cache, law = {}, {}
    grids = [range(O[i].shape[1]) for _ in range(h) for i in range(N)]
    for s in range(S):
        for r in itertools.product(*grids):
            reading = {(i, j): r[(j - 1) * N + i] for j in range(1, h + 1) for i in range(N)}
            p = b0[s] * np.prod([O[i][s, reading[(i, j)]] for (i, j) in reading])
            if p == 0:
                continue
            b, feats = b0.copy(), {}
            for j in range(1, h + 1):
                a = policy_action(model, spec, b, h - j + 1, cache)
                like = np.prod([O[i][:, reading[(i, j)]] for i in a], axis=0) if a else np.ones(S)
                b = b * like / float(b @ like)
                for i in range(N):
                    feats[(i, j)] = reading[(i, j)] if i in a else -1
            law[(s, tuple(sorted(feats.items())))] = law.get((s, tuple(sorted(feats.items()))), 0.0) + p
    best, table = 0.0, {}
    keys = [(i, j) for j in range(1, h + 1) for i in range(N)]
    for fa, fb in itertools.combinations(keys, 2):
        for s in range(S):
            ps = sum(p for (st, _), p in law.items() if st == s)
            if ps == 0:
                continue
            vals = {(dict(f)[fa], dict(f)[fb]) for (st, f) in law if st == s}
            for x, y in vals:
                pj = sum(p for (st, f), p in law.items() if st == s and dict(f)[fa] == x and dict(f)[fb] == y) / ps
                pa = sum(p for (st, f), p in law.items() if st == s and dict(f)[fa] == x) / ps
                pb = sum(p for (st, f), p in law.items() if st == s and dict(f)[fb] == y) / ps
                best = max(best, abs(pj - pa * pb))
                table[((fa[0], fa[1], "none" if x < 0 else x), (fb[0], fb[1], "none" if y < 0 else y), s)] = (pj, pa * pb)
    return best, table


def test_literal_features_dependence_matches_a_brute_force_over_every_reading():
    """Issue 26: under the literal features an adaptive pi makes them dependent (pi* on the static ring:
    0.9 vs 0.81), computed independently from the sensor model; open-loop policies keep them independent."""
    from proofs_checks._common import policy_set

    m = from_spec("ring:cells=4,k=1,p=0.9,stay=1.0")
    r = Theorem5Submodular().check(m, horizon=2, seed=0)
    fig = r.figures["literal_features"]["by_policy"]
    for spec in policy_set(m, 2, 0):
        d, table = _literal_dependence_brute_force(m, spec, 2)
        got = fig[spec.name]
        assert got["dependence"] == pytest.approx(d, abs=1e-12)
        if d > 0:   # the pair reported has the brute force's probabilities
            fa, fb = ((m.sensor_names.index(f["sensor"]), f["step"], f["value"]) for f in got["features"])
            st = m.states.index(got["given_state"])
            want = table.get((fa, fb, st)) or table[(fb, fa, st)]
            assert (got["pr_joint"], got["pr_product"]) == pytest.approx(want, abs=1e-12)
    assert (fig["optimal"]["pr_joint"], fig["optimal"]["pr_product"]) == pytest.approx((0.9, 0.81), abs=1e-12)
    assert fig["open-loop-0"]["dependence"] == 0.0 and "optimal" in r.figures["literal_features"]["dependent_policies"]
    # the verdict still rests on the sensor-model reading, which holds structurally (T = I)
    assert r.verdict == "violated" and r.hypotheses[0].scope["reading"].startswith("sensor model")
