"""apverify.expr: user expressions are data. A malicious ``--rho`` or JSON ``belief_reward`` runs
nothing; everything outside the whitelist is refused in one line (exit 2); huge expressions are
refused fast; and every expression the docs, notebooks and tests use means what ``sympify`` made
of it (a differential against the old parser, run here on trusted text only)."""

from __future__ import annotations

import copy
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from apverify.cli import EXIT_USAGE, main
from apverify.errors import INPUT_ERRORS
from apverify.expr import MAX_LENGTH, ExpressionError, parse_expression, shorten
from apverify.rewards import (ExpressionReward, _INDEXED_NAME, parse_reward_expression, renyi_reward,
                              tsallis_reward)

from ._bad_inputs import GOOD_AP

ROOT = Path(__file__).resolve().parents[2]


def payloads(target: Path) -> list[str]:
    """Expressions that, evaluated as Python (as ``sympify`` does), create ``target``."""
    t = str(target)
    return [
        f"__import__('pathlib').Path({t!r}).write_text('x')",
        f"__import__('os').system('touch {t}')",
        f"open({t!r}, 'w').write('x')",
        f"exec(\"open({t!r}, 'w').write('x')\")",
        f"[c for c in ().__class__.__base__.__subclasses__() if c.__name__ == 'Popen'][0](['touch', {t!r}])",
        f"(lambda: __import__('os').system('touch {t}'))()",
        f"b1 + __import__('os').system('touch {t}')",
    ]


def test_the_payloads_are_live_when_sympify_evaluates_them(tmp_path):
    """Negative control: sympy's sympify runs the first payload (so its absence below means something)."""
    target = tmp_path / "made-by-sympify"
    sp.sympify(payloads(target)[0])
    assert target.exists()


def run(*argv, cwd):
    return subprocess.run([sys.executable, "-m", "apverify", *argv], cwd=cwd, capture_output=True, text=True,
                          timeout=120)


@pytest.mark.parametrize("index", range(len(payloads(Path("x")))))
def test_a_malicious_rho_executes_nothing(tmp_path, index):
    target = tmp_path / "pwned"
    proc = run("tangents", "--states", "2", f"--rho={payloads(target)[index]}", cwd=tmp_path)
    assert not target.exists()
    assert proc.returncode == EXIT_USAGE, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("apverify: error: --rho: reward expression "), lines
    assert "INJECTED" not in proc.stdout + proc.stderr


@pytest.mark.parametrize("index", [0, 1, 6])
def test_a_malicious_json_belief_reward_executes_nothing(tmp_path, index):
    target = tmp_path / "pwned"
    model = copy.deepcopy(GOOD_AP)
    model["belief_reward"] = {"kind": "expr", "expr": payloads(target)[index], "n_states": 3}
    path = tmp_path / "evil.json"
    path.write_text(json.dumps(model))
    for command in (["info", str(path)], ["value", str(path), "--horizon", "1"]):
        proc = run(*command, cwd=tmp_path)
        assert not target.exists()
        assert proc.returncode == EXIT_USAGE, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and "evil.json" in lines[0] and "belief_reward" in lines[0], lines


# --------------------------------------------------------------------------- refusals, one line each

REFUSED = [
    ("b1.__class__", "attribute access (.__class__)"),
    ("__class__", "no dunders"),
    ("b1[0]", "subscripts"),
    ("(lambda: b1)()", "lambda"),
    ("foo(b1)", "unknown symbols ['foo']"),
    ("getattr(b1, 'x')", "unknown symbols ['getattr']"),
    ("exp(b1, evaluate=False)", "keyword arguments"),
    ("'b1'", "the literal"),
    ("b1 if b2 else b3", "if-else"),
    ("b1 < b2", "comparisons"),
    ("b1 and b2", "and/or"),
    ("[b1, b2]", "list or tuple"),
    ("{b1: b2}", "dictionaries"),
    ("b1 @ b2", "'@'"),
    ("b1 // b2", "'//'"),
    ("~b1", "'~'"),
    ("1j*b1", "complex numbers"),
    ("f'{b1}'", "strings"),
    ("(x := b1)", "assignment"),
    ("sum(b for b in [b1])", "comprehensions"),
    ("log", "without arguments"),
    ("exp(b1, b2)", "exp takes 1 argument, found 2"),
    ("Max()", "Max takes at least 1 argument, found 0"),
    ("log(b1, 2, 3)", "log takes 1 to 2 arguments, found 3"),
    ("Symbol('b1')", "unknown symbols ['Symbol']"),
    ("b1 + ", "does not parse"),
]


@pytest.mark.parametrize("text, needle", REFUSED)
def test_outside_the_grammar_is_refused_in_one_line_with_exit_2(capsys, text, needle):
    code = main(["tangents", "--states", "3", f"--rho={text}"])
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert code == EXIT_USAGE and captured.out == ""
    assert len(lines) == 1 and lines[0].startswith("apverify: error: --rho: reward expression "), lines
    assert needle in lines[0], lines[0]
    assert shorten(text) in lines[0]  # the message names the input


@pytest.mark.parametrize("text, needle", REFUSED[:8])
def test_refusals_are_usage_errors_in_the_library_too(text, needle):
    with pytest.raises(ExpressionError, match=re.escape(needle)) as info:
        ExpressionReward(text, 3)
    assert isinstance(info.value, INPUT_ERRORS) and isinstance(info.value, ValueError)  # exit 2, not 3


def test_an_expression_error_outside_a_command_s_own_handling_still_exits_2(capsys, tmp_path, monkeypatch):
    """The CLI's own net: a command that lets an ExpressionError through (no wrapping) exits 2."""
    import apverify.commands.tangents as tangents

    def unwrapped(args, n_states):
        return ExpressionReward(args.rho, n_states)

    monkeypatch.setattr(tangents, "_reward", unwrapped)
    code = main(["tangents", "--states", "2", "--rho=b1.__class__"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == EXIT_USAGE and len(err) == 1 and "attribute access" in err[0], err


HUGE = [
    ("9**9**9**9", "magnitude"),
    ("9^9^9^9", "magnitude"),
    ("2**2**2**2**2**2", "magnitude"),
    ("exp(exp(exp(100)))", "magnitude"),
    ("(10**-200)**100**2", "magnitude"),
    ("b1**(10**100)", "exponent"),
    ("b1**9**9**9", "magnitude"),
    ("1e400*b1", "magnitude"),
    ("9" * 400 + "*b1", "magnitude"),
    ("Max(exp(exp(Max(1000, 1))), b1)", "magnitude"),
    ("-" * 5000 + "b1", "does not parse"),
    ("(" * 300 + "b1" + ")" * 300, "does not parse"),
    ("max(" + ",".join(["1"] * 4500) + ")", "nodes"),
    ("b1" + "**b1" * 300, "nested deeper"),
    ("b1" + "*b1" * (MAX_LENGTH // 3), "longer than"),
    ("sum(" * 250 + "b" + ")" * 250, "nested"),
]


@pytest.mark.parametrize("text, needle", HUGE, ids=[t[:30] for t, _ in HUGE])
def test_a_huge_expression_is_refused_within_two_seconds(capsys, text, needle):
    start = time.perf_counter()
    code = main(["tangents", "--states", "3", f"--rho={text}"])
    elapsed = time.perf_counter() - start
    err = capsys.readouterr().err.strip().splitlines()
    assert code == EXIT_USAGE and len(err) == 1 and needle in err[0], err
    assert elapsed < 2.0, elapsed
    assert len(err[0]) < 400  # the input is echoed cut short, not in full


def test_an_expression_within_the_size_bounds_but_slow_to_build_is_refused_on_time():
    """100 evaluated Max of logarithms take sympy seconds (pairwise comparisons): refused at the
    build budget, not waited for."""
    text = "+".join(f"Max(log(b1+{i}), log(b2+{i}), log(b3+{i}), log(b1*b2+{i}))" for i in range(100))
    assert len(text) < MAX_LENGTH
    start = time.process_time()
    with pytest.raises(ExpressionError, match="took more than"):
        parse_reward_expression(text, 3)
    assert time.process_time() - start < 2.0   # refused within 2 s: the budget is CPU time, checked between nodes


def test_a_max_over_many_states_is_built_fast_and_means_the_max():
    import numpy as np

    start = time.perf_counter()
    rho = ExpressionReward("max(b)", 300)
    assert time.perf_counter() - start < 2.0   # sympy's evaluated Max of 300 symbols takes ~80 s
    B = np.random.default_rng(0).dirichlet(np.ones(300), 5)
    np.testing.assert_allclose(rho.value(B), B.max(axis=1))
    assert not rho.is_smooth
    small = parse_reward_expression("Max(b1, b2, b1)", 2)[0]   # few arguments: evaluated as before
    assert small == sp.Max(*parse_reward_expression("b1 + b2", 2)[1])


def test_the_bounds_do_not_refuse_ordinary_sizes():
    """Negative control of the bounds: the largest accepted neighbours of the refused inputs parse."""
    assert parse_reward_expression("b1**64 + 2**900*b2 + exp(600)*b3", 3)[0].has(sp.exp)
    flat = "+".join(f"b{i}*log(b{i})" for i in range(1, 301)) + "-" + "/".join(["b1"] * 300)
    assert parse_reward_expression(flat, 300)[0].is_Add  # long sums and products are not deep
    assert parse_reward_expression("(" * 150 + "b1" + ")" * 150, 1)[0] == sp.Symbol("b1", positive=True)
    with pytest.raises(ExpressionError, match="exponent"):
        parse_reward_expression("b1**65", 1)


def test_the_parser_takes_only_the_names_it_is_given():
    x = sp.Symbol("x")
    assert parse_expression("x^2 + pi", {"x": x}) == x ** 2 + sp.pi
    with pytest.raises(ExpressionError, match=r"unknown symbols \['y'\]"):
        parse_expression("x + y", {"x": x})
    with pytest.raises(ExpressionError, match="unknown symbols"):
        parse_expression("sum(x)", {"x": x})  # the vector functions exist only with a vector


# --------------------------------------------------------------------------- differential: old behaviour kept

def sympify_reward_expression(text: str, n_states: int):
    """The parser apverify used before (sympy's ``parse_expr``, which evaluates Python): the oracle
    of the differential test, run here on trusted text from the repository only."""
    from sympy.parsing.sympy_parser import convert_xor, parse_expr, rationalize, standard_transformations

    syms = tuple(sp.Symbol(f"b{i}", positive=True) for i in range(1, n_states + 1))
    vec = sp.Symbol("b")

    def vector_function(combine):
        def apply(*args):
            if len(args) == 1 and isinstance(args[0], (list, tuple)):
                args = tuple(args[0])
            if len(args) != 1:
                return combine(*args)
            arg = sp.sympify(args[0])
            return combine(*[arg.subs(vec, s) for s in syms])
        return apply

    local = {f"b{i}": s for i, s in enumerate(syms, 1)}
    local.update({f"b_{i}": s for i, s in enumerate(syms, 1)})
    local.update(b=vec, ln=sp.log, sum=vector_function(sp.Add), prod=vector_function(sp.Mul),
                 max=vector_function(sp.Max), min=vector_function(sp.Min))
    return parse_expr(text, local_dict=local, transformations=standard_transformations + (convert_xor, rationalize))


_QUOTED = r"""(?:"((?:[^"\\]|\\.)*)"|'((?:[^'\\]|\\.)*)')"""
_USES = [re.compile(r"(?:ExpressionReward|parse_reward_expression|symbolic_tangent|check_convexity)\(\s*" + _QUOTED),
         re.compile(r"--rho[= ]\\?[\"']?" + r"((?:[^\"'\s\\]|\\.)+)"),
         re.compile(r"\"--rho\", " + _QUOTED),
         re.compile(r"\(" + _QUOTED + r", \d, \"(?:symbolic|numeric)\"\)"),
         re.compile(r"\"--rho=((?:[^\"\\]|\\.)*)\"")]


#: Files of deliberately hostile inputs: never given to the old parser (which would run them).
HOSTILE_FILES = ("test_expr.py", "_bad_inputs.py", "test_input_messages.py")


def _trusted(text: str) -> bool:
    """Conservative: text the old parser may evaluate here without running code or towers."""
    return not re.search(r"__|import|lambda|exec|eval|open|system|['\"]|\.[A-Za-z_]|\*\*\s*\(?\s*\d+\s*\*\*", text)


def repository_expressions() -> set[str]:
    """Every literal expression passed to the expression API or ``--rho`` in the docs, notebooks,
    tests and the package itself."""
    files = [*ROOT.glob("*.md"), *ROOT.glob("docs/**/*.md"), *ROOT.glob("notebooks/*"),
             *ROOT.glob("tests/**/*.py"), *ROOT.glob("apverify/**/*.py"), *ROOT.glob("benchmarks/*.py")]
    found = set()
    for path in files:
        if path.name in HOSTILE_FILES or not path.is_file():
            continue
        text = path.read_text(errors="replace")
        for pattern in _USES:
            for m in pattern.finditer(text):
                value = next(g for g in m.groups() if g is not None).replace('\\"', '"').strip("'\"")
                if value and "{" not in value and _INDEXED_NAME.search(value) or re.search(r"\bb\b", value or ""):
                    found.add(value)
    return found


NAMED = ([tsallis_reward(3, q).text for q in (2.0, 3.0, 1.5, 0.5, 0.25, 2.5)]
         + [renyi_reward(3, q).text for q in (0.5, 0.25, 0.1, 2.0, 3.0)]
         + ["-sum(b*(1-b))", "max(b)", "sum(b*log(b))", "sum(b**(1/2))*(-1)", "b1^2 + 0.5*b_2",
            "max(b) + prod(b)", "2*b1 + 3", "b_1*ln(b_1) + b_2*ln(b_2) + b_3*ln(b_3)", "log(sum(b**2))",
            "sum(b**3) - 3*b1**2", "sum(log(b))", "min(b)", "-sum(b*log(b))", "Max(b1, b2) + Abs(b1 - b3)",
            "sqrt(b1) + exp(-b2) + pi*E*b3", "max(b1, b2, b3)", "sum([b1, b2])", "1e-3*b1 + 2.5e2*b2",
            "-(b1 - b2)^2/2", "+b1", "log(b1, 2) + sign(b1 - b2) + Heaviside(b3 - 0.5)", ".5*b1 + 1.*b2",
            # the error cases of tests/apverify/test_rewards.py and test_cli_bad_options.py
            "b1 + x", "b + 1", "b0 + b1", "sum(b", "1/0", "b1/0 + b2"])


def test_the_repository_scan_finds_the_documented_expressions():
    found = repository_expressions()
    for expected in ("b1*log(b1) + b2*log(b2) + b3*log(b3)", "-sum(b*(1-b))", "log(sum(b**2))", "b1 + y"):
        assert expected in found, sorted(found)
    assert len(found) >= 12
    assert all(_trusted(t) for t in found), [t for t in found if not _trusted(t)]
    assert not _trusted("__import__('os')") and not _trusted("9**9**9") and not _trusted("b1.__class__")


@pytest.mark.parametrize("text", sorted(repository_expressions() | set(NAMED)))
def test_the_whitelist_gives_what_sympify_gave(text):
    assert _trusted(text)   # the old parser runs Python: only on text that cannot do harm
    n = max([int(i) for i in _INDEXED_NAME.findall(text)] + [3])
    try:
        old = sympify_reward_expression(text, n)
    except Exception:  # the old parser refused it too (a test of an error message)
        with pytest.raises(ValueError):
            parse_reward_expression(text, n)
        return
    free = old.free_symbols - set(parse_reward_expression.__globals__["_state_symbols"](n)) if isinstance(
        old, sp.Expr) else {None}
    if not isinstance(old, sp.Expr) or free or old.has(sp.zoo, sp.oo, sp.nan):
        with pytest.raises(ValueError):  # refused before as well (unknown symbols, b outside, not finite)
            parse_reward_expression(text, n)
        return
    new, _ = parse_reward_expression(text, n)
    assert new == old, (text, new, old)  # structurally equal, not merely equal in value
    assert sp.srepr(new) == sp.srepr(old)


_STATE = st.sampled_from(["b1", "b2", "b_3", "b"])
_ATOM = st.one_of(_STATE, st.integers(0, 50).map(str), st.sampled_from(["0.5", "1.25", "3e-2", "pi", "E"]))
#: Exponents are atoms (no towers: the old parser would compute 50**50**50 exactly, for ever).
_EXPONENT = st.one_of(_STATE, st.integers(-4, 4).map(lambda i: f"({i})"), st.sampled_from(["0.5", "(1/3)", "2.5"]))


def _grow(inner):
    return st.one_of(
        st.tuples(inner, st.sampled_from(["+", "-", "*", "/"]), inner).map(lambda t: f"({t[0]}{t[1]}{t[2]})"),
        st.tuples(inner, st.sampled_from(["**", "^"]), _EXPONENT).map(lambda t: f"({t[0]}){t[1]}{t[2]}"),
        inner.map(lambda x: f"-({x})"),
        st.tuples(st.sampled_from(["log", "exp", "sqrt", "Abs", "abs", "ln", "sign"]), inner).map(
            lambda t: f"{t[0]}({t[1]})"),
        st.tuples(st.sampled_from(["sum", "prod", "max", "min", "Max", "Min"]), inner).map(
            lambda t: f"{t[0]}({t[1]})"),
    )


def _has_a_constant_beyond_floats(expr) -> bool:
    """Whether a numeric part of ``expr`` overflows (or underflows from non-zero) in floats."""
    import numpy as np

    for part in sp.preorder_traversal(expr):
        if part.is_number and not part.is_zero:
            with np.errstate(all="ignore"):
                value = complex(sp.lambdify([], part, "numpy")())
            if not np.isfinite(value) or not 1e-300 <= abs(value) <= 1e300:
                return True
    return False


def _old_parts(text):
    """What the old parser made of each sub-expression of ``text`` (``log(0)**0`` has ``log(0)``,
    which was ``zoo``, although the whole was 1)."""
    import ast

    source = text.replace("^", "**")
    for node in ast.walk(ast.parse(source, mode="eval")):
        if isinstance(node, ast.expr) and not isinstance(node, ast.Name):
            try:
                part = sympify_reward_expression(ast.get_source_segment(source, node), 3)
            except Exception:
                continue
            if isinstance(part, sp.Basic):
                yield part


@settings(max_examples=200, deadline=None)
@given(st.recursive(_ATOM, _grow, max_leaves=6))
def test_random_grammar_expressions_agree_with_sympify(text):
    """Property form of the differential: any expression of the grammar builds the same tree as
    sympify did, or both refuse; the one new refusal is a constant beyond float range."""
    try:
        old = sympify_reward_expression(text, 3)
        old_ok = (isinstance(old, sp.Expr) and not old.has(sp.zoo, sp.oo, -sp.oo, sp.nan)
                  and sp.Symbol("b") not in old.free_symbols)
    except Exception:
        old_ok = False
    try:
        new, _ = parse_reward_expression(text, 3)
    except ExpressionError as exc:
        if old_ok:  # refused now, accepted before: only where a part of the text was a bad constant
            parts = list(_old_parts(text))
            if "magnitude" in str(exc):
                assert any(_has_a_constant_beyond_floats(p) for p in parts), (text, exc)
            else:
                assert "not finite" in str(exc), (text, exc)
                assert any(p.has(sp.zoo, sp.oo, -sp.oo, sp.nan) for p in parts), (text, exc)
        return
    assert old_ok, text
    assert sp.srepr(new) == sp.srepr(old), text
