"""The layers point one way: proofs_checks -> solvers -> apverify (DESIGN.md §1), and no module
imports itself through others: the import graph of the three packages has no cycle (an import
deferred into a function counts: it only hides the cycle from the interpreter).

The command line is a plug-in layer on top (DESIGN.md §1: "the core never imports them"): no module
outside ``apverify/commands/`` and ``apverify/cli.py`` (the command itself, which finds the
subcommands) imports ``apverify.commands`` — not the core, not the solvers, not the checks."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("apverify", "solvers", "proofs_checks")
FORBIDDEN = {"apverify": {"solvers", "proofs_checks"}, "solvers": {"proofs_checks"}}
#: Cycles tolerated for now (none: the backup kernel's cycle went with issue 13 item 4).
PENDING: set = set()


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


# -- import cycles ------------------------------------------------------------------------------------

def module_files(root: Path, packages=PACKAGES) -> dict[str, Path]:
    out = {}
    for pkg in packages:
        for p in (root / pkg).rglob("*.py"):
            parts = list(p.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = p
    return out


def import_graph(root: Path, packages=PACKAGES) -> dict[str, set[str]]:
    """Module → the modules of ``packages`` it imports anywhere in its body (``from pkg import mod``
    is an edge to ``pkg.mod`` when that is a module, else to ``pkg``)."""
    mods = module_files(root, packages)

    def resolve(name):
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    graph = {}
    for m, p in mods.items():
        package = m if p.name == "__init__.py" else m.rpartition(".")[0]
        deps = set()
        for node in ast.walk(ast.parse(p.read_text(), filename=str(p))):
            if isinstance(node, ast.Import):
                deps.update(r for a in node.names if (r := resolve(a.name)))
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    head = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(head + ([base] if base else []))
                for a in node.names:
                    full = f"{base}.{a.name}"
                    r = full if full in mods else resolve(base)
                    if r:
                        deps.add(r)
        deps.discard(m)
        graph[m] = deps
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def test_no_import_cycles():
    found = [c for c in cycles(import_graph(ROOT)) if frozenset(c) not in PENDING]
    assert not found, "import cycles: " + "; ".join(" <-> ".join(c) for c in found)


def test_negative_control_a_deferred_import_cycle_is_found(tmp_path):
    pkg = tmp_path / "apverify"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from apverify.b import g\n\ndef f():\n    return g()\n")
    (pkg / "b.py").write_text("def g():\n    from apverify import a   # deferred, still a cycle\n    return a\n")
    (pkg / "c.py").write_text("from . import a\n")
    graph = import_graph(tmp_path, ("apverify",))
    assert graph["apverify.c"] == {"apverify.a"}
    assert cycles(graph) == [["apverify.a", "apverify.b"]]
    (pkg / "b.py").write_text("def g():\n    return 1\n")
    assert cycles(import_graph(tmp_path, ("apverify",))) == []


# -- the command line is a leaf -------------------------------------------------------------------------

#: The command line's own modules, the only ones that may import ``apverify.commands`` (the core, the
#: solvers and the checks take their constants from core modules such as ``apverify.conventions``).
COMMAND_LINE = ("apverify/cli.py", "apverify/__main__.py", "apverify/commands/")


def commands_imports(path: Path):
    """(line, what) of every import of ``apverify.commands`` in ``path`` (deferred ones included)."""
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name == "apverify.commands" or a.name.startswith("apverify.commands."):
                    yield node.lineno, a.name
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module == "apverify.commands" or node.module.startswith("apverify.commands."):
                yield node.lineno, node.module
            elif node.module == "apverify" and any(a.name == "commands" for a in node.names):
                yield node.lineno, "apverify.commands"


def test_only_the_command_line_imports_commands():
    bad = [f"{rel}:{line} imports {what}"
           for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))
           if not (rel := p.relative_to(ROOT).as_posix()).startswith(COMMAND_LINE)
           for line, what in commands_imports(p)]
    assert not bad, "\n".join(bad)


def test_negative_control_detects_a_commands_import(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("from apverify.commands.experiment import POSITIVE_COUNTS\n"
                 "def g():\n    from apverify import commands\n    import apverify.commands.check\n")
    assert list(commands_imports(f)) == [(1, "apverify.commands.experiment"), (3, "apverify.commands"),
                                         (4, "apverify.commands.check")]


# -- solvers read the compiled model, never a model's type (issue 23) ---------------------------------

#: Modules whose classes are concrete model types (models, views, variants).
MODEL_MODULES = ("apverify/model.py", "apverify/frameworks.py", "apverify/dynamics_view.py", "apverify/variants.py")


def model_type_names(root: Path = ROOT) -> set[str]:
    names = set()
    for rel in MODEL_MODULES:
        tree = ast.parse((root / rel).read_text())
        names.update(n.name for n in tree.body if isinstance(n, ast.ClassDef) and not n.name.endswith("Error"))
    return names - {"Model"}            # the protocol is an interface, not a type


def isinstance_on_model_types(path: Path, names: set[str]):
    """``(line, name)`` of every ``isinstance(x, T)`` / ``issubclass`` whose T (or a tuple member) is in ``names``."""
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) in ("isinstance", "issubclass") \
                and len(node.args) == 2:
            arg = node.args[1]
            for t in (arg.elts if isinstance(arg, ast.Tuple) else [arg]):
                name = t.id if isinstance(t, ast.Name) else t.attr if isinstance(t, ast.Attribute) else None
                if name in names:
                    yield node.lineno, name


def test_solvers_never_test_a_models_type():
    names = model_type_names()
    assert {"POMDP", "ActivePerceptionPOMDP", "RhoPOMDP", "POMDPIR", "MultiPersonModel"} <= names
    bad = [f"{p.relative_to(ROOT)}:{line} isinstance(…, {name})"
           for p in sorted((ROOT / "solvers").rglob("*.py")) for line, name in isinstance_on_model_types(p, names)]
    assert not bad, "read the kernel (apverify.kernel) instead: " + ", ".join(bad)


def test_negative_control_an_isinstance_on_a_model_type_is_found(tmp_path):
    f = tmp_path / "s.py"
    f.write_text("import apverify.frameworks as fw\n"
                 "def f(m):\n    return isinstance(m, (int, ActivePerceptionPOMDP)) or isinstance(m, fw.POMDPIR)\n"
                 "def g(m):\n    return isinstance(m, Model)\n")
    assert sorted(isinstance_on_model_types(f, model_type_names())) == [(3, "ActivePerceptionPOMDP"), (3, "POMDPIR")]
