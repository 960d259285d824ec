"""The one parser of user-written expressions: a string is data, never evaluated.

Every expression a user writes (``apverify tangents --rho``, a JSON ``belief_reward`` of kind
``expr``, :class:`~apverify.rewards.ExpressionReward` from a string) is read here. The text is
parsed by :func:`ast.parse` (``mode="eval"``, which only builds a syntax tree) and the tree is
walked against a whitelist; the sympy expression is built node by node from that walk. Nothing
calls ``eval``, ``sympify`` or ``parse_expr`` on the text (sympy's own documentation warns that
they evaluate Python).

Grammar (everything else is refused in one line naming the input and what is not allowed):

- names given by the caller (the state symbols ``b1..bn``, ``b_1..b_n``), the constants ``pi``
  and ``E``, and the vector ``b`` inside a vector function;
- integer and decimal literals (``0.5`` is read as the exact rational 1/2, ``1e-3`` as 1/1000);
- ``+ - * /``, powers ``**`` and ``^`` (the same operator), unary ``-`` and ``+``, parentheses;
- calls of the functions in :data:`FUNCTIONS` by name, with positional arguments;
- the vector functions ``sum``, ``prod``, ``max``, ``min``: ``sum(f(b))`` is Σ_s f(b_s),
  ``max(b)`` is max_s b_s; with several arguments (or one list) they combine those.

No attributes, subscripts, keywords, strings, lambdas, comparisons or comprehensions. Sizes are
bounded before any sympy work: :data:`MAX_LENGTH` characters, :data:`MAX_NODES` syntax nodes,
:data:`MAX_DEPTH` levels of nesting. Every constant built from numbers is followed in floating
point as it is built, and refused once its magnitude passes :data:`MAX_CONSTANT` (so
``9**9**9**9`` is refused at its second power, in microseconds); a numeric exponent of an
expression in the states is at most :data:`MAX_EXPONENT` in magnitude. Building is bounded in
time too: ``Max``/``Min`` of more than :data:`MAX_EVALUATED_EXTREMA` arguments are left
unevaluated (sympy compares every pair), and a build that passes :data:`MAX_BUILD_SECONDS` is
refused.
"""

from __future__ import annotations

import ast
import cmath
import math
import time
from decimal import Decimal, InvalidOperation
from fractions import Fraction

__all__ = ["ExpressionError", "FUNCTIONS", "CONSTANTS", "VECTOR_FUNCTIONS", "MAX_LENGTH", "MAX_NODES",
           "MAX_DEPTH", "MAX_CONSTANT", "MAX_RATIONAL_BITS", "MAX_EXPONENT", "MAX_EVALUATED_EXTREMA",
           "MAX_BUILD_SECONDS", "parse_expression", "shorten"]

#: Longest expression text accepted (characters).
MAX_LENGTH = 10_000
#: Most syntax-tree nodes accepted (``b1*log(b1)`` has 5: a product, a call and three names).
MAX_NODES = 4_000
#: Deepest nesting of the syntax tree accepted.
MAX_DEPTH = 200
#: Largest magnitude of a constant built from numbers (a literal, ``2**900``, ``exp(600)``).
MAX_CONSTANT = 1e300
#: Most bits of the numerator or denominator of an exact constant (about 1/MAX_CONSTANT..MAX_CONSTANT).
MAX_RATIONAL_BITS = 1000
#: Largest magnitude of a numeric exponent of an expression in the states (``b1**64``).
MAX_EXPONENT = 64
#: Max/Min with more arguments than this are built unevaluated (sympy compares every pair of
#: arguments, seconds for a few dozen logarithms); exact duplicates are still dropped.
MAX_EVALUATED_EXTREMA = 8
#: CPU-time budget of building one expression (seconds): checked between nodes, so a text within
#: the size bounds whose sympy simplifications add up is refused, not waited for (CPU time, so that
#: a loaded machine does not refuse what an idle one accepts: the largest accepted inputs of the
#: tests take 0.4–0.9 s).
MAX_BUILD_SECONDS = 1.5
#: Characters of the input echoed in a message.
ECHO = 60


class ExpressionError(ValueError):
    """An expression that is not in the grammar of :mod:`apverify.expr`: a bad input, one of
    :data:`apverify.errors.INPUT_ERRORS` (exit 2). This module imports nothing of apverify, so
    that the model layer can use it without an import cycle."""


def shorten(text, limit: int = ECHO) -> str:
    """``repr(text)``, cut to about ``limit`` characters (with the full length) for a message."""
    text = str(text)
    if len(text) <= limit:
        return repr(text)
    return f"{text[:limit]!r}... ({len(text)} characters)"


def _functions():
    import sympy as sp

    def log(x, base=None):
        return sp.log(x) if base is None else sp.log(x, base)

    return {
        # name: (sympy function, fewest arguments, most arguments (None: any), shadow in floats)
        "log": (log, 1, 2, lambda x, base=None: cmath.log(x) if base is None else cmath.log(x) / cmath.log(base)),
        "ln": (sp.log, 1, 1, cmath.log),
        "exp": (sp.exp, 1, 1, cmath.exp),
        "sqrt": (sp.sqrt, 1, 1, cmath.sqrt),
        "Abs": (sp.Abs, 1, 1, abs),
        "abs": (sp.Abs, 1, 1, abs),
        "sign": (sp.sign, 1, 1, lambda x: 0j if x == 0 else x / abs(x)),
        "Heaviside": (sp.Heaviside, 1, 2, lambda x, h0=0.5: _real_step(x, h0)),
        "Max": (sp.Max, 1, None, lambda *xs: max(_real(x) for x in xs)),
        "Min": (sp.Min, 1, None, lambda *xs: min(_real(x) for x in xs)),
    }


def _real(x: complex) -> float:
    if x.imag != 0:
        raise ValueError("not real")
    return x.real


def _real_step(x: complex, h0: complex) -> complex:
    x = _real(x)
    return complex(1.0 if x > 0 else 0.0 if x < 0 else h0)


#: Functions an expression may call, by name (each is one sympy function; ``ln`` is ``log``,
#: natural; ``log(x, base)`` takes a base).
FUNCTIONS = ("log", "ln", "exp", "sqrt", "Abs", "abs", "sign", "Heaviside", "Max", "Min")
#: Vector functions: with the vector ``b`` in their one argument they range over the states.
VECTOR_FUNCTIONS = ("sum", "prod", "max", "min")
#: Named constants.
CONSTANTS = ("pi", "E")

#: Syntax nodes that are never allowed, with what the message calls them.
_REFUSED = {
    ast.Attribute: "attribute access", ast.Subscript: "subscripts", ast.Lambda: "lambda",
    ast.Compare: "comparisons", ast.BoolOp: "and/or", ast.IfExp: "if-else",
    ast.Dict: "dictionaries", ast.Set: "sets", ast.ListComp: "comprehensions",
    ast.SetComp: "comprehensions", ast.DictComp: "comprehensions", ast.GeneratorExp: "comprehensions",
    ast.JoinedStr: "strings", ast.Starred: "starred arguments", ast.NamedExpr: "assignment (:=)",
    ast.Await: "await", ast.Yield: "yield", ast.YieldFrom: "yield", ast.Slice: "slices",
}
_BINARY = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}

_SYMBOLIC = object()  # the float shadow of an expression that depends on a state


def parse_expression(text, names: dict, *, vector=None, what: str = "expression"):
    """Build the sympy expression that ``text`` denotes in the grammar above.

    Three steps, each refusing in one line: :func:`_syntax_tree` (type, size, syntax, the nodes
    and names of the grammar, :func:`_check_shape`), :func:`_check_names` (every name is known),
    then :class:`_Builder` (the sympy expression node by node, with its float shadow, the
    constant bounds and the CPU-time budget :data:`MAX_BUILD_SECONDS`), and :func:`_finished`.

    Parameters
    ----------
    text : str
        The user's expression.
    names : dict of str to sympy.Symbol
        The names the text may use (besides :data:`CONSTANTS`), e.g. ``{"b1": b1, "b_1": b1}``.
    vector : (sympy.Symbol, tuple of sympy.Symbol), optional
        The vector shorthand and its components: ``(b, (b1, ..., bn))``; the symbol may then be
        used (inside a vector function), and :data:`VECTOR_FUNCTIONS` range over the components.
    what : str
        What the message calls the text (``"reward expression"``).

    Returns
    -------
    sympy.Expr

    Raises
    ------
    ExpressionError
        One line naming the input (cut to :data:`ECHO` characters) and what is not allowed: a
        syntax error, a node or a name outside the grammar, a size above the bounds, a constant
        that is not finite.
    """
    import sympy as sp

    tree, label, source_text = _syntax_tree(text, what)
    known = dict(names)
    known.update(pi=sp.pi, E=sp.E)
    functions = _functions()
    vec, components = vector if vector is not None else (None, ())
    if vec is not None:
        known[vec.name] = vec
    _check_names(tree, label, names, known, functions, vec)
    builder = _Builder(label, source_text, known, functions, vec, components)
    try:
        expr, _ = builder.build(tree)
    except ExpressionError:
        raise
    except (TypeError, ValueError, ArithmeticError, RecursionError) as exc:  # sympy's own refusals
        detail = " ".join(str(exc).split()) or type(exc).__name__
        raise ExpressionError(f"{label}: {shorten(detail, 80)[1:-1]}") from None
    return _finished(expr, label)


def _syntax_tree(text, what: str):
    """``(tree, label, source)``: the text checked (a non-empty string within :data:`MAX_LENGTH`),
    parsed by :func:`ast.parse` (``'^'`` read as ``'**'``; nothing evaluated) and its shape checked
    (:func:`_check_shape`); ``label`` names the input in messages."""
    if not isinstance(text, str):
        raise ExpressionError(f"{what}: expected a string, found {type(text).__name__}")
    label = f"{what} {shorten(text)}"
    if not text.strip():
        raise ExpressionError(f"{what}: expected a non-empty string, found {text!r}")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"{label}: longer than {MAX_LENGTH} characters")
    source = text.replace("^", "**")  # '^' is a power, with the precedence of '**'
    try:
        tree = ast.parse(source.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"{label} does not parse: {exc.msg}") from None
    except (RecursionError, MemoryError, ValueError):
        raise ExpressionError(f"{label} does not parse: nested too deeply") from None
    _check_shape(tree, label)
    return tree, label, source.strip()


def _check_names(tree, label: str, names: dict, known: dict, functions: dict, vec) -> None:
    """Refuse a name that is neither given, a constant, a function nor (with a vector) a vector function."""
    unknown = sorted({n.id for n in ast.walk(tree) if isinstance(n, ast.Name)} - set(known) - set(functions)
                     - (set(VECTOR_FUNCTIONS) if vec is not None else set()))
    if unknown:
        raise ExpressionError(f"{label}: unknown symbols {[shorten(u, 20)[1:-1] for u in unknown[:5]]}; "
                              f"expected only {_describe(names, vec)}")


def _finished(expr, label: str):
    """The built expression, refused when it is not a finite scalar."""
    import sympy as sp

    if not isinstance(expr, sp.Expr):  # pragma: no cover - every allowed node builds an Expr
        raise ExpressionError(f"{label}: expected a scalar expression, found {type(expr).__name__}")
    if expr.has(sp.zoo, sp.oo, -sp.oo, sp.nan):
        raise ExpressionError(f"{label}: not finite (it contains a division by zero or an infinity)")
    return expr


def _shadow(fn, *values):
    """``fn`` of the float shadows ``values`` as a complex, or None (overflow, a pole, not finite)."""
    try:
        v = complex(fn(*values))
    except (OverflowError, ZeroDivisionError, ValueError, TypeError):
        return None
    return v if cmath.isfinite(v) else None


_ARITHMETIC = {"+": lambda a, b: a + b, "-": lambda a, b: a - b, "*": lambda a, b: a * b,
               "/": lambda a, b: a / b, "**": lambda a, b: a ** b}
_VECTOR_SHADOWS = {"sum": lambda *xs: sum(xs), "prod": lambda *xs: math.prod(xs),
                   "max": lambda *xs: max(_real(x) for x in xs), "min": lambda *xs: min(_real(x) for x in xs)}


class _Builder:
    """The walk of a checked syntax tree: ``build(node)`` is ``(sympy expression, float shadow or
    _SYMBOLIC)``. Every constant is followed in floating point as it is built and refused past
    :data:`MAX_CONSTANT`; the CPU-time budget :data:`MAX_BUILD_SECONDS` starts at construction and
    is checked at every node. Only whitelisted nodes build anything: the text is never evaluated."""

    def __init__(self, label: str, source_text: str, known: dict, functions: dict, vec, components):
        import sympy as sp

        self.sp = sp
        self.label, self.source_text = label, source_text
        self.known, self.functions = known, functions
        self.vec, self.components = vec, components
        self.shadows = {"pi": complex(math.pi), "E": complex(math.e)}
        self.deadline = time.process_time() + MAX_BUILD_SECONDS   # CPU time: the machine's load does not refuse an input

    # -- refusals and bounds ---------------------------------------------------------------------------
    def refuse(self, node, reason):
        raise ExpressionError(f"{self.label}: {reason}")

    def segment(self, node, default: str) -> str:
        return ast.get_source_segment(self.source_text, node) or default

    def check_constant(self, node, expr, value):
        """The float shadow of a constant: refuse what is not finite or too large."""
        sp = self.sp
        if expr.has(sp.zoo, sp.oo, -sp.oo, sp.nan):
            self.refuse(node, "not finite (it contains a division by zero or an infinity)")
        if value is None or not abs(value) <= MAX_CONSTANT or (
                expr.is_Rational and max(expr.p.bit_length(), expr.q.bit_length()) > MAX_RATIONAL_BITS):
            self.refuse(node, f"the constant {shorten(self.segment(node, 'a constant'), 30)} is not a number of "
                              f"magnitude between 1/{MAX_CONSTANT:g} and {MAX_CONSTANT:g} (or 0)")
        return expr, value

    def on_time(self):
        if time.process_time() > self.deadline:
            raise ExpressionError(f"{self.label}: took more than {MAX_BUILD_SECONDS:g} s to build (too large an "
                                  "expression; write it with fewer terms or the vector b)")

    def extremum(self, fn, args):
        if len(args) <= MAX_EVALUATED_EXTREMA:
            return fn(*args)
        return fn(*dict.fromkeys(args), evaluate=False)

    # -- nodes -----------------------------------------------------------------------------------------
    def build(self, node):
        """(sympy expression, float shadow or _SYMBOLIC) of ``node``."""
        self.on_time()
        if isinstance(node, ast.Expression):
            return self.build(node.body)
        if isinstance(node, ast.Constant):
            return self.literal(node)
        if isinstance(node, ast.Name):
            if node.id not in self.known:
                self.refuse(node, f"the function {node.id} used without arguments")
            return self.known[node.id], self.shadows.get(node.id, _SYMBOLIC)
        if isinstance(node, ast.UnaryOp):
            return self.unary(node)
        if isinstance(node, ast.BinOp):
            return self.binary(node)
        if isinstance(node, ast.Call):
            return self.call(node)
        if isinstance(node, (ast.List, ast.Tuple)):
            self.refuse(node, "a list or tuple is allowed only as the one argument of "
                              f"{'/'.join(VECTOR_FUNCTIONS)}")
        self.refuse(node, f"{_REFUSED.get(type(node), type(node).__name__)} not allowed")

    def unary(self, node):
        if not isinstance(node.op, (ast.USub, ast.UAdd)):
            self.refuse(node, f"the operator {_op_name(node.op)!r} is not allowed (only + - * / ** ^)")
        expr, value = self.build(node.operand)
        if isinstance(node.op, ast.UAdd):
            return expr, value
        return -expr, (value if value is _SYMBOLIC else -value)

    def literal(self, node):
        sp, value = self.sp, node.value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            kind = "complex numbers" if isinstance(value, complex) else f"the literal {shorten(repr(value), 30)}"
            self.refuse(node, f"{kind} not allowed (only integer and decimal numbers)")
        segment = self.segment(node, repr(value)).replace("_", "")
        if isinstance(value, int):
            if value > MAX_CONSTANT:
                self.refuse(node, f"the number {shorten(segment, 30)} exceeds magnitude {MAX_CONSTANT:g}")
            return sp.Integer(value), complex(value)
        try:
            exact = Decimal(segment)
        except InvalidOperation:  # pragma: no cover - ast already read it as a float
            self.refuse(node, f"the number {shorten(segment, 30)} is not a decimal")
        if not exact.is_finite() or exact.adjusted() > 300 or exact.adjusted() < -300:
            self.refuse(node, f"the number {shorten(segment, 30)} exceeds magnitude {MAX_CONSTANT:g}")
        exact = Fraction(exact)
        return sp.Rational(exact.numerator, exact.denominator), complex(float(exact))

    def binary(self, node):
        """A chain ``a + b - c + ...`` (or of * and /) is built left to right without recursion."""
        chain = [node]
        family = _family(node.op)
        while family is not None and isinstance(chain[-1].left, ast.BinOp) and _family(chain[-1].left.op) == family:
            chain.append(chain[-1].left)
        acc = self.build(chain[-1].left)
        for link in reversed(chain):
            acc = self.apply(link, acc)
        return acc

    def apply(self, node, built_left):
        op = _BINARY.get(type(node.op))
        if op is None:
            self.refuse(node, f"the operator {_op_name(node.op)!r} is not allowed (only + - * / ** ^)")
        left, lv = built_left
        right, rv = self.build(node.right)
        symbolic = lv is _SYMBOLIC or rv is _SYMBOLIC
        if op == "**":
            self.check_power(node, left, lv, right, rv)
        fn = _ARITHMETIC[op]
        expr = fn(left, right)
        if symbolic:
            return expr, _SYMBOLIC
        return self.check_constant(node, expr, _shadow(fn, lv, rv))

    def check_power(self, node, left, lv, right, rv):
        """Bound a power before sympy computes it: a numeric exponent of an expression in the states
        within :data:`MAX_EXPONENT`; a power of two numbers within the constant bounds."""
        if lv is _SYMBOLIC and rv is not _SYMBOLIC and not abs(rv) <= MAX_EXPONENT:
            self.refuse(node, f"the exponent {shorten(self.segment(node.right, 'the exponent'), 30)} exceeds "
                              f"magnitude {MAX_EXPONENT}")
        if lv is _SYMBOLIC or rv is _SYMBOLIC:
            return
        if left.is_Rational and right.is_Rational and left != 0:
            bits = abs(float(right)) * max(math.log2(abs(left.p)), math.log2(left.q))
            too_large = bits > MAX_RATIONAL_BITS
        else:
            too_large = _shadow(lambda a, b: a ** b, lv, rv) is None and not (lv == 0 and rv.real < 0)
        if too_large:
            self.refuse(node, f"the constant {shorten(self.segment(node, 'a power'), 30)} is not a number of "
                              f"magnitude between 1/{MAX_CONSTANT:g} and {MAX_CONSTANT:g} (or 0)")

    def call(self, node):
        sp, vec = self.sp, self.vec
        if not isinstance(node.func, ast.Name):
            self.refuse(node, "calls only of named functions "
                              f"({', '.join(FUNCTIONS + (VECTOR_FUNCTIONS if vec is not None else ()))})")
        name = node.func.id
        if node.keywords:
            self.refuse(node, f"keyword arguments not allowed ({name}(..., {node.keywords[0].arg or '**'}=...))")
        if vec is not None and name in VECTOR_FUNCTIONS:
            return self.vector_call(node, name)
        if name not in self.functions:
            allowed = FUNCTIONS + (VECTOR_FUNCTIONS if vec is not None else ())
            self.refuse(node, f"the function {shorten(name, 30)} is not allowed; allowed: {', '.join(allowed)}")
        fn, low, high, float_fn = self.functions[name]
        if not low <= len(node.args) <= (high if high is not None else len(node.args)):
            count = str(low) if high == low else f"{low} to {high}" if high else f"at least {low}"
            self.refuse(node, f"{name} takes {count} argument{'' if count in ('1', 'at least 1') else 's'}, "
                              f"found {len(node.args)}")
        built = [self.build(a) for a in node.args]
        args = [e for e, _ in built]
        expr = self.extremum(fn, args) if fn in (sp.Max, sp.Min) else fn(*args)
        if any(v is _SYMBOLIC for _, v in built):
            return expr, _SYMBOLIC
        return self.check_constant(node, expr, _shadow(float_fn, *[v for _, v in built]))

    def vector_call(self, node, name):
        sp = self.sp
        combine = {"sum": sp.Add, "prod": sp.Mul, "max": sp.Max, "min": sp.Min}[name]
        args = node.args
        if len(args) == 1 and isinstance(args[0], (ast.List, ast.Tuple)):
            args = args[0].elts
        if not args:
            self.refuse(node, f"{name} takes at least 1 argument, found 0")
        built = [self.build(a) for a in args]
        if len(built) != 1:
            exprs = [e for e, _ in built]
        else:
            exprs = []
            for s in self.components:
                exprs.append(built[0][0].subs(self.vec, s))
                self.on_time()
        expr = self.extremum(combine, exprs) if combine in (sp.Max, sp.Min) else combine(*exprs)
        if any(v is _SYMBOLIC for _, v in built):
            return expr, _SYMBOLIC
        values = [v for _, v in built] if len(built) != 1 else [built[0][1]] * len(self.components)
        return self.check_constant(node, expr, _shadow(_VECTOR_SHADOWS[name], *values))


def _check_shape(tree, label: str) -> None:
    """Refuse, before building anything, trees with too many nodes, too deep, or with a node
    outside the grammar (named in the message)."""
    count = 0
    stack = [(tree, 0)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, ast.expr_context):
            continue
        count += 1
        if count > MAX_NODES:
            raise ExpressionError(f"{label}: more than {MAX_NODES} syntax nodes")
        if depth > MAX_DEPTH:
            raise ExpressionError(f"{label}: nested deeper than {MAX_DEPTH} levels")
        refused = next((what for cls, what in _REFUSED.items() if isinstance(node, cls)), None)
        if refused is not None:
            detail = f" (.{node.attr})" if isinstance(node, ast.Attribute) else ""
            raise ExpressionError(f"{label}: {refused}{detail} not allowed")
        if isinstance(node, ast.Name) and node.id.startswith("__"):
            raise ExpressionError(f"{label}: the name {shorten(node.id, 30)} is not allowed (no dunders)")
        if isinstance(node, ast.BinOp) and _family(node.op) is not None:  # a + b + c: one level, built flat
            left_depth = depth if isinstance(node.left, ast.BinOp) and _family(node.left.op) == _family(node.op) \
                else depth + 1
            stack.extend([(node.left, left_depth), (node.right, depth + 1)])
        else:
            stack.extend((child, depth + 1) for child in ast.iter_child_nodes(node))


def _family(op):
    """Operators that chain left to right at one precedence: + and -, * and /."""
    return "add" if isinstance(op, (ast.Add, ast.Sub)) else "mul" if isinstance(op, (ast.Mult, ast.Div)) else None


def _op_name(op) -> str:
    return {ast.BitAnd: "&", ast.BitOr: "|", ast.LShift: "<<", ast.RShift: ">>", ast.Mod: "%",
            ast.FloorDiv: "//", ast.MatMult: "@", ast.Not: "not", ast.Invert: "~",
            ast.BitXor: "^"}.get(type(op), type(op).__name__)


def _describe(names: dict, vec) -> str:
    plain = [n for n in names if not n.startswith("b_")]
    shown = ", ".join(plain) if len(plain) <= 4 else f"{plain[0]}..{plain[-1]}"
    extra = f", the vector {vec.name} inside {'/'.join(VECTOR_FUNCTIONS)}(...)" if vec is not None else ""
    return f"{shown}{extra}, the constants {' and '.join(CONSTANTS)}"
