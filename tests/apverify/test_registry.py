"""apverify/registry.py: entry-point discovery, registration by hand, and the errors that name the
known entries."""

from __future__ import annotations

import pytest

from apverify import registry
from apverify.errors import UsageError


def test_the_distribution_registers_its_solvers_checks_and_policies():
    assert {"tree", "exact-vi", "pbvi"} <= set(registry.available("solver"))
    assert "thm5-submodular" in registry.available("check")
    tree = registry.get("solver", "tree")
    assert tree.__name__ == "TreeSolver" and tree.name == "tree"
    claim = registry.load_claim("thm5-submodular")
    assert not isinstance(claim, type) and claim.id == "thm5-submodular"


def test_register_adds_and_overrides_without_an_entry_point(monkeypatch):
    monkeypatch.setattr(registry, "_extra", {k: {} for k in registry.GROUPS})
    sentinel = object()
    registry.register("solver", "my-solver", sentinel)
    assert registry.get("solver", "my-solver") is sentinel and "my-solver" in registry.available("solver")
    registry.register("solver", "tree", sentinel)                 # overrides the entry point
    assert registry.get("solver", "tree") is sentinel
    assert registry.load_all("solver")["my-solver"] is sentinel


def test_unknown_names_and_kinds():
    with pytest.raises(UsageError, match=r"unknown solver 'nope'; known: .*tree"):
        registry.get("solver", "nope")
    with pytest.raises(UsageError, match="unknown check"):
        registry.load_claim("no-such-claim")
    with pytest.raises(ValueError, match="registry kind"):
        registry.available("gizmo")
    with pytest.raises(ValueError, match="registry kind"):
        registry.register("gizmo", "x", 1)
