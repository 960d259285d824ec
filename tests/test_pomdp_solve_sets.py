"""benchmarks/pomdp_solve_sets.py: its independent LP, exact margins, set difference and LP audit.

The audit's verdicts are checked against hand-derived cases; the instrumentation is checked to
apply to a pomdp-solve source tree when one is on the machine; the end-to-end run (slow) needs a
pomdp-solve source tree and is skipped otherwise.
"""

from __future__ import annotations

import importlib.util
import os
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _load():
    spec = importlib.util.spec_from_file_location("bench_pomdp_solve_sets", ROOT / "benchmarks" / "pomdp_solve_sets.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


sets = _load()


def _source() -> Path | None:
    for cand in (os.environ.get("POMDP_SOLVE_SRC"), "/work/cache/pomdp-solve-src"):
        if cand and (Path(cand) / "src" / "region.c").exists():
            return Path(cand)
    return None


def test_region_delta_hand_derived():
    # two states: 1.2 − 2·max(b0, b1) is largest at b = (½, ½): δ = 0.2
    d, b = sets.region_delta([1.2, 1.2], [[2.0, 0.0], [0.0, 2.0]])
    assert d == pytest.approx(0.2, abs=1e-12)
    assert b == pytest.approx([0.5, 0.5], abs=1e-9)
    # three states against the corners' indicators: ½ − max_i b_i, largest at the centre: 1/6
    d, b = sets.region_delta([0.5] * 3, np.eye(3))
    assert d == pytest.approx(1 / 6, abs=1e-12)
    assert b == pytest.approx([1 / 3] * 3, abs=1e-9)
    # dominated: δ < 0 (the vector is below the other everywhere)
    d, _ = sets.region_delta([0.0, 0.0], [[1.0, 1.0]])
    assert d == pytest.approx(-1.0)


def test_exact_margin_is_exact_on_the_floats():
    m = sets.exact_margin([1.2, 1.2], [[2.0, 0.0], [0.0, 2.0]], [0.5, 0.5])
    assert m == Fraction(1.2) - 1                      # 1.2 as the double it is, not 6/5
    assert sets.exact_margin([0.1, 0.0], [[0.0, 0.0]], [1.0, 0.0]) == Fraction(0.1)


def test_region_delta_agrees_with_apverify_prune():
    from solvers.prune import find_witness
    rng = np.random.default_rng(7)
    for trial in range(20):
        S = int(rng.integers(2, 6))
        Q = rng.normal(size=(int(rng.integers(1, 12)), S))
        alpha = rng.normal(size=S) + 0.3
        d, b = sets.region_delta(alpha, Q)
        wb, margin = find_witness(alpha, Q, epsilon=1e-9)
        if d > 1e-7:
            assert wb is not None and margin == pytest.approx(d, abs=1e-8)
        elif d < -1e-7:
            assert wb is None


def test_set_difference_and_its_negative_control():
    A = np.array([[0.0, 1.0], [1.0, 0.0], [0.5, 0.5]])
    B = A[[2, 0, 1]] + 1e-9                            # the same set, reordered, within tol
    a, b = sets.set_difference(A, B)
    assert a.size == 0 and b.size == 0
    B2 = B.copy()
    B2[0, 0] += 1e-5                                   # one vector moved: found on both sides
    a, b = sets.set_difference(A, B2)
    assert a.tolist() == [2] and b.tolist() == [0]


def _log(tmp_path, records):
    lines = []
    for rec in records:
        ep, stage, st, lpstat, fk, kept, obj, alpha, lst = rec
        head = [ep, stage, 0, 1, st, lpstat, fk, 500 if fk else 10, len(lst), 0, int(kept)]
        lines.append("S " + " ".join(map(str, head)) + f" {obj!r} " + " ".join(map(repr, alpha)))
        if not kept:
            lines += ["L " + " ".join(map(repr, q)) for q in lst]
    p = tmp_path / "lp.log"
    p.write_text("\n".join(lines) + "\n")
    return p


def test_audit_classifies_drops_by_cause(tmp_path):
    Q = [[2.0, 0.0], [0.0, 2.0]]
    path = _log(tmp_path, [
        (1, 2, 0, 0, 0, True, 0.2, [1.2, 1.2], Q),          # kept
        (1, 2, 1, 4, 1, False, 0.0, [1.2, 1.2], Q),         # useful (δ 0.2), ended by the iteration cap
        (1, 3, 0, 0, 0, False, 0.0, [1.0 + 1e-7, 1.0 + 1e-7], Q),   # useful (δ 1e-7), OPTIMAL with 0
        (2, 3, 1, 2, 0, False, 0.0, [0.5, 0.5], Q),         # dominated (δ −0.5): a correct drop
    ])
    recs = sets.parse_lp_log(path)
    assert [r["kept"] for r in recs] == [True, False, False, False]
    assert len(recs[1]["list"]) == 2 and recs[0]["list"] == []
    a = sets.audit(recs)
    assert a["kept"] == 1 and a["dropped_correctly"] == 1
    (cap,) = a["dropped_iteration_cap"]
    assert cap["exact_delta"] == pytest.approx(0.2) and cap["epoch"] == 1
    (tol,) = a["dropped_optimal_below_epsilon"]
    assert tol["exact_delta"] == pytest.approx(1e-7, rel=1e-5) and tol["stage"] == 3
    assert a["dropped_other_failure"] == []
    # a kept LP whose objective (0.2) is above every OPTIMAL drop: none below it
    assert a["kept_objectives_below_largest_tolerance_drop"] == 0


def test_audit_negative_control_margin_at_epsilon_is_a_correct_drop(tmp_path):
    # δ = 5e-10 ≤ ε = 1e-9: pomdp-solve is right to drop it, the audit must not flag it
    path = _log(tmp_path, [(1, 2, 0, 0, 0, False, 0.0, [1.0 + 5e-10, 1.0 + 5e-10], [[2.0, 0.0], [0.0, 2.0]])])
    a = sets.audit(sets.parse_lp_log(path))
    assert a["dropped_correctly"] == 1 and a["dropped_optimal_below_epsilon"] == []


@pytest.mark.skipif(_source() is None, reason="no pomdp-solve source tree on this machine")
def test_instrumentation_anchors_each_occur_once():
    src = _source() / "src"
    for rel, edits in sets.EDITS.items():
        text = (src / rel).read_text(errors="surrogateescape")
        for anchor, _ in edits:
            assert text.count(anchor) == 1, (rel, anchor[:50])


@pytest.mark.slow
@pytest.mark.skipif(_source() is None, reason="no pomdp-solve source tree on this machine")
def test_oracle_pomdp_solve_reaches_apverifys_set_on_tiger(tmp_path, capsys):
    out = tmp_path / "s.json"
    assert sets.main(["--source", str(_source()), "--cache", str(tmp_path / "cache"), "--cases", "tiger.95:6",
                      "--out", str(out)]) == 0
    import json
    (row,) = json.loads(out.read_text())["cases"]
    assert row["oracle_everywhere"]["only_apverify"] == 0 and row["oracle_everywhere"]["only_pomdp_solve"] == 0
    assert row["oracle_everywhere"]["epochs"] == row["apverify"]["epochs"]
    assert row["stock"]["epochs"] == row["apverify"]["epochs"]      # tiger's sets are exact (issue 15 note)
