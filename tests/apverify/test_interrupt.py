"""A Ctrl-C during a horizon-by-horizon solve keeps the horizons completed (no lost work).

The interrupt is injected into the solver's own horizon step (the third backup raises
KeyboardInterrupt), so the test does not depend on signal timing."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import solvers.exact_vi as exact_vi
from apverify.cli import main
from apverify.errors import Interrupted
from apverify.io import load_model
from apverify.testing import tiger

TIGER = str(Path(__file__).resolve().parents[1] / "data" / "peer-models" / "tiger.95.POMDP")


def _interrupt_at(monkeypatch, module, name, call: int):
    real = getattr(module, name)
    calls = {"n": 0}

    def step(*a, **k):
        calls["n"] += 1
        if calls["n"] == call:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(module, name, step)


def _tiger():
    return tiger()


def test_exact_vi_interrupted_keeps_the_completed_horizons(monkeypatch):
    m = _tiger()
    full = exact_vi.ExactVISolver(horizon=2).solve(m)
    _interrupt_at(monkeypatch, exact_vi, "backup", 3)         # during horizon 3 of 5
    with pytest.raises(Interrupted) as info:
        exact_vi.ExactVISolver(horizon=5).solve(m)
    assert isinstance(info.value, KeyboardInterrupt)          # code that knows nothing of it still stops
    part = info.value.partial
    assert info.value.requested == 5 and part.horizon == 2 and len(part.policies) == 3
    assert part.stats["interrupted"] and len(part.stats["vectors"]) == 3
    assert part.params["requested_horizon"] == 5
    for t in range(3):
        np.testing.assert_array_equal(part.policies[t].vectors, full.policies[t].vectors)


def test_an_interrupt_before_any_horizon_is_a_plain_keyboard_interrupt(monkeypatch):
    monkeypatch.setattr(exact_vi, "compile_model", lambda *a, **k: (_ for _ in ()).throw(KeyboardInterrupt))
    with pytest.raises(KeyboardInterrupt) as info:
        exact_vi.ExactVISolver(horizon=3).solve(_tiger())
    assert not isinstance(info.value, Interrupted)


def test_solve_command_writes_the_completed_horizons_and_exits_130(monkeypatch, tmp_path, capsys):
    _interrupt_at(monkeypatch, exact_vi, "backup", 3)
    out = tmp_path / "r.json"
    rc = main(["solve", TIGER, "--solver", "exact-vi", "--horizon", "6", "--out", str(out)])
    assert rc == 130
    err = capsys.readouterr().err
    assert "interrupted after horizon 2 of 6" in err and str(out) in err
    data = json.loads(out.read_text())
    assert data["complete"] is False and data["requested_horizon"] == 6
    assert [p["t"] for p in data["policies"]] == [0, 1, 2] and len(data["values"]) == 3
    m = load_model(TIGER)
    ref = exact_vi.ExactVISolver(horizon=2).solve(m)
    np.testing.assert_allclose(data["values"][-1], ref.value(m.initial_belief, 2), rtol=1e-12)


def test_solve_command_without_out_says_nothing_was_written(monkeypatch, capsys):
    _interrupt_at(monkeypatch, exact_vi, "backup", 2)
    assert main(["solve", TIGER, "--solver", "exact-vi", "--horizon", "4"]) == 130
    assert "give --out FILE" in capsys.readouterr().err


def test_value_command_reports_the_last_completed_horizon(monkeypatch, capsys):
    _interrupt_at(monkeypatch, exact_vi, "backup", 3)
    assert main(["value", TIGER, "--solver", "exact-vi", "--horizon", "5"]) == 130
    err = capsys.readouterr().err
    m = load_model(TIGER)
    ref = exact_vi.ExactVISolver(horizon=2).solve(m).value(m.initial_belief, 2)
    assert "interrupted after horizon 2 of 5" in err and f"{float(ref):.12g}" in err


def test_pbvi_interrupted_keeps_the_completed_backups(monkeypatch):
    import solvers.pbvi as pbvi
    from apverify.problems import ring_tracking

    m = ring_tracking(5, 2)
    solver = pbvi.PBVISolver(horizon=5, maximizer="lazy", beliefs=30, tangents="per-state:2", seed=4)
    full = solver.solve(m)
    _interrupt_at(monkeypatch, pbvi, "pbvi_backup", 3)
    with pytest.raises(Interrupted) as info:
        solver.solve(m)
    part = info.value.partial
    assert part.horizon == 2 and info.value.requested == 5 and part.stats["interrupted"]
    assert len(part.stats["backups"]) == 2 and len(part.tables["V"].values) == 3
    for t in range(3):
        np.testing.assert_array_equal(part.policies[t].vectors, full.policies[t].vectors)
        assert part.policies[t].actions == full.policies[t].actions


def test_solve_command_keeps_pbvi_backups_on_ctrl_c(monkeypatch, tmp_path, capsys):
    import solvers.pbvi as pbvi

    _interrupt_at(monkeypatch, pbvi, "pbvi_backup", 2)
    out = tmp_path / "p.json"
    rc = main(["solve", "ring:cells=4,k=2", "--solver", "pbvi", "--maximizer", "greedy", "--beliefs", "20",
               "--horizon", "4", "--tangents", "per-state:2", "--out", str(out)])
    assert rc == 130 and "interrupted after horizon 1 of 4" in capsys.readouterr().err
    data = json.loads(out.read_text())
    assert data["complete"] is False and [p["t"] for p in data["policies"]] == [0, 1]
