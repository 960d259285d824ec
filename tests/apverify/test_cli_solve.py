"""Tests of ``apverify solve``, ``apverify value`` and ``apverify qtable``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from apverify import registry
from apverify.cli import main
from apverify.results import SolveResult

PEERS = Path(__file__).resolve().parents[1] / "data" / "peer-models"
TIGER = str(PEERS / "tiger.95.POMDP")


def _json(capsys, argv, code=0):
    assert main(argv) == code
    out = capsys.readouterr().out
    return json.loads(out)


def test_solve_exact_vi_on_tiger(capsys, tmp_path):
    out = tmp_path / "tiger.json"
    d = _json(capsys, ["solve", TIGER, "--solver", "exact-vi", "--horizon", "3", "--json", "--out", str(out)])
    assert d["solver"] == "exact-vi" and d["horizon"] == 3
    assert d["values"][:2] == [0.0, -1.0] and d["value"] == pytest.approx(2.3098)
    assert d["vectors"] == [1, 3, 5, 9] and d["params"]["terminal"] == "zero"
    saved = json.loads(out.read_text())
    assert saved["format"] == "apverify/solve-result@1"
    assert [len(p["vectors"]) for p in saved["policies"]] == [1, 3, 5, 9]
    assert saved["policies"][1]["actions"].count(0) == 1          # one 'listen' vector at t = 1
    assert saved["stats"]["vectors"] == [1, 3, 5, 9]


def test_solve_tree_text_and_greedy(capsys, tmp_path):
    assert main(["solve", "ring:cells=4,k=2", "--solver", "tree", "--horizon", "2"]) == 0
    text = capsys.readouterr().out
    assert "solver      tree" in text and "terminal    rho" in text
    opt = _json(capsys, ["solve", "ring:cells=4,k=2", "--solver", "tree", "--horizon", "2", "--json"])
    gre = _json(capsys, ["solve", "ring:cells=4,k=2", "--solver", "tree", "--horizon", "2", "--json",
                         "--maximizer", "greedy"])
    assert gre["params"]["maximizer"] == "greedy" and gre["value"] <= opt["value"] + 1e-12
    out = tmp_path / "ring.json"
    assert main(["solve", "ring:cells=3,k=1", "--solver", "tree", "--horizon", "1", "--out", str(out)]) == 0
    saved = json.loads(out.read_text())
    assert saved["policies"] == [] and saved["values"][1] == pytest.approx(-1.8499836206, abs=1e-9)
    assert saved["tables"]["V*"]["kind"] == "values"


def test_solve_terminal_option(capsys):
    rho = _json(capsys, ["solve", "ring:cells=3,k=1", "--solver", "tree", "--horizon", "1", "--json"])
    zero = _json(capsys, ["solve", "ring:cells=3,k=1", "--solver", "tree", "--horizon", "1", "--json",
                          "--terminal", "zero"])
    assert zero["value"] == pytest.approx(-math.log(3)) and rho["value"] < zero["value"]


@pytest.mark.parametrize("argv, message", [
    (["solve", TIGER, "--solver", "nope", "--horizon", "2"], "unknown solver 'nope'"),
    (["solve", "ring:cells=3,k=1", "--solver", "exact-vi", "--horizon", "2"], "tangent"),
    (["solve", TIGER, "--solver", "tree", "--horizon", "2", "--maximizer", "lazy"], "--maximizer"),
    (["solve", TIGER, "--solver", "tree", "--horizon", "-1"], "--horizon"),
    (["solve", TIGER, "--solver", "tree"], "--horizon"),
    (["value", TIGER, "--horizon", "1", "--belief", "0.5,0.4"], "--belief"),
    (["qtable", TIGER, "--horizon", "0"], "H >= 1"),
])
def test_bad_input_exits_2_with_one_line(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]          # progress lines may come first
    assert last.startswith("apverify: error:") and message in last and "Traceback" not in err


def test_value_command(capsys):
    d = _json(capsys, ["value", TIGER, "--horizon", "1", "--json"])
    assert d["value"] == -1.0 and d["solver"] == "tree" and d["terminal"] == "zero"
    d = _json(capsys, ["value", TIGER, "--horizon", "1", "--belief", "1,0", "--json"])
    assert d["value"] == 10.0                                       # certain: open the other door
    d = _json(capsys, ["value", TIGER, "--horizon", "2", "--solver", "exact-vi", "--json"])
    assert d["value"] == pytest.approx(-1.95)
    assert main(["value", TIGER, "--horizon", "1"]) == 0
    assert capsys.readouterr().out.strip() == "value -1"


def test_qtable_command(capsys):
    d = _json(capsys, ["qtable", "ring:cells=3,k=1", "--horizon", "1", "--json"])
    rows = {tuple(r["subset"]): r for r in d["subsets"]}
    assert len(rows) == 8 and d["elements"] == ["cam0", "cam1", "cam2"]
    assert rows[("cam0",)]["q"] == pytest.approx(-1.8499836206, abs=1e-9)
    assert rows[()]["q"] == pytest.approx(-1.99 * math.log(3), abs=1e-9)
    assert rows[("cam0", "cam1")]["feasible"] is False and rows[("cam2",)]["feasible"] is True
    gain = rows[()]["gains"]["cam1"]
    assert gain == pytest.approx(rows[("cam1",)]["q"] - rows[()]["q"])
    assert set(rows[("cam0", "cam1", "cam2")]["gains"]) == set()
    assert d["best_feasible"] == {"subset": ["cam0"], "q": pytest.approx(-1.8499836206, abs=1e-9)}
    g = _json(capsys, ["qtable", "ring:cells=4,k=2", "--horizon", "2", "--kind", "greedy", "--json"])
    assert g["kind"] == "greedy" and len(g["subsets"]) == 16
    assert main(["qtable", TIGER, "--horizon", "1"]) == 0
    text = capsys.readouterr().out
    assert "best feasible: listen" in text


class _PluginSolver:
    """A user's solver: plain keyword parameters, translated from --beliefs, --seed, --maximizer."""

    name = "plugin"
    seen = {}

    def __init__(self, horizon, beliefs=None, seed=None, maximizer="exhaustive"):
        self.horizon, self.beliefs, self.seed = horizon, beliefs, seed
        type(self).seen = {"beliefs": beliefs, "seed": seed, "maximizer": maximizer}

    def solve(self, model):
        return SolveResult(self.name, {"horizon": self.horizon, "terminal": "zero"},
                           value_fn=lambda b, t: 42.0 + t, seed=self.seed)


class _PlainSolver:
    """A solver without a maximizer: built from the constructor's keyword arguments."""

    def __init__(self, horizon, seed=0):
        self.horizon, self.seed = horizon, seed

    def solve(self, model):
        return SolveResult("plain", {"horizon": self.horizon}, value_fn=lambda b, t: float(self.seed), seed=self.seed)


def test_solvers_plug_in_through_the_registry(capsys):
    registry.register("solver", "plugin", _PluginSolver)
    registry.register("solver", "plain", _PlainSolver)
    d = _json(capsys, ["solve", TIGER, "--solver", "plugin", "--horizon", "2", "--beliefs", "7", "--seed", "3",
                       "--maximizer", "lazy", "--json"])
    assert _PluginSolver.seen == {"beliefs": 7, "seed": 3, "maximizer": "lazy"}   # a count, not a string
    assert d["value"] == 44.0 and d["seed"] == 3
    d = _json(capsys, ["value", TIGER, "--solver", "plain", "--horizon", "1", "--seed", "5", "--json"])
    assert d["value"] == 5.0
