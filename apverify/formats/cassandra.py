"""Cassandra's ``.pomdp`` file format (pomdp-solve), read and written.

The reader implements the grammar of pomdp-solve's parser (``src/mdp/parser.y`` and
``scanner.l``; Cassandra's format page, pomdp.org/code/pomdp-file-spec.html) with a hand-written
tokenizer and a recursive-descent parser over the tokens, and is checked against that parser file
by file (``benchmarks/reader_differential.py``: the classic files, every production, seeded
mutations; see ``docs/pomdp-format.md``):

* tokens as ``scanner.l`` has them: integers ``[0-9]+``; reals ``[0-9]+`` then ``.`` and digits
  and/or an exponent (``0.5``, ``5.``, ``5e-1``; never ``.5``, which pomdp-solve reports as an illegal
  character); names ``[A-Za-z][A-Za-z0-9_-]*`` (ASCII), the 16 keywords case-sensitive; ``*``, ``:``,
  ``+``, ``-``; ``#`` comments to the end of the line (LF); the separators are space, tab, CR and
  LF only (a form feed is an illegal character). CR is a space, not a line break: in a file with
  CR-only line ends a ``#`` comment runs to the end of the file, as pomdp-solve reads it;
* preamble, in any order: ``discount:``, ``values: reward|cost``, and ``states:``, ``actions:``,
  ``observations:`` each a count or a list of names (names of different kinds may coincide);
* optional ``start:`` (after the preamble, before the entries) as a probability vector,
  ``uniform``, one state name (``start_state : STARTTOK COLONTOK STRINGTOK``), ``start include:
  <states>`` or ``start exclude: <states>`` (uniform over the included / non-excluded states);
  without ``start:`` the start is uniform;
* entries ``T: a : s : s' p``, ``T: a : s`` + row | ``uniform`` | ``reset`` (the start belief),
  ``T: a`` + matrix | ``uniform`` | ``identity`` (``ui_matrix``); ``O: a : s' : z p``, ``O: a : s'`` +
  row | ``uniform``, ``O: a`` + matrix | ``uniform`` (``u_matrix``: ``identity`` is a syntax error
  there, ``reset`` pomdp-solve's BAD_RESET_USAGE); ``R: a : s : s' : z v``, ``R: a : s : s'`` + row
  over z, ``R: a : s`` + matrix over (s', z) (numbers only). ``*`` is a wildcard and names or
  indices may be used in every position; an entry's numbers may run over several lines; later
  entries overwrite earlier ones, entry by entry, as in pomdp-solve.

Where the two references differ, or pomdp-solve is lax or buggy, the choices are:

* ``start: <index>`` (one state by number) is read as that state, as the format page lists it
  (``start: 5``); pomdp-solve's POMDP branch reads it as a 1-entry vector and refuses it;
* ``start: a b`` (several names; the R package *pomdp*'s light_maze file) is outside the grammar
  and pomdp-solve refuses it (syntax error); apverify reads it as ``start include: a b`` with a
  ``FormatWarning`` naming the line, so that the classic file reads (a number or ``*`` after the
  names is refused);
* ``start include: *`` is every state (the grammar's ``state`` includes ``*``; pomdp-solve writes
  ``gInitialBelief[-1]``, a bug, and then refuses the sum); ``start exclude: *`` is refused;
* a preamble line repeated with the same value reads as once (as in pomdp-solve); repeated with
  another value, or a list of names repeated, it is refused (``preamble : preamble param_type``
  lets the later line win; the format page lists the five lines once);
* ``discount: 0`` is refused (the grammar allows 0 ≤ γ ≤ 1; apverify's models need γ > 0), and so
  is a reward whose expectation is not finite or above 1e15 in magnitude (``1e400`` reads as inf;
  pomdp-solve computes with it);
* a file without ``observations:`` is an MDP, which pomdp-solve reads and apverify refuses;
* a file without any ``R:`` entry has zero rewards (pomdp-solve's parser fails an assertion in
  ``dtGetInternal`` on it).

Probabilities must lie in [0, 1] and every row of T and O must sum to 1 within ``atol``
(pomdp-solve's tolerance, 1e-5, by default), the row summed left to right and compared as
``checkProbs`` does (``sum < 1 - atol or sum > 1 + atol``), so that a row at the boundary is decided
as pomdp-solve decides it. Rows are kept as written, never renormalised (as
pomdp-solve keeps them); a row whose sum is off 1 by more than ``ROW_WARN_TOL`` (1e-9) raises a
:class:`FormatWarning`. ``values: cost`` negates the rewards (pomdp-solve's
``getAdjustedReward`` multiplies them by -1 and maximises).

Rewards. The file's reward R(a, s, s', z) (later entries overriding earlier ones, in file
order) is reduced to pomdp-solve's expected immediate reward (``computeRewards``)

    R[s, a] = Σ_{s'} T[a, s, s'] Σ_z O[a, s', z] R(a, s, s', z),

with the rows as written and summed in its order, which is all that value functions depend
on: ``R: a : s : * : * 9`` with a row of T summing to 1.000001 gives R[s, a] = 9.000009, as in
pomdp-solve.

The writer emits what pomdp-solve's grammar accepts: names where the model has names that are
identifiers of the format (not keywords, not default indices), otherwise counts and indices (for
that kind of name only; the names are then lost); full T and O matrices per action; one
``R: a : s : * : * v`` line per non-zero R[s, a], v chosen so that its expectation above reads
back as R[s, a] (v = R[s, a] when the rows sum to 1 in floating point); and a ``start:`` vector. Numbers round-trip
exactly: a float is written with the shortest digits that read back to it (those of ``repr``), in
positional notation since pomdp-solve wants digits on both sides of the point; a ``Fraction``
whose denominator divides a power of 10 is written as its exact decimal, any other as the
nearest float (then not exact). ``parse_pomdp(..., exact=True)`` reads every number as a
``Fraction``, so that exact-decimal models round-trip as exact models.

Every parse error is a :class:`~apverify.errors.FormatError` naming the file, the line and what
was expected and found.
"""

from __future__ import annotations

import os
import re
import warnings
from fractions import Fraction
from pathlib import Path
from typing import NamedTuple

import numpy as np

from apverify.errors import FormatError
from apverify.model import DEFAULT_ATOL, POMDP, ModelError

__all__ = ["read_pomdp", "parse_pomdp", "write_pomdp", "format_pomdp", "FormatWarning"]

#: A row of T or O whose sum is off 1 by more than this (but within ``atol``) is kept as
#: written with a :class:`FormatWarning` (aloha-10max's rows sum to 1.000001).
ROW_WARN_TOL = 1e-9


#: Extra numbers after a full entry that are counted (beyond them the message says "more than").
TOO_MANY_SHOWN = 1000


class FormatWarning(UserWarning):
    """A ``.pomdp`` file that is read as written but may not mean what its author intended."""


def _expectation(T, O, Ra, zero):
    """Σ_{s'} T[s, s'] Σ_z O[s', z] Ra[s, s', z] for every s, accumulated in pomdp-solve's order
    (z inner, then s', each left to right), so that float results equal its ``computeRewards``."""
    S, Z = T.shape[0], O.shape[1]
    out = np.full(S, zero, dtype=Ra.dtype)
    for s2 in range(S):
        inner = np.full(S, zero, dtype=Ra.dtype)
        for z in range(Z):
            inner = inner + O[s2, z] * Ra[:, s2, z]
        out = out + T[:, s2] * inner
    return out

def _row_sums(arr: np.ndarray):
    """Sums over the last axis, left to right (as ``checkProbs`` sums a row), so that the 1e-5
    test decides a row exactly as pomdp-solve does (numpy's pairwise sum may round otherwise)."""
    if arr.dtype == object or arr.shape[-1] == 0:
        return arr.sum(axis=-1)
    return np.cumsum(arr, axis=-1)[..., -1]


#: Reserved words of pomdp-solve's scanner (case-sensitive); they cannot be names.
KEYWORDS = frozenset({"discount", "values", "states", "actions", "observations", "T", "O", "R",
                      "uniform", "identity", "reward", "cost", "reset", "start", "include",
                      "exclude"})
#: Where a matrix keyword is allowed (parser.y: ui_matrix, u_matrix), said when it is misplaced.
_KEYWORD_HINT = {
    "reset": " ('reset' is only valid as 'T: <action> : <state> reset', parser.y: enterResetMatrix)",
    "identity": " ('identity' is only valid as 'T: <action> identity', parser.y: ui_matrix)",
    "uniform": " ('uniform' is valid for 'start:' and for T and O rows and matrices, not for R)",
}
_PREAMBLE = ("discount", "values", "states", "actions", "observations")
_KINDS = {"states": "state", "actions": "action", "observations": "observation"}

_TOKEN_RE = re.compile(r"""
    (?P<comment>\#[^\n]*)
  | (?P<newline>\n)
  | (?P<space>[ \t\r]+)
  | (?P<num>[0-9]+(?:\.[0-9]*)?(?:[eE][+-]?[0-9]+)?)
  | (?P<word>[A-Za-z][A-Za-z0-9_\-]*)
  | (?P<colon>:)
  | (?P<star>\*)
  | (?P<sign>[+-])
  | (?P<junk>.)
""", re.VERBOSE)
_NAME_RE = re.compile(r"[A-Za-z][A-Za-z0-9_\-]*\Z")
_INT_RE = re.compile(r"[0-9]+\Z")


class Token(NamedTuple):
    kind: str   # "num", "word", "kw", ":", "*", "sign" or "eof"
    text: str
    line: int


def tokenize(text: str, source: str = "<string>") -> list[Token]:
    """The tokens of a ``.pomdp`` text, each with its line number, ending with an ``eof`` token."""
    return list(_iter_tokens(text, source))


def _iter_tokens(text: str, source: str):
    line = 1
    for m in _TOKEN_RE.finditer(text):
        kind, value = m.lastgroup, m.group()
        if kind == "newline":
            line += 1
        elif kind in ("comment", "space"):
            continue
        elif kind == "junk":
            raise FormatError(source, line, f"unexpected character {value!r}{_junk_hint(text, m)}")
        elif kind == "word":
            yield Token("kw" if value in KEYWORDS else "word", value, line)
        else:
            yield Token({"colon": ":", "star": "*"}.get(kind, kind), value, line)
    yield Token("eof", "", line)


class _Tokens:
    """The tokens of a text, scanned only as far as the parser looks: a file that goes wrong early
    (a T line with a million extra numbers) is refused without scanning the rest."""

    def __init__(self, tokens):
        self._source = iter(tokens)
        self._seen: list[Token] = []

    def at(self, i: int) -> Token:
        """Token ``i``, or the ``eof`` token past the end."""
        seen = self._seen
        while len(seen) <= i and not (seen and seen[-1].kind == "eof"):
            seen.append(next(self._source))
        return seen[min(i, len(seen) - 1)]

    def __getitem__(self, key):
        if isinstance(key, slice):
            if key.stop is not None and key.stop > 0:
                self.at(key.stop - 1)
            return self._seen[key]
        return self.at(key)


def _junk_hint(text: str, m: re.Match) -> str:
    """Why a character is not part of the format (the scanner's rules, ``scanner.l``)."""
    ch, after = m.group(), text[m.end():m.end() + 1]
    if ch == "." and after.isdigit():
        return f" (a number needs a digit before its point: write 0{text[m.start():m.end() + 8].split()[0]})"
    if ch in "\f\v":
        return " (only spaces, tabs and line breaks separate tokens)"
    if not ch.isascii():
        return " (names are ASCII: a letter, then letters, digits, '_' or '-')"
    return ""


# -- reading ---------------------------------------------------------------------------------

def read_pomdp(path, *, name: str | None = None, exact: bool = False,
               atol: float = DEFAULT_ATOL) -> POMDP:
    """Read a ``.pomdp`` file. ``name`` defaults to the file's stem; see :func:`parse_pomdp`."""
    path = Path(path)
    text = path.read_bytes().decode("utf-8", errors="replace")
    return parse_pomdp(text, source=str(path), name=path.stem if name is None else name,
                       exact=exact, atol=atol)


def parse_pomdp(text: str, *, source: str = "<string>", name: str | None = None,
                exact: bool = False, atol: float = DEFAULT_ATOL) -> POMDP:
    """Parse the text of a ``.pomdp`` file into a validated :class:`~apverify.model.POMDP`.

    Parameters
    ----------
    text : str
        The file's content.
    source : str
        The file name used in error messages.
    name : str, optional
        The model's label.
    exact : bool
        Read numbers as ``Fraction`` (rows must then sum to 1 exactly).
    atol : float
        Tolerance on the sums of probability rows (default 1e-5, as pomdp-solve).

    Raises
    ------
    FormatError
        On any syntax error or invalid value, with the file name and line.
    """
    try:
        return _Parser(_Tokens(_iter_tokens(text, source)), source, exact, atol).parse(name)
    except FormatError as exc:
        if "\r" in text and "\n" not in text and "#" in text:   # old-Mac line ends (scanner.l)
            raise FormatError(source, exc.line, exc.detail + " (the file's lines end in CR only: a '#' comment "
                              "runs to the next line feed, here the end of the file, as pomdp-solve reads "
                              "it)") from None
        raise


def _begins_entry(tok: Token) -> bool:
    return tok.kind == "eof" or (tok.kind == "kw" and tok.text in ("T", "O", "R"))


class _Parser:
    def __init__(self, tokens, source: str, exact: bool, atol: float):
        self.toks, self.i, self.source = tokens if isinstance(tokens, _Tokens) else _Tokens(tokens), 0, source
        self.exact, self.atol = exact, (0 if exact else atol)
        self.model_atol = atol
        self.declared: dict[str, int] = {}
        self.names: dict[str, list[str] | None] = {}
        self.index: dict[str, dict[str, int]] = {}
        self.size: dict[str, int] = {}
        self.entry_start = 0
        self.discount = self.values = None
        self.rewards: list[tuple] = []   # (actions, states, end states, observations, values)
        self.reward_lines: list[int] = []   # the line of each entry of self.rewards

    # token helpers ---------------------------------------------------------------------------
    def peek(self, k: int = 0) -> Token:
        return self.toks[self.i + k]

    def take(self) -> Token:
        tok = self.peek()
        if tok.kind != "eof":   # the parser stays on the last token
            self.i += 1
        return tok

    def fail(self, line: int | None, message: str):
        raise FormatError(self.source, line, message)

    @staticmethod
    def found(tok: Token) -> str:
        return "the end of the file" if tok.kind == "eof" else repr(tok.text)

    def head(self, end: int | None = None) -> str:
        """The entry read before token ``end`` (default: so far), quoted: ``'T: listen :'``."""
        texts = [t.text for t in self.toks[self.entry_start:self.i if end is None else end]]
        if len(texts) > 12:
            texts = texts[:12] + ["..."]
        if len(texts) >= 2 and texts[1] == ":":
            texts = [texts[0] + ":"] + texts[2:]
        return f"'{' '.join(texts)}'"

    def context(self, end: int | None = None) -> str:
        return f"after {self.head(end)}"

    def expect_colon(self) -> None:
        at, tok = self.i, self.take()
        if tok.kind != ":":
            self.fail(tok.line, f"expected ':' {self.context(at)}, found {self.found(tok)}")

    def zero(self):
        return Fraction(0) if self.exact else 0.0

    def filled(self, shape, value) -> np.ndarray:
        return np.full(shape, value, dtype=object if self.exact else float)

    def value(self, text: str):
        return Fraction(text) if self.exact else float(text)

    # numbers ---------------------------------------------------------------------------------
    def prob(self, what: str = "a probability"):
        at, tok = self.i, self.take()
        if tok.kind == "sign":
            self.fail(tok.line, f"expected {what} {self.context(at)}, found "
                      f"{tok.text + self.peek().text!r} (a probability has no sign)")
        if tok.kind != "num":
            self.fail(tok.line, f"expected {what} {self.context(at)}, found {self.found(tok)}")
        p = self.value(tok.text)
        if not 0 <= p <= 1:
            self.fail(tok.line, f"expected {what} in [0, 1] {self.context(at)}, found {tok.text!r}")
        return p

    def number(self, what: str = "a number"):
        """A signed number: ``(value, text)``."""
        at, first = self.i, self.take()
        tok, sign = (self.take(), first.text) if first.kind == "sign" else (first, "")
        if tok.kind != "num":
            shown = self.found(tok) if tok.kind == "eof" else repr(sign + tok.text)
            self.fail(tok.line, f"expected {what} {self.context(at)}, found {shown}")
        v = self.value(tok.text)
        return (-v if sign == "-" else v), sign + tok.text

    def numbers(self, shape: tuple[int, ...], head: Token, what: str, probs: bool) -> np.ndarray:
        """Read exactly ``prod(shape)`` numbers (probabilities when ``probs``) of an entry."""
        need, values, head_text = int(np.prod(shape)), [], self.head()
        while len(values) < need and self.peek().kind in ("num", "sign"):   # a sign in a probability is an error
            values.append(self.prob() if probs else self.number()[0])
        found, more = len(values), ""
        if found == need:   # too many: count the rest of the run (not read), up to a bound
            limit = need + TOO_MANY_SHOWN
            while self.peek().kind in ("num", "sign") and found <= limit:
                found += self.take().kind == "num"
            more = "more than " if found > limit else ""
        if found != need:
            tok = self.peek()
            if found < need and not _begins_entry(tok):
                self.fail(tok.line, f"expected {'a probability' if probs else 'a number'} "
                          f"({len(values) + 1} of {need}) after {head_text}, found "
                          f"{self.found(tok)}{_KEYWORD_HINT.get(tok.text, '') if not values else ''}")
            last = self.toks[self.i - 1].line
            span = f" (lines {head.line}-{last}{'...' if more else ''})" if last != head.line or more else ""
            self.fail(head.line, f"{head_text} expects {need} {what}, found {more}{found - bool(more)}{span}")
        arr = self.filled(need, self.zero())
        arr[:] = values
        return arr.reshape(shape)

    def uniform(self, n: int):
        return Fraction(1, n) if self.exact else 1.0 / n

    # references ------------------------------------------------------------------------------
    def ref(self, kinds: str) -> np.ndarray:
        """A state, action or observation: a name, an index or ``*`` (all); indices as an array."""
        at, tok = self.i, self.take()
        n, kind = self.size[kinds], _KINDS[kinds]
        if tok.kind == "*":
            return np.arange(n)
        if tok.kind == "num" and _INT_RE.match(tok.text):
            if int(tok.text) < n:
                return np.array([int(tok.text)])
            self.fail(tok.line, f"{kind} index {tok.text} out of range (there are {n} {kinds}) "
                      f"{self.context(at)}")
        if tok.kind == "word":
            if tok.text in self.index[kinds]:
                return np.array([self.index[kinds][tok.text]])
            known = ", ".join(self.names[kinds]) if self.names[kinds] else f"indices 0-{n - 1}"
            self.fail(tok.line, f"unknown {kind} {tok.text!r} {self.context(at)} (known: {known})")
        article = "an" if kind[0] in "ao" else "a"
        self.fail(tok.line, f"expected {article} {kind} (name, index or '*') {self.context(at)}, "
                  f"found {self.found(tok)}")

    # grammar ---------------------------------------------------------------------------------
    def parse(self, name: str | None) -> POMDP:
        while self.peek().kind == "kw" and self.peek().text in _PREAMBLE:
            self.preamble_item()
        self.check_preamble(self.peek())
        S, A, Z = self.size["states"], self.size["actions"], self.size["observations"]
        from apverify import resources   # the declared sizes, checked before any array exists

        resources.require(f"{self.source}: states: {S}, actions: {A}, observations: {Z}",
                          memory=resources.pomdp_file_bytes(S, A, Z) * (8 if self.exact else 1))
        self.T, self.O = self.filled((A, S, S), self.zero()), self.filled((A, S, Z), self.zero())
        self.T_line = np.zeros((A, S), dtype=int)
        self.O_line = np.zeros((A, S), dtype=int)
        self.start = self.filled(S, self.uniform(S))
        if self.peek().kind == "kw" and self.peek().text == "start":
            self.start_state()
        prev = None
        while (tok := self.peek()).kind != "eof":
            if tok.kind == "kw" and tok.text in ("T", "O", "R"):
                prev = tok
                self.entry()
            elif tok.kind == "kw" and tok.text in _PREAMBLE + ("start",):
                self.fail(tok.line, f"'{tok.text}:' must come before the T:, O: and R: entries")
            elif tok.kind in ("num", "sign") and prev is not None:
                self.fail(tok.line, f"unexpected number {tok.text!r}: the entry at line "
                          f"{prev.line} is already complete")
            else:
                self.fail(tok.line, "expected an entry 'T:', 'O:' or 'R:', found "
                          f"{self.found(tok)}")
        return self.build(name)

    def preamble_item(self) -> None:
        self.entry_start = self.i
        kw = self.take()
        first = self.declared.get(kw.text)
        before = self.declared_value(kw.text)
        if first is None:
            self.declared[kw.text] = kw.line
        self.expect_colon()
        self.preamble_value(kw)
        if first is not None:   # parser.y lets a repeated line win; refused unless it repeats the value
            now = self.declared_value(kw.text)
            if isinstance(now, list) or isinstance(before, list):
                self.fail(kw.line, f"'{kw.text}:' declared twice (first at line {first}); a repeated list of "
                          "names is refused (pomdp-solve: duplicate name)")
            if now != before:
                self.fail(kw.line, f"'{kw.text}:' declared twice with different values (first at line {first}: "
                          f"{before}, here: {now})")

    def declared_value(self, key: str):
        if key == "discount":
            return self.discount
        if key == "values":
            return self.values
        return self.names.get(key) or self.size.get(key)

    def preamble_value(self, kw: Token) -> None:
        tok = self.peek()
        if kw.text == "discount":
            d, text = self.number("a discount in (0, 1]")
            if not 0 < d <= 1:
                self.fail(tok.line, "expected a discount in (0, 1] after 'discount:', found "
                          f"{text!r}")
            self.discount = d
        elif kw.text == "values":
            self.take()
            if tok.kind != "kw" or tok.text not in ("reward", "cost"):
                self.fail(tok.line, "expected 'reward' or 'cost' after 'values:', found "
                          f"{self.found(tok)}")
            self.values = tok.text
        elif tok.kind == "num" and _INT_RE.match(tok.text) and int(tok.text) > 0:
            self.take()
            self.size[kw.text], self.names[kw.text], self.index[kw.text] = int(tok.text), None, {}
        elif tok.kind == "word":
            names = []
            if self.names.get(kw.text):   # a repeated list: compared (and refused) by the caller
                self.names[kw.text] = None
            while self.peek().kind == "word":
                t = self.take()
                if t.text in names:
                    self.fail(t.line, f"duplicate {_KINDS[kw.text]} name {t.text!r} in "
                              f"'{kw.text}:'")
                names.append(t.text)
            self.size[kw.text], self.names[kw.text] = len(names), names
            self.index[kw.text] = {n: i for i, n in enumerate(names)}
        else:
            self.fail(tok.line, f"expected a positive count or a list of names after "
                      f"'{kw.text}:', found {self.found(tok)}")

    def check_preamble(self, tok: Token) -> None:
        if not (tok.kind == "eof" or (tok.kind == "kw" and tok.text in ("start", "T", "O", "R"))):
            lines = ", ".join(p + ":" for p in _PREAMBLE)
            self.fail(tok.line, f"expected a preamble line ({lines}), 'start:' or an entry 'T:', "
                      f"'O:', 'R:'; found {self.found(tok)}")
        missing = [p + ":" for p in _PREAMBLE if p not in self.declared]
        if missing:
            where = "the end of the file" if tok.kind == "eof" else f"'{tok.text}'"
            if self.i == 0 and tok.kind == "eof":
                where += " (the file is empty or only comments)"
            hint = " (a file without observations is an MDP; apverify reads POMDPs)" \
                if missing == ["observations:"] else ""
            self.fail(tok.line, f"the preamble is incomplete at {where}: missing "
                      f"{', '.join(missing)}{hint}")

    def start_state(self) -> None:
        self.entry_start = self.i
        kw, S = self.take(), self.size["states"]
        if self.peek().kind == "kw" and self.peek().text in ("include", "exclude"):
            mode = self.take().text
            self.expect_colon()
            chosen = self.state_set(("word", "num", "*"))
            if mode == "exclude" and chosen.all():
                self.fail(kw.line, "'start exclude:' excludes every state")
            self.uniform_start(chosen if mode == "include" else ~chosen)
            return
        self.expect_colon()
        tok = self.peek()
        if tok.kind == "kw" and tok.text == "uniform":
            self.take()
        elif tok.kind == "word":   # one name (parser.y: start_state : STARTTOK COLONTOK STRINGTOK)
            chosen = self.state_set(("word",))
            if chosen.sum() > 1:    # outside the grammar; the R package pomdp's files write it
                warnings.warn(f"{self.source}:{kw.line}: 'start:' with several state names is not in "
                              "the grammar (start_state takes one name; pomdp-solve refuses the line); "
                              f"read as 'start include:', uniform over the {int(chosen.sum())} states "
                              "named", FormatWarning, stacklevel=4)
            self.uniform_start(chosen)
            if self.peek().kind in ("num", "*"):
                extra = self.peek()
                self.fail(extra.line, f"'start:' takes state names or probabilities, found {extra.text!r} "
                          f"after a state name {self.context()}; for a uniform start over several states "
                          "write 'start include: <states>' (grammar: start_state)")
        elif tok.kind == "num" and S > 1 and _INT_RE.match(tok.text) and self.peek(1).kind != "num":
            self.uniform_start(self.state_set(()))      # a single state index
        else:
            self.start[:] = self.numbers((S,), kw, "probabilities (one per state)", probs=True)
            total = _row_sums(self.start)
            if total < 1 - self.atol or total > 1 + self.atol:
                self.fail(kw.line, f"'start:' probabilities sum to {total}, expected 1 "
                          f"(within {self.atol:g})")

    def state_set(self, kinds: tuple[str, ...]) -> np.ndarray:
        """One or more state references (tokens of ``kinds``) as a boolean mask."""
        chosen = np.zeros(self.size["states"], dtype=bool)
        chosen[self.ref("states")] = True
        while self.peek().kind in kinds:
            chosen[self.ref("states")] = True
        return chosen

    def uniform_start(self, support: np.ndarray) -> None:
        self.start[:] = self.zero()
        self.start[support] = self.uniform(int(support.sum()))

    def entry(self) -> None:
        self.entry_start = self.i
        kw = self.take()
        self.expect_colon()
        if kw.text == "R":
            self.reward(kw)
        else:
            self.probabilities(kw)

    def probabilities(self, kw: Token) -> None:
        """``T: a [: s [: s']]`` or ``O: a [: s' [: z]]``, then what that form takes."""
        if kw.text == "T":
            last, target, lines = "states", self.T, self.T_line
        else:
            last, target, lines = "observations", self.O, self.O_line
        S, n = self.size["states"], self.size[last]
        a = self.ref("actions")
        if self.peek().kind != ":":
            target[a] = self.matrix(kw, (S, n))
            lines[a] = kw.line
            return
        self.take()
        s = self.ref("states")
        if self.peek().kind == ":":
            self.take()
            last_index = self.ref(last)   # before the probability: the right side runs first
            target[np.ix_(a, s, last_index)] = self.prob()
        else:
            what = f"probabilities (one per {'end state' if kw.text == 'T' else 'observation'})"
            target[np.ix_(a, s)] = self.row(kw, n, what, reset=kw.text == "T")
        lines[np.ix_(a, s)] = kw.line

    def row(self, kw: Token, n: int, what: str, reset: bool = False) -> np.ndarray:
        tok = self.peek()
        if tok.kind == "kw" and tok.text == "uniform":
            self.take()
            return self.filled(n, self.uniform(n))
        if tok.kind == "kw" and tok.text == "reset" and reset:
            self.take()
            return self.start.copy()
        return self.numbers((n,), kw, what, probs=True)

    def matrix(self, kw: Token, shape: tuple[int, int]) -> np.ndarray:
        tok = self.peek()
        if tok.kind == "kw" and tok.text == "uniform":
            self.take()
            return self.filled(shape, self.uniform(shape[1]))
        if tok.kind == "kw" and tok.text == "identity":
            if kw.text != "T":
                self.fail(tok.line, f"'identity' is not an observation matrix {self.context()}: only "
                          "'T: <action> identity' takes it (grammar: obs_spec_tail takes u_matrix = "
                          "uniform | reset | probabilities); write the matrix out")
            self.take()
            eye = self.filled(shape, self.zero())
            np.fill_diagonal(eye, self.uniform(1))
            return eye
        return self.numbers(shape, kw, f"probabilities (a {shape[0]}x{shape[1]} matrix)", True)

    def reward(self, kw: Token) -> None:
        S, Z = self.size["states"], self.size["observations"]
        a = self.ref("actions")
        if self.peek().kind != ":":
            self.fail(kw.line, f"'R: <action>' followed by a matrix is MDP syntax; a POMDP reward "
                      f"reads 'R: <action> : <start-state> ...' ({self.context()})")
        self.take()
        s = self.ref("states")
        s2, z = np.arange(S), np.arange(Z)
        if self.peek().kind == ":":
            self.take()
            s2 = self.ref("states")
            if self.peek().kind == ":":
                self.take()
                z = self.ref("observations")
                values = self.number()[0]
            else:
                values = self.numbers((Z,), kw, "numbers (one per observation)", probs=False)
        else:
            values = self.numbers((S, Z), kw, f"numbers (a {S}x{Z} matrix over end state and "
                                  "observation)", probs=False)
        self.rewards.append((a, s, s2, z, values))
        self.reward_lines.append(kw.line)

    # semantics -------------------------------------------------------------------------------
    def check_rows(self, field: str, arr: np.ndarray, lines: np.ndarray, second: str) -> None:
        sums = _row_sums(arr)
        bad = np.argwhere(((sums < 1 - self.atol) | (sums > 1 + self.atol)).astype(bool))
        if bad.size == 0:
            return
        a, s = (int(i) for i in bad[0])
        label = (f"{field}[{a}, {s}, :] (action {self.label('actions', a)!r}, {second} "
                 f"{self.label('states', s)!r})")
        if lines[a, s] == 0:
            self.fail(None, f"{label} is never specified; every row must be a distribution")
        self.fail(int(lines[a, s]), f"{label} sums to {sums[a, s]}, expected 1 (within "
                  f"{self.atol:g}); the row was last set by the entry at this line")

    def label(self, kinds: str, i: int) -> str:
        return self.names[kinds][i] if self.names[kinds] else str(i)

    def expected_rewards(self) -> np.ndarray:
        """R[s, a] = Σ_{s'} T[a, s, s'] Σ_z O[a, s', z] R(a, s, s', z), entries applied in file
        order, summed in pomdp-solve's order (``computeRewards`` in ``mdp/mdp.c``)."""
        S, A, Z = self.T.shape[1], self.T.shape[0], self.O.shape[2]
        R = self.filled((S, A), self.zero())
        for act in range(A):
            Ra = self.filled((S, S, Z), self.zero())
            for a, s, s2, z, values in self.rewards:
                if act in a:
                    Ra[np.ix_(s, s2, z)] = values
            with np.errstate(over="ignore", invalid="ignore"):   # inf * 0 = nan: refused in build()
                R[:, act] = _expectation(self.T[act], self.O[act], Ra, self.zero())
        return self.zero() - R if self.values == "cost" else R   # 0 - x: no -0.0

    def warn_inexact_rows(self) -> None:
        """Rows kept as written (as pomdp-solve keeps them), with a warning when a row's sum
        is off 1 by more than rounding (> ROW_WARN_TOL)."""
        if self.exact:
            return
        for field, arr, second in (("T", self.T, "state"), ("O", self.O, "end state")):
            off = np.abs(arr.sum(axis=-1) - 1)
            bad = np.argwhere(off > ROW_WARN_TOL)
            if bad.size:
                a, s = (int(i) for i in bad[0])
                warnings.warn(f"{self.source}: {len(bad)} row(s) of {field} sum to 1 only within "
                              f"{self.atol:g}, e.g. {field}[{a}, {s}, :] (action "
                              f"{self.label('actions', a)!r}, {second} {self.label('states', s)!r}) "
                              f"sums to {float(arr[a, s].sum())!r}; kept as written (not renormalised), "
                              "as pomdp-solve does, so rewards and values follow the rows as they are",
                              FormatWarning, stacklevel=5)

    def build(self, name: str | None) -> POMDP:
        from apverify.resources import MAX_MAGNITUDE

        self.check_rows("T", self.T, self.T_line, "state")
        self.check_rows("O", self.O, self.O_line, "end state")
        self.warn_inexact_rows()
        start = self.start
        R = self.expected_rewards()
        within = (np.vectorize(lambda v: abs(v) <= MAX_MAGNITUDE, otypes=[bool])(R) if self.exact
                  else np.abs(R) <= MAX_MAGNITUDE)   # a Fraction of 1e400 has no float
        big = np.argwhere(~within)
        if big.size:
            s, a = (int(i) for i in big[0])
            for line, entry in zip(self.reward_lines, self.rewards):
                if not self.exact and not np.all(np.isfinite(R)) and not np.all(np.isfinite(entry[4])):
                    v = float(R[s, a])
                    shown = f"{v:g}" if not np.isnan(v) else "undefined (inf times 0)"
                    self.fail(line, "R: a reward that is not a finite number (beyond float range, e.g. "
                              f"1e400, it reads as infinity), so the expected reward of state "
                              f"{self.label('states', s)!r} and action {self.label('actions', a)!r} is "
                              f"{shown}; rewards must be of magnitude at most {MAX_MAGNITUDE:g}")
            value = R[s, a]
            shown = f"{float(value):.6g}" if not self.exact or abs(value) < 1e300 else "beyond 1e300"
            self.fail(None, f"R: the expected reward of state {self.label('states', s)!r} and action "
                      f"{self.label('actions', a)!r} is {shown}; rewards must be finite and of "
                      f"magnitude at most {MAX_MAGNITUDE:g}")
        try:
            model = POMDP(self.T, self.O, R, discount=self.discount,
                          initial_belief=start, states=self.names["states"],
                          actions=self.names["actions"], observations=self.names["observations"],
                          atol=self.model_atol + (0 if self.exact else 8 * np.finfo(float).eps),
                          name=name)   # the rows were decided by pomdp-solve's left-to-right sums (check_rows);
                                       # the model re-sums pairwise, a few ulps apart at the boundary
        except ModelError as exc:  # not expected after the checks above; keep the file name
            raise FormatError(self.source, None, str(exc)) from exc
        return model


# -- writing ---------------------------------------------------------------------------------

def format_number(x) -> str:
    """``x`` as a number token that reads back to the same value.

    Floats: the shortest round-trip digits (as ``repr``) in positional notation (``0.00001``, not
    ``1e-05``). Fractions with a denominator dividing a power of 10: the exact decimal. Other
    fractions: the nearest float (not exact).
    """
    if isinstance(x, (Fraction, int, np.integer)) and not isinstance(x, bool):
        f = Fraction(x)
        q, twos, fives = f.denominator, 0, 0
        while q % 2 == 0:
            q, twos = q // 2, twos + 1
        while q % 5 == 0:
            q, fives = q // 5, fives + 1
        if q == 1:
            digits = max(twos, fives, 1)
            n = abs(f.numerator) * 10 ** digits // f.denominator
            text = f"{n // 10 ** digits}.{n % 10 ** digits:0{digits}d}"
            return ("-" if f < 0 else "") + text
        x = float(f)
    x = float(x)
    if not np.isfinite(x):
        raise ValueError(f"cannot write the non-finite number {x!r} in a .pomdp file")
    return "0.0" if x == 0 else np.format_float_positional(x, unique=True, trim="0")


def _file_names(names: list[str]) -> list[str] | None:
    """The names to write, or None (write a count, refer by index) if any is not an identifier."""
    if names == [str(i) for i in range(len(names))]:
        return None
    if all(_NAME_RE.match(n) and n not in KEYWORDS for n in names):
        return list(names)
    return None


def format_pomdp(model: POMDP) -> str:
    """The ``.pomdp`` text of ``model`` (see the module docstring for the layout)."""
    if not isinstance(model, POMDP):
        raise TypeError(f"format_pomdp needs a POMDP, got {type(model).__name__} "
                        "(flatten an active-perception model with .to_pomdp())")
    if model.belief_reward is not None:
        raise ModelError("belief_reward", None, "none (the .pomdp format has no belief rewards)",
                         type(model.belief_reward).__name__)
    states, actions, observations = (_file_names(model.states), _file_names(model.actions),
                                     _file_names(model.observations))
    st = states or [str(i) for i in range(model.n_states)]
    ac = actions or [str(i) for i in range(model.n_actions)]
    ob = observations or [str(i) for i in range(model.n_observations)]

    def declare(names, n):
        return " ".join(names) if names else str(n)

    def row(values):
        return " ".join(format_number(v) for v in values)

    label = (model.name or "").replace("\n", " ")
    out = [f"# {label}".rstrip() + " (written by apverify)", "",
           f"discount: {format_number(model.discount)}", "values: reward",
           f"states: {declare(states, model.n_states)}",
           f"actions: {declare(actions, model.n_actions)}",
           f"observations: {declare(observations, model.n_observations)}",
           "", f"start: {row(model.initial_belief)}", ""]
    for field, arr in (("T", model.T), ("O", model.O)):
        for a in range(model.n_actions):
            out += [f"{field}: {ac[a]}"] + [row(r) for r in arr[a]] + [""]
    for a in range(model.n_actions):
        constants = _written_constants(model.T[a], model.O[a], model.R[:, a])
        overrides = _written_overrides(model.T[a], model.O[a], model.R[:, a], constants)
        for s in range(model.n_states):
            if model.R[s, a] != 0:
                out.append(f"R: {ac[a]} : {st[s]} : * : * {format_number(constants[s])}")
                if s in overrides:          # a later entry overrides: one next state carries the last ulps
                    s2, z, w = overrides[s]
                    zs = "*" if z is None else ob[z]
                    out.append(f"R: {ac[a]} : {st[s]} : {st[s2]} : {zs} {format_number(w)}")
    return "\n".join(out).rstrip() + "\n"


def _written_constants(T, O, R) -> np.ndarray:
    """Per state s, the constant v of ``R: a : s : * : * v`` whose expectation (as the reader
    computes it, :func:`_expectation`) is R[s]: R[s] itself where the rows sum to 1 in floating
    point, else R[s] / mass nudged by ulps until it reads back exactly (or closest)."""
    R = np.asarray(R)
    if R.dtype == object:                       # exact rows sum to 1: constants are R
        return R
    S, Z = T.shape[0], O.shape[1]
    T, O, R = np.asarray(T, float), np.asarray(O, float), np.asarray(R, float)

    def read_back(v):
        return _expectation(T, O, np.broadcast_to(v[:, None, None], (S, S, Z)), 0.0)

    v = R.copy()
    got = read_back(v)
    mass = read_back(np.ones(S))
    off = got != R
    v[off] = R[off] / mass[off]
    for _ in range(8):
        got = read_back(v)
        off = got != R
        if not off.any():
            break
        v[off] = np.nextafter(v[off], np.where(got[off] < R[off], np.inf, -np.inf))
    return v


def _written_overrides(T, O, R, v) -> dict:
    """{s: (s', z, w)} for the states whose constant ``v[s]`` cannot read back as R[s] exactly (the
    read-back of c·mass skips some floats when a row's mass is not 1 in floating point): an entry
    ``R: a : s : s' : * w`` (z None) or ``R: a : s : s' : z w`` for a next state s' with
    T[s, s'] > 0 (the last first) makes the sum end on a term of finer granularity, and w is nudged
    until the reader's sum is R[s] (issue 24: the .pomdp of a reduction read back R an ulp or two
    off). States already exact get nothing."""
    R = np.asarray(R)
    if R.dtype == object:
        return {}
    T, O, R, v = np.asarray(T, float), np.asarray(O, float), np.asarray(R, float), np.asarray(v, float)
    S, Z = T.shape[0], O.shape[1]
    Ra = np.broadcast_to(v[:, None, None], (S, S, Z)).copy()
    got = _expectation(T, O, Ra, 0.0)
    out = {}
    for s in np.flatnonzero((got != R) & (R != 0)):
        # the last next state first (a whole row, then its last live observation alone), then the others
        places = [(int(s2), z) for s2 in np.flatnonzero(T[s] > 0)[::-1]
                  for z in (None, *[int(z) for z in np.flatnonzero(O[s2] > 0)[::-1][:1]])]
        for s2, z in places:
            trial = Ra.copy()
            cols = slice(None) if z is None else slice(z, z + 1)

            def read(w):
                trial[s, s2, cols] = w
                return _expectation(T, O, trial, 0.0)[s]

            mass = float(np.sum(O[s2, cols])) * T[s, s2]
            before = read(0.0)
            w = (R[s] - before) / mass if mass else v[s]
            for _ in range(64):
                g = read(w)
                if g == R[s]:
                    out[int(s)] = (s2, z, float(w))
                    break
                w = np.nextafter(w, np.inf if g < R[s] else -np.inf)
            if int(s) in out:
                break
    return out


def write_pomdp(model: POMDP, path_or_file) -> None:
    """Write ``model`` to a path or to an open text file (see :func:`format_pomdp`)."""
    text = format_pomdp(model)
    if hasattr(path_or_file, "write"):
        path_or_file.write(text)
    else:
        from apverify.formats import write_text

        write_text(os.fspath(path_or_file), text)
