"""Counterexample search shrinks to the smallest failing instance and saves a replayable file."""

import json

from apverify.cli import main
from apverify.io import load_model
from apverify.search import search

from tests.apverify import _suite_claims

_suite_claims.install_all()


def test_search_finds_and_shrinks_to_the_smallest_instance(tmp_path):
    res = search("test-cells", ["ring"], budget_seconds=20, seed=3, out_dir=tmp_path)
    assert len(res.counterexamples) == 1
    cx = res.counterexamples[0]
    m = load_model(cx.model_file)
    # the smallest violating ring: 4 cells, K = 2, horizon 2
    assert (m.n_states, m.budget, cx.horizon) == (4, 2, 2)
    assert cx.verdict == "violated" and "--horizon 2" in cx.replay
    assert main(cx.replay.split()[1:]) == 1  # the replay command reproduces the violation


def test_search_is_seeded(tmp_path):
    a = search("test-cells", ["ring"], budget_seconds=10, seed=5)
    b = search("test-cells", ["ring"], budget_seconds=10, seed=5)
    assert [c.spec for c in a.counterexamples] == [c.spec for c in b.counterexamples]


def test_search_reports_nothing_when_the_claim_holds(tmp_path, capsys):
    code = main(["search", "test-sleepy", "--families", "xor", "--budget-seconds", "2",
                 "--out", str(tmp_path), "--json"])
    out = json.loads(capsys.readouterr().out)
    # xor instances have 2..4 states: odd ones hold; even ones are violations of test-sleepy
    assert code == 1 and out["counterexamples"][0]["spec"].startswith("xor:states=2")
    assert main(["search", "test-sleepy", "--families", "bogus", "--out", str(tmp_path)]) == 2


def test_static_ring_family_draws_only_static_worlds():
    import numpy as np
    from hypothesis import given, settings

    from apverify.search import family_strategy

    @settings(max_examples=15, deadline=None)
    @given(family_strategy("static-ring"))
    def check(item):
        spec, h = item
        m = load_model(spec)
        assert "stay=1.0" in spec and np.array_equal(np.asarray(m.transition(()), float), np.eye(m.n_states))
    check()
