"""The layers point one way: proofs_checks -> solvers -> apverify (DESIGN.md §1)."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = {"apverify": {"solvers", "proofs_checks"}, "solvers": {"proofs_checks"}}


def imported_packages(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name.split(".")[0], node.lineno
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module.split(".")[0], node.lineno


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_upward_imports(package):
    bad = [f"{p.relative_to(ROOT)}:{line} imports {name}"
           for p in sorted((ROOT / package).rglob("*.py"))
           for name, line in imported_packages(p) if name in FORBIDDEN[package]]
    assert not bad, "\n".join(bad)


def test_negative_control_detects_an_upward_import(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("def f():\n    from solvers.tree import TreeSolver\n")
    assert ("solvers", 2) in list(imported_packages(f))
