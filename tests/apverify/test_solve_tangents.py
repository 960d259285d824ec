"""`apverify solve --tangents`: every solver sees the same PWLC reward and agrees."""

import json

import pytest

from apverify.cli import main


def value(capsys, *argv):
    assert main(["solve", "ring:cells=3,k=1", "--horizon", "2", "--tangents", "per-state:2", "--json", *argv]) == 0
    return json.loads(capsys.readouterr().out)["value"]


def test_tree_exact_vi_and_pbvi_agree_on_the_tangent_model(capsys):
    tree = value(capsys, "--solver", "tree")
    assert value(capsys, "--solver", "exact-vi") == pytest.approx(tree, abs=1e-9)
    # B = every reachable belief of depth < h makes PBVI exact (issue 5's differential test)
    assert value(capsys, "--solver", "pbvi", "--beliefs", "200") == pytest.approx(tree, abs=1e-9)
    # and the tangent model is not the entropy model
    assert main(["solve", "ring:cells=3,k=1", "--horizon", "2", "--solver", "tree", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["value"] != pytest.approx(tree, abs=1e-3)


def test_bad_tangent_spec_is_a_usage_error(capsys):
    assert main(["solve", "ring:cells=3,k=1", "--horizon", "1", "--solver", "tree", "--tangents", "x"]) == 2
    assert "per-state:K" in capsys.readouterr().err
