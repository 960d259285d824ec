"""apverify.resources' estimates against what the solvers count and use (issue 27): within 10x on
a small grid (benchmarks/estimates.py, one fresh process per point), never wall time."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from apverify import resources
from apverify.commands import load_cli_model
from apverify.errors import ResourceLimitExceeded

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("bench_estimates", ROOT / "benchmarks" / "estimates.py")
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)

FACTOR = 10


@pytest.fixture(scope="module")
def rows():
    return bench.run_grid(bench.SMALL)


def test_every_estimate_is_within_10x_of_what_is_measured(rows):
    assert {r["solver"] for r in rows} == {"pbvi", "tree", "exact-vi"}
    # the exact-VI rows predict horizons past their pilot (not only what the pilot solved)
    assert all(r["pilot_horizon"] < r["horizon"] for r in rows if r["solver"] == "exact-vi")
    assert {r["maximizer"] for r in rows if r["solver"] == "pbvi"} == {"exhaustive", "greedy", "lazy"}
    off = []
    for r in rows:
        assert r["measured_work"] > 0 and r["ratio"].keys() >= {"work", "memory"}
        for what, ratio in r["ratio"].items():
            if not 1 / FACTOR <= ratio <= FACTOR:
                off.append(f"{r['solver']} {r['model']} {r['maximizer']} |B|={r['beliefs']} h={r['horizon']}: "
                           f"{what} estimate/measured = {ratio:.3g}")
    assert off == []


def test_the_old_pbvi_formula_would_have_been_flagged(rows):
    """Negative control: the estimate before issue 27, h·|B|²·S·N·Σ_j r^j for greedy, is off by more
    than 10x on the 160-cell greedy row, so the comparison above can fail."""
    r = next(x for x in rows if x["model"] == "ring:cells=160,k=3" and x["maximizer"] == "greedy")
    old = r["horizon"] * r["beliefs"] ** 2 * 160 * 160 * (2 + 4 + 8)
    assert old / r["measured_work"] > FACTOR


@pytest.mark.parametrize("spec, maximizer, beliefs, horizon", [
    ("ring:cells=1280,k=3", "greedy", 200, 4),         # refused before: "about 3.67e+12 multiply-adds"
    ("ring:cells=20,k=4", "exhaustive", 1000, 10),     # refused before: "about 1.75e+13"; runs in ~110 s
])
def test_the_issues_two_refusals_pass_the_default_limits(spec, maximizer, beliefs, horizon):
    model = load_cli_model(spec, enumerates=maximizer == "exhaustive")
    tangents = resources.tangent_count("per-state:3", model.n_states)
    resources.pbvi_request(model, horizon, beliefs, maximizer, reward_vectors=tangents,
                           limits=resources.default_limits())
    with pytest.raises(ResourceLimitExceeded) as info:
        resources.pbvi_request(model, horizon, beliefs, maximizer, reward_vectors=tangents,
                               limits=resources.Limits(max_memory=1 << 40, max_work=10**6))
    msg = str(info.value)
    est = resources.pbvi_estimate(model, horizon, beliefs, maximizer, reward_vectors=tangents)["work"]
    assert f"{est:.3g} multiply-adds" in msg and "--max-work 1e+06" in msg and "\n" not in msg


def test_tangent_count_reads_per_state_specs_only():
    assert resources.tangent_count("per-state:3", 20) == 60
    assert resources.tangent_count(None, 20) is None
    assert resources.tangent_count("ir", 20) is None


def test_a_refusal_through_the_command_names_the_estimate_the_limit_and_the_flag(capsys):
    from apverify.cli import EXIT_USAGE, main

    argv = ["solve", "ring:cells=20,k=4", "--solver", "pbvi", "--maximizer", "exhaustive", "--beliefs", "1000",
            "--horizon", "10", "--tangents", "per-state:3", "--max-work", "1e9"]
    assert main(argv) == EXIT_USAGE
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "1.12e+12 multiply-adds" in err and "--max-work 1e+09" in err


def _exact_vi_request(name, horizon, limits):
    import warnings

    from solvers.exact_vi import ExactVISolver

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")             # aloha's rows sum to 1 within 1e-5
        model = load_cli_model(str(ROOT / "tests" / "data" / "peer-models" / name))
    solver = ExactVISolver(horizon)
    return resources.exact_vi_request(model, horizon, solver.start(model)(), limits=limits)


@pytest.mark.parametrize("name, horizon", [
    ("aloha-10max.POMDP", 4),      # ~2 min at ε = 1e-6 (its default)
    ("shuttle.95.POMDP", 30),      # ~20-60 s
    ("4x3.95.POMDP", 11),          # ~45 s
])
def test_exact_vi_solves_of_minutes_pass_the_default_limits(name, horizon):
    est = _exact_vi_request(name, horizon, resources.default_limits())
    assert est["pilot_horizon"] < horizon and est["work"] < resources.default_limits().max_work


def test_exact_vi_refusal_names_the_estimate_the_limit_and_the_flag():
    """aloha H = 5 (its H = 4 set has 9,932 vectors from 304, and a step's LPs grow faster than its
    vectors): refused from a pilot of three horizons, on work (and on memory below ~24 GB)."""
    lim = resources.Limits(max_memory=1 << 60, max_work=resources.default_limits().max_work)
    with pytest.raises(ResourceLimitExceeded) as info:
        _exact_vi_request("aloha-10max.POMDP", 5, lim)
    msg = str(info.value)
    assert "exact VI to horizon 5" in msg and "multiply-adds" in msg and "--max-work" in msg and "\n" not in msg


def test_the_exact_vi_pilot_is_not_solved_twice():
    """The pilot's horizons are the solve's own: ``solve`` continues from them, with the same
    vector sets as a solve without the pilot (and its LP counts)."""
    import warnings

    from solvers.exact_vi import ExactVISolver

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = load_cli_model(str(ROOT / "tests" / "data" / "peer-models" / "shuttle.95.POMDP"))
    plain = ExactVISolver(9).solve(model)
    solver = ExactVISolver(9)
    est = resources.exact_vi_request(model, 9, solver.start(model)(), limits=resources.default_limits())
    assert 0 < est["pilot_horizon"] < 9
    piloted = solver.solve(model)
    assert piloted.stats["lps"] == plain.stats["lps"] and piloted.stats["pilot_time_s"] > 0
    for a, b in zip(plain.policies, piloted.policies):
        assert (a.vectors == b.vectors).all() and list(a.actions) == list(b.actions)
