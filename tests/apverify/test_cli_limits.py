"""The resource model, the finite-and-known checks and the exit codes of ``apverify`` (fast)."""

from __future__ import annotations

import json
import math

import pytest

from apverify import resources
from apverify.cli import EXIT_ERROR, EXIT_USAGE, main
from apverify.errors import ResourceLimitExceeded, UsageError
from apverify.problems import parse_spec


def _err(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("apverify: error: ")
    return err


# -- counting, by hand ---------------------------------------------------------------------------

def test_sensor_set_counts_are_the_binomial_sums():
    # the README's example: N = 5, K = 2 -> C(5,0) + C(5,1) + C(5,2) = 16 (10 with exactly 2)
    assert resources.sensor_set_count(5, 2) == 16
    assert resources.sensor_set_count(5, 2, "exactly") == 10
    assert resources.sensor_set_count(40, 20) == sum(math.comb(40, j) for j in range(21))
    # sum_j C(5, j) 2^j for j <= 2: 1 + 10 + 40 readings of the sets of ring:cells=5,k=2
    assert resources.observation_columns(5, 2, 2) == 51


def test_greedy_needs_about_n_k_sets_exhaustive_all_of_them():
    assert resources.maximizer_sets(60, 30, "at_most", "greedy") == 30 * 60
    assert resources.maximizer_sets(60, 30, "at_most", "lazy") == 30 * 60
    assert resources.maximizer_sets(6, 2, "at_most", "exhaustive") == 1 + 6 + 15


def test_the_tree_estimate_counts_the_second_level_as_the_engine_does():
    from apverify.io import load_model
    from solvers._tree_core import ModelView, _expand

    m = load_model("ring:cells=4,k=2")
    view = ModelView(m, None, False, 12)
    level1, _ = _expand(view, view.belief(m.initial_belief)[None], view.actions, 10**9)
    parts = 0
    for a in view.actions:
        T, O, _ = view.kernel(a)
        parts += int(((level1 @ T) @ O > 0).sum())
    assert resources._second_level(m, 10**9) == parts


@pytest.mark.parametrize("text, value", [("4G", 4 << 30), ("500M", 500 << 20), ("1e9", 10**9),
                                         ("1.5GiB", int(1.5 * (1 << 30))), ("2048", 2048)])
def test_sizes_parse(text, value):
    assert resources.parse_bytes(text) == value


@pytest.mark.parametrize("text", ["", "abc", "-1G", "4Q", "nan", "0"])
def test_bad_sizes_are_refused(text):
    with pytest.raises(ValueError):
        resources.parse_bytes(text)


def test_require_states_the_estimate_and_the_limit():
    lim = resources.Limits(max_memory=1 << 20, max_nodes=10)
    resources.require("ok", memory=1 << 20, nodes=10, limits=lim)      # at the limit: allowed
    with pytest.raises(ResourceLimitExceeded, match=r"about 2 MiB, more than the limit --max-memory 1 MiB"):
        resources.require("x", memory=2 << 20, limits=lim)
    with pytest.raises(ResourceLimitExceeded, match=r"about 11 nodes.*--max-nodes 10"):
        resources.require("x", nodes=11, limits=lim)


# -- refusals through the command ----------------------------------------------------------------

def test_a_declared_size_is_refused_before_numpy_allocates(tmp_path, capsys):
    path = tmp_path / "big.pomdp"
    path.write_text("discount: 0.9\nvalues: reward\nstates: 100000000\nactions: 2\nobservations: 2\n")
    assert main(["info", str(path)]) == EXIT_USAGE
    err = _err(capsys)
    assert "states: 100000000" in err and "--max-memory" in err


def test_max_memory_is_an_option_and_raising_it_lets_the_request_through(capsys):
    assert main(["value", "ring:cells=3,k=1", "--horizon", "1", "--horizon", "1", "--max-memory", "100"]) == EXIT_USAGE
    assert "--max-memory 100 B" in _err(capsys)
    assert main(["value", "ring:cells=3,k=1", "--horizon", "1", "--horizon", "1", "--max-memory", "1G"]) == 0


def test_max_nodes_bounds_the_tree_and_greedy_pbvi_is_not_charged_c_n_k(capsys):
    assert main(["value", "ring:cells=5,k=2", "--horizon", "4", "--max-nodes", "500"]) == EXIT_USAGE
    assert "second level" in _err(capsys)
    # C(24, <=12) ~ 9.7e6 sets, too many to enumerate; greedy scores about N*K = 288 per belief
    argv = ["solve", "ring:cells=24,k=12", "--solver", "pbvi", "--beliefs", "2", "--horizon", "1",
            "--tangents", "per-state:1", "--json"]
    assert main(argv + ["--maximizer", "exhaustive"]) == EXIT_USAGE
    assert "sensor sets" in _err(capsys)
    with resources.using(resources.Limits(max_memory=1 << 30)):
        resources.pbvi_request(__import__("apverify.io").io.load_model("ring:cells=24,k=12"), 1, 2, "greedy")


def test_spec_keys_are_known_given_once_and_finite():
    with pytest.raises(UsageError, match="given twice"):
        parse_spec("ring:cells=5,cells=6")
    with pytest.raises(UsageError, match="did you mean 'cells'"):
        parse_spec("ring:cels=5")
    with pytest.raises(UsageError, match="seed must be >= 0"):
        parse_spec("random:seed=-1")
    with pytest.raises(UsageError, match="finite"):
        parse_spec("ring:p=nan")
    assert parse_spec("ring:cells=5,k=2") == ("ring", {"cells": 5, "k": 2})


def test_json_unknown_keys_are_refused_with_the_closest_name(tmp_path, capsys):
    from tests.apverify._bad_inputs import GOOD_AP

    for wrong, right in (("intial_belief", "initial_belief"), ("budget_mod", "budget_mode")):
        path = tmp_path / f"{wrong}.json"
        path.write_text(json.dumps(dict(GOOD_AP, **{wrong: GOOD_AP.get(right, "at_most")})))
        assert main(["info", str(path)]) == EXIT_USAGE
        assert f"did you mean '{right}'" in _err(capsys)


def test_a_multi_person_model_is_refused_where_one_person_would_be_used(capsys):
    assert main(["value", "multi:people=50", "--horizon", "1"]) == EXIT_USAGE
    assert "50-person" in _err(capsys)
    assert main(["value", "multi:people=1", "--horizon", "1"]) == 0
    capsys.readouterr()
    assert main(["simulate", "multi:people=3", "--policy", "coverage", "--episodes", "2", "--steps", "3",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["people"] == 3


def test_nan_offsets_and_beliefs_are_refused_with_the_field_named(capsys):
    assert main(["check", "thm6-nonnegative", "ring:cells=3,k=1", "-o", "offset=NaN"]) == EXIT_USAGE
    assert "--option offset" in _err(capsys)
    assert main(["value", "ring:cells=3,k=1", "--horizon", "1", "--horizon", "2", "--belief", "nan,0.5,0.5"]) == EXIT_USAGE
    assert "--belief: entry 0" in _err(capsys)


@pytest.mark.parametrize("beliefs", ["0", "-5", "nosuch.npy"])
def test_solve_beliefs_must_be_a_positive_count_or_a_file(beliefs, capsys):
    assert main(["solve", "ring:cells=3,k=1", "--solver", "pbvi", "--horizon", "1", "--beliefs", beliefs,
                 "--tangents", "per-state:1"]) == EXIT_USAGE
    assert "--beliefs" in _err(capsys)


def test_an_internal_error_exits_3_with_its_traceback_never_1(monkeypatch, capsys):
    """Negative control for "never 1 for a crash": a bug inside a command."""
    import apverify.commands.info as info

    def broken(model):
        raise RuntimeError("a bug")

    monkeypatch.setattr(info, "describe", broken)
    assert main(["info", "ring:cells=3,k=1"]) == EXIT_ERROR == 3
    err = capsys.readouterr().err
    assert "Traceback" in err and "internal error" in err


def test_exit_codes_are_documented_in_help(capsys):
    assert main(["suite", "--help"]) == 0
    out = capsys.readouterr().out
    assert "3 a check could not run" in " ".join(out.split())


def test_a_suite_whose_check_could_not_run_exits_3_not_0(tmp_path, capsys):
    """An error result (a check that raises) is exit 3, never 0 ("1 checks: error 1")."""
    from apverify import registry
    from apverify.claims import Claim

    class Raises(Claim):
        id = "test-raises"
        statement = "never checked"

        def check(self, model, **options):
            raise RuntimeError("cannot run")

    registry.register("check", Raises.id, Raises)
    code = main(["suite", "ring:cells=3,k=1", "--claims", "test-raises", "--workers", "1",
                 "--out", str(tmp_path), "--no-plots", "--no-progress"])
    assert "error 1" in capsys.readouterr().out
    assert code == EXIT_ERROR


def test_an_unknown_experiment_is_named_before_the_missing_out(capsys):
    assert main(["experiment", "nosuch"]) == EXIT_USAGE
    assert "nosuch" in _err(capsys)


# -- BLAS threads --------------------------------------------------------------------------------

def _blas_threads() -> set:
    from threadpoolctl import threadpool_info

    return {i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}


def test_blas_threads_limits_the_pool_inside_and_restores_it_after():
    before = _blas_threads()
    with resources.blas_threads(1, environ={}):
        assert _blas_threads() == {1}
    assert _blas_threads() == before


def test_blas_threads_obeys_a_variable_the_user_set_and_none():
    import threadpoolctl

    with threadpoolctl.threadpool_limits(limits=2):
        with resources.blas_threads(1, environ={"OPENBLAS_NUM_THREADS": "2"}):
            assert _blas_threads() == {2}
        with resources.blas_threads(None, environ={}):
            assert _blas_threads() == {2}


def test_the_command_line_runs_with_one_blas_thread_by_default_and_as_told(monkeypatch):
    import threadpoolctl
    from apverify.commands import value

    seen = []
    monkeypatch.setattr(value, "run", lambda args: seen.append(_blas_threads()) or 0)
    for v in resources.BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(v, raising=False)
    with threadpoolctl.threadpool_limits(limits=2):
        assert main(["value", "ring:cells=3,k=1", "--horizon", "1"]) == 0
        assert main(["value", "ring:cells=3,k=1", "--horizon", "1", "--blas-threads", "2"]) == 0
        monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
        assert main(["value", "ring:cells=3,k=1", "--horizon", "1"]) == 0              # the environment wins over the default
        assert main(["value", "ring:cells=3,k=1", "--horizon", "1", "--blas-threads", "1"]) == 0   # an explicit option over both
    assert seen == [{1}, {2}, {2}, {1}]
    assert main(["value", "ring:cells=3,k=1", "--horizon", "1", "--blas-threads", "0"]) == EXIT_USAGE
