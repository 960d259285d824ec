"""Subcommands of the ``apverify`` command, one module each.

A command module defines ``NAME``, ``HELP`` (one line), ``configure(parser)`` and
``run(args) -> int`` (the exit code). :mod:`apverify.cli` finds every module of this package;
a module whose name starts with ``_`` is not a command. Helpers shared by commands live here.

Output contract (``DESIGN.md`` §4): with ``--json`` a command prints exactly one JSON object on
stdout; progress and diagnostics go to stderr; exit 0 on success, 1 when a checked claim is
violated, 2 on bad input (raise :class:`apverify.errors.UsageError` and the like).
"""

from __future__ import annotations

import json
import sys
from fractions import Fraction

import numpy as np

from apverify.results import to_jsonable  # noqa: F401  (re-exported: the commands' JSON)

__all__ = ["add_json_flag", "add_model_argument", "add_output_argument", "output_path", "emit", "to_jsonable",
           "parse_belief", "progress"]


def add_json_flag(parser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def add_model_argument(parser, name: str = "model") -> None:
    parser.add_argument(name, metavar=name.upper(),
                        help="a model file (.pomdp, .json) or a generator spec such as ring:cells=5,k=2,p=0.7")


def add_output_argument(parser, help: str = "output file (.pomdp or .json)") -> None:
    """``OUT`` and ``--force``: a command that writes a file never overwrites one unasked."""
    parser.add_argument("output", metavar="OUT", help=help)
    parser.add_argument("--force", action="store_true", help="overwrite OUT if it exists")


def output_path(args):
    """``args.output`` as a Path; a UsageError (exit 2) if it exists and ``--force`` is not given."""
    from pathlib import Path

    from apverify.errors import UsageError

    out = Path(args.output)
    if out.exists() and not args.force:
        raise UsageError(f"{out} exists; pass --force to overwrite")
    return out


def emit(args, data: dict, text: str) -> None:
    """Print ``data`` as one JSON object when ``args.json``, else ``text``."""
    if getattr(args, "json", False):
        sys.stdout.write(json.dumps(to_jsonable(data)) + "\n")
    else:
        sys.stdout.write(text.rstrip("\n") + "\n")


def progress(message: str) -> None:
    """A progress line on stderr."""
    sys.stderr.write(message.rstrip("\n") + "\n")


def parse_belief(text: str | None, n_states: int):
    """``"0.2,0.8"`` → an array over ``n_states`` (None → None); a UsageError names the problem."""
    from apverify.errors import UsageError

    if text is None:
        return None
    try:
        values = [Fraction(x.strip()) if "/" in x else float(x) for x in text.split(",")]
    except ValueError:
        raise UsageError(f"--belief: expected comma-separated numbers, found {text!r}") from None
    if len(values) != n_states:
        raise UsageError(f"--belief: expected {n_states} numbers (one per state), found {len(values)}")
    b = np.array([float(v) for v in values])
    if np.any(b < 0) or abs(b.sum() - 1.0) > 1e-9:
        raise UsageError(f"--belief: expected a distribution (non-negative, sum 1), found sum {b.sum():g}")
    return b
