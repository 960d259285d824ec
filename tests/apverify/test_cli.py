"""The apverify command: info, convert, the exit-code and output contract, bad input."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from apverify.cli import main

PEERS = Path(__file__).resolve().parents[1] / "data" / "peer-models"


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_info_ring_json(capsys):
    code, out, err = run(["info", "ring:cells=5,k=2,p=0.7", "--json"], capsys)
    assert code == 0
    d = json.loads(out)
    assert (d["states"], d["sensors"], d["budget"], d["budget_mode"]) == (5, 5, 2, "at_most")
    assert d["actions"] == 16 and d["nonempty_actions"] == 15
    assert d["conditionally_independent"] is True
    code, out, _ = run(["info", "ring:cells=5,k=2,p=0.7,mode=exactly", "--json"], capsys)
    assert json.loads(out)["actions"] == 10


def test_info_tiger_file(capsys):
    code, out, _ = run(["info", str(PEERS / "tiger.95.POMDP"), "--json"], capsys)
    d = json.loads(out)
    assert code == 0 and (d["states"], d["actions"], d["observations"], d["discount"]) == (2, 3, 2, 0.95)


def test_info_text_mentions_correlation(capsys):
    code, out, _ = run(["info", "xor"], capsys)
    assert code == 0 and "cond. indep. no" in out


def test_convert_round_trip_through_json_and_pomdp(tmp_path, capsys):
    j, p = tmp_path / "tiger.json", tmp_path / "tiger.pomdp"
    assert main(["convert", str(PEERS / "tiger.95.POMDP"), str(j)]) == 0
    assert main(["convert", str(j), str(p)]) == 0
    capsys.readouterr()
    from apverify.io import load_model
    import numpy as np
    a, b = load_model(PEERS / "tiger.95.POMDP"), load_model(p)
    assert np.array_equal(a.T, b.T) and np.array_equal(a.O, b.O) and np.array_equal(a.R, b.R)
    assert main(["convert", str(j), str(p)]) == 2  # exists, no --force
    assert "--force" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["convert", "ring:cells=3,k=1"], ["reduce", "ring:cells=3,k=1", "--to", "ir",
                                                                 "--tangents", "per-state:1"]])
def test_commands_that_write_a_file_keep_an_existing_one_unless_forced(tmp_path, capsys, argv):
    out = tmp_path / "out.json"
    out.write_text("keep me")
    assert main(argv + [str(out)]) == 2
    assert "exists; pass --force to overwrite" in capsys.readouterr().err
    assert out.read_text() == "keep me"
    assert main(argv + [str(out), "--force"]) == 0
    assert out.read_text() != "keep me"


def test_active_model_converts_to_pomdp_file(tmp_path, capsys):
    out = tmp_path / "ring.json"
    assert main(["convert", "ring:cells=3,k=1", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["format"] == "apverify/model@1" and d["kind"] == "active-perception"
    # an entropy reward has no .pomdp form
    code, _, err = run(["convert", "ring:cells=3,k=1", str(tmp_path / "r.pomdp")], capsys)
    assert code == 2 and "belief rewards" in err


MALFORMED_FILES = {
    "no_states.pomdp": "discount: 0.9\nvalues: reward\nactions: 2\nobservations: 2\n",
    "bad_values.pomdp": "discount: 0.9\nvalues: money\nstates: 2\nactions: 1\nobservations: 1\n",
    "bad_state.pomdp": ("discount: 0.9\nvalues: reward\nstates: a b\nactions: x\nobservations: o\n"
                        "T: x : c : a 1.0\n"),
    "short_row.pomdp": ("discount: 0.9\nvalues: reward\nstates: 2\nactions: 1\nobservations: 1\n"
                        "T: 0 : 0\n1.0\nT: 0 : 1\n0.0 1.0\nO: 0\nuniform\n"),
    "junk.pomdp": "discount: 0.9\nvalues: reward\nstates: 2\nactions: 1\nobservations: 1\n@@@\n",
    "not_json.json": "{\"format\": ",
    "wrong_format.json": json.dumps({"format": "apverify/model@9", "kind": "pomdp"}),
    "schema.json": json.dumps({"format": "apverify/model@1", "kind": "pomdp", "discount": 0.9}),
    "model.txt": "whatever",
}

MALFORMED_CALLS = [
    (["info"], "required"),
    (["frobnicate"], "invalid choice"),
    (["info", "ring:cells=0"], "cells"),
    (["info", "ring:cels=5"], "unknown key"),
    (["info", "ring:cells=five"], "expects a int"),
    (["info", "ring:k=9"], "budget"),
    (["info", "ring:p=1.5"], "probability"),
    (["info", "ring:mode=some"], "budget_mode"),
    (["info", "nosuchgen:x=1"], "neither a model file nor a generator spec"),
    (["info", "missing.pomdp"], "no such model file"),
    (["info", "random:states=3,concentration=-1"], "concentration"),
]


@pytest.mark.parametrize("name", sorted(MALFORMED_FILES))
def test_malformed_files_exit_2_with_a_one_line_message(name, tmp_path, capsys):
    path = tmp_path / name
    path.write_text(MALFORMED_FILES[name])
    code, out, err = run(["info", str(path)], capsys)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("apverify: error:") and "Traceback" not in err
    if name.endswith(".pomdp"):
        assert name in lines[0]


@pytest.mark.parametrize("argv,needle", MALFORMED_CALLS)
def test_malformed_calls_exit_2_with_a_one_line_message(argv, needle, capsys):
    code, out, err = run(argv, capsys)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], err


def test_console_script_exit_code_and_no_traceback(tmp_path):
    exe = Path(sys.executable).with_name("apverify")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "apverify.cli"]
    bad = subprocess.run(cmd + ["info", "ring:cells=0"], capture_output=True, text=True)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    ok = subprocess.run(cmd + ["info", "ring", "--json"], capture_output=True, text=True)
    assert ok.returncode == 0 and json.loads(ok.stdout)["states"] == 5


def test_check_list_names_every_registered_claim(capsys):
    from apverify import registry
    assert main(["check", "--list"]) == 0
    out = capsys.readouterr().out
    assert {line.split()[0] for line in out.splitlines()} == set(registry.available("check"))


def test_help_and_version_return_zero(capsys):
    assert main(["--version"]) == 0 and "apverify" in capsys.readouterr().out
    assert main(["info", "--help"]) == 0 and "MODEL" in capsys.readouterr().out
