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


#: The command-line modules: the only ones that may import ``apverify.commands``.
COMMAND_LAYER = ("apverify/commands/", "apverify/cli.py", "apverify/__main__.py")
#: Known imports of ``apverify.commands`` from below, each to be removed by the room named (issue 23,
#: deliverable 4: ``POSITIVE_COUNTS`` moves out of the command line); an entry may go stale, never grow.
PENDING_COMMAND_IMPORTS = {"proofs_checks/experiments/_common.py"}


def imports_of_commands(path: Path):
    """Line numbers where ``path`` imports ``apverify.commands`` (``import apverify.commands…``,
    ``from apverify.commands… import``, ``from apverify import commands``), deferred imports included."""
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            if any(a.name == "apverify.commands" or a.name.startswith("apverify.commands.") for a in node.names):
                yield node.lineno
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module == "apverify.commands" or node.module.startswith("apverify.commands."):
                yield node.lineno
            elif node.module == "apverify" and any(a.name == "commands" for a in node.names):
                yield node.lineno


def command_imports_below(root: Path, packages=PACKAGES) -> list[str]:
    """``path:line`` of every import of ``apverify.commands`` outside the command layer."""
    out = []
    for pkg in packages:
        for p in sorted((root / pkg).rglob("*.py")):
            rel = p.relative_to(root).as_posix()
            if rel.startswith(COMMAND_LAYER):
                continue
            out.extend(f"{rel}:{line}" for line in imports_of_commands(p))
    return out


def test_no_core_module_imports_the_command_line():
    bad = [x for x in command_imports_below(ROOT) if x.split(":")[0] not in PENDING_COMMAND_IMPORTS]
    assert not bad, "imports of apverify.commands below the command line: " + ", ".join(bad)


@pytest.mark.parametrize("source", ["from apverify.commands.experiment import POSITIVE_COUNTS\n",
                                    "import apverify.commands.solve\n",
                                    "def f():\n    from apverify import commands\n    return commands\n"])
def test_negative_control_a_core_import_of_the_command_line_is_found(tmp_path, source):
    pkg = tmp_path / "apverify"
    (pkg / "commands").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "commands" / "__init__.py").write_text("from apverify.kernel import compile_model\n")
    (pkg / "cli.py").write_text("from apverify import commands\n")     # the command layer may
    (pkg / "kernel.py").write_text("import numpy\n")
    assert command_imports_below(tmp_path, ("apverify",)) == []
    (pkg / "kernel.py").write_text(source)
    found = command_imports_below(tmp_path, ("apverify",))
    assert len(found) == 1 and found[0].startswith("apverify/kernel.py:")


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
