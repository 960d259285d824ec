r"""The one KEY=VALUE parser: ``-o``/``--option`` of ``check`` and ``search``, ``--solver-option`` of
``simulate``, ``--param`` of ``experiment`` and the items of a generator spec ``NAME:k=v,...``
(:func:`apverify.problems.parse_spec`).

An item is ``KEY=VALUE``: the key is stripped and ``-`` read as ``_`` (``n-beliefs`` is
``n_beliefs``), the value stripped. Values are typed by :func:`parse_value` (JSON when the text is
JSON, so ``20``, ``1e-9``, ``true``, ``[[5, 2]]``, ``null``; then a Python float literal such as
``nan`` or ``inf``, which the callers' finiteness checks refuse by name; then ``true``/``false`` in
any case; else the text), or by the caller's ``value(key, raw)`` (a generator spec types each value
by its parameter's default). Every refusal is one line naming the flag and the item
(:class:`apverify.errors.UsageError`, exit 2):

* ``expected KEY=VALUE, found 'x'`` — no ``=``, or an empty key;
* ``key 'k' given twice`` — a key repeated (the earlier value would be silently lost);
* ``unknown key 'k' (did you mean 'K'?); known: ...`` — when the caller lists the keys;
* ``k: must be >= 1, found 0`` — a key of ``positive`` (a count) below 1.
"""

from __future__ import annotations

import difflib
import json
from typing import Callable, Iterable

from apverify.errors import UsageError

__all__ = ["parse_value", "split_assignment", "parse_assignments", "did_you_mean"]


def did_you_mean(word: str, choices) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``choices``, or an empty string."""
    close = difflib.get_close_matches(word, list(choices), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def parse_value(raw: str):
    """A value's text as data (module docstring): JSON, else a float literal, else a boolean word
    (any case), else the stripped text. Never evaluated as code."""
    text = str(raw).strip()
    try:
        return json.loads(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        pass
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    return text


def split_assignment(item, flag: str) -> tuple[str, str]:
    """``(key, raw value)`` of ``KEY=VALUE`` (key stripped, ``-`` as ``_``; value stripped)."""
    key, eq, raw = str(item).partition("=")
    key = key.strip().replace("-", "_")
    if not eq or not key:
        raise UsageError(f"{flag}: expected KEY=VALUE, found {item!r}")
    return key, raw.strip()


def parse_assignments(items: Iterable, flag: str, *, value: Callable | None = None, known=None,
                      positive: Iterable[str] = ()) -> dict:
    """``["tol=1e-9", "exact=true"]`` → ``{"tol": 1e-9, "exact": True}`` (module docstring).

    Parameters
    ----------
    items : iterable of str
    flag : str
        What the refusals name (``--option``, ``--param``, a generator's name).
    value : callable ``(key, raw) -> value``, optional
        Types a value (default :func:`parse_value`).
    known : collection of str, optional
        The keys allowed (any key without it).
    positive : collection of str
        Keys whose numeric value must be ``>= 1``.
    """
    out: dict = {}
    positive = frozenset(positive)
    for item in items:
        key, raw = split_assignment(item, flag)
        if known is not None and key not in known:
            raise UsageError(f"{flag}: unknown key {key!r}{did_you_mean(key, known)}; known: {', '.join(known)}")
        if key in out:
            raise UsageError(f"{flag}: key {key!r} given twice")
        v = parse_value(raw) if value is None else value(key, raw)
        if key in positive and isinstance(v, (int, float)) and not isinstance(v, bool) and v < 1:
            raise UsageError(f"{flag} {key}: must be >= 1, found {v!r}")
        out[key] = v
    return out
