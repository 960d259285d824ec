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
import math
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np

from apverify.results import to_jsonable  # noqa: F401  (re-exported: the commands' JSON)

__all__ = ["add_json_flag", "add_model_argument", "add_output_argument", "output_path", "emit", "to_jsonable",
           "parse_belief", "progress", "add_limit_options", "limits_from_args", "load_cli_model",
           "finite_number", "check_finite_options", "output_directory"]


def add_limit_options(parser) -> None:
    """``--max-memory``, ``--max-nodes``, ``--max-work`` and ``--max-seconds``
    (:mod:`apverify.resources`), on every command."""
    from apverify import resources

    parser.add_argument("--max-memory", metavar="BYTES", default=None,
                        help="refuse requests estimated to need more memory (e.g. 4G, 500M; default "
                             f"{resources.DEFAULT_MEMORY_FRACTION:g} of this machine's RAM, "
                             f"{resources.format_bytes(resources.default_limits().max_memory)})")
    parser.add_argument("--max-nodes", metavar="N", type=int, default=None,
                        help="refuse belief trees and sensor-set enumerations larger than N nodes "
                             f"(default {resources.DEFAULT_MAX_NODES:,})")
    parser.add_argument("--max-work", metavar="N", type=float, default=None,
                        help="refuse point-based solves estimated to need more than N multiply-adds "
                             f"(default {float(resources.DEFAULT_MAX_WORK):g})")
    parser.add_argument("--max-seconds", metavar="S", type=float, default=None,
                        help="wall-clock limit: stop the work after S seconds (polled in the engines' loops) "
                             "with exit 2 and a line saying what was completed (default: none)")
    parser.add_argument("--blas-threads", metavar="N", type=int, default=None,
                        help="threads of numpy's BLAS pool (default 1: apverify's products are small, "
                             "and a wide pool on shared cores is 5-10x slower; a BLAS variable such as "
                             "OPENBLAS_NUM_THREADS set in the environment is obeyed instead)")


def blas_threads_from_args(args) -> int | None:
    """``--blas-threads`` checked: an integer >= 1; the default 1 (``apverify.resources.blas_threads``
    then yields to a BLAS variable set in the environment)."""
    from apverify.errors import UsageError

    n = getattr(args, "blas_threads", None)
    if n is None:
        return 1
    if n < 1:
        raise UsageError(f"--blas-threads: expected an integer >= 1, found {n}")
    return n


def limits_from_args(args):
    """The :class:`~apverify.resources.Limits` of ``--max-memory`` / ``--max-nodes`` /
    ``--max-work`` / ``--max-seconds`` (its deadline counted from now)."""
    from apverify import resources
    from apverify.errors import UsageError

    lim = resources.default_limits()
    mem, nodes = getattr(args, "max_memory", None), getattr(args, "max_nodes", None)
    if mem is not None:
        try:
            mem = resources.parse_bytes(mem)
        except ValueError as exc:
            raise UsageError(f"--max-memory: {exc}") from None
    if nodes is not None and nodes < 1:
        raise UsageError(f"--max-nodes: expected an integer >= 1, found {nodes}")
    work = getattr(args, "max_work", None)
    if work is not None and not (math.isfinite(work) and work >= 1):
        raise UsageError(f"--max-work: expected a finite number >= 1, found {work}")
    seconds = getattr(args, "max_seconds", None)
    if seconds is not None and not (math.isfinite(seconds) and seconds > 0):
        raise UsageError(f"--max-seconds: expected a finite number > 0, found {seconds}")
    out = resources.Limits(max_memory=lim.max_memory if mem is None else mem,
                           max_nodes=lim.max_nodes if nodes is None else nodes,
                           max_work=lim.max_work if work is None else int(work))
    return resources.with_deadline(out, seconds)


def load_cli_model(source: str, *, people: bool = False, enumerates: bool = False):
    """:func:`apverify.io.load_model` for a command, which then refuses what it cannot honour.

    A multi-person model (``multi:people=P``, P > 1) is refused unless the command handles
    several people (``people=True``: ``simulate``): the others would silently use one person.
    ``enumerates``: the command lists every feasible sensor set, so a generator spec whose
    C(N, <=K) sets exceed ``--max-nodes`` is refused before the model is even built.
    """
    from apverify import problems, resources
    from apverify.errors import UsageError
    from apverify.io import load_model

    text = str(source)
    if enumerates and problems.is_spec(text) and not Path(text).is_file():
        name, kwargs = problems.parse_spec(text)
        shape = resources.spec_shape(name, problems.with_defaults(name, kwargs))
        if shape is not None and "flat_actions" not in shape:
            sets = resources.sensor_set_count(shape["sensors"], shape["budget"], shape["mode"])
            resources.require(f"{text}: enumerating its {sets:,} sensor sets", nodes=sets)
    model = load_model(source)
    n = getattr(model, "people", None)
    if n is not None and n > 1 and not people:
        raise UsageError(f"{source}: a {n}-person model is supported by 'apverify simulate' only; this "
                         "command would use one person (use multi:people=1 or the single-person spec)")
    return model


def finite_number(field: str, value):
    """``value`` if it is not a float or a finite one; a UsageError naming ``field`` otherwise.
    Lists and dicts are checked element by element."""
    from apverify.errors import UsageError

    from apverify.resources import MAX_MAGNITUDE

    if isinstance(value, (int, float)) and not isinstance(value, bool) and not abs(value) <= MAX_MAGNITUDE:
        raise UsageError(f"{field}: expected a finite number of magnitude at most {MAX_MAGNITUDE:g}, found {value:.6g}")
    if isinstance(value, dict):
        for k, v in value.items():
            finite_number(f"{field}.{k}", v)
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            finite_number(f"{field}[{i}]", v)
    return value


def check_finite_options(options: dict, flag: str = "--option") -> dict:
    """Every value of ``options`` finite (:func:`finite_number`), the key named."""
    for key, value in options.items():
        finite_number(f"{flag} {key}", value)
    return options


def seed(text: str) -> int:
    """An argparse ``type`` for ``--seed``: an integer >= 0 (numpy refuses negative seeds)."""
    import argparse

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, found {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, found {text!r}")
    return value


def output_file(path, flag: str):
    """``path`` as a Path to a file that can be written; a UsageError naming ``flag`` otherwise."""
    from apverify.io import writable_file

    return writable_file(path, flag)


def output_directory(path, flag: str = "--out"):
    """``path`` as a Path to a writable directory (created if missing); a UsageError otherwise."""
    from apverify.io import writable_directory

    return writable_directory(path, flag)


def add_json_flag(parser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def add_model_argument(parser, name: str = "model") -> None:
    parser.add_argument(name, metavar=name.upper(),
                        help="a model file (.pomdp, .pomdpx, .json) or a generator spec such as ring:cells=5,k=2,p=0.7")


def add_output_argument(parser, help: str = "output file (.pomdp, .pomdpx or .json)") -> None:
    """``OUT`` and ``--force``: a command that writes a file never overwrites one unasked."""
    parser.add_argument("output", metavar="OUT", help=help)
    parser.add_argument("--force", action="store_true", help="overwrite OUT if it exists")


def output_path(args):
    """``args.output`` as a Path; a UsageError (exit 2) if it exists and ``--force`` is not given."""
    from pathlib import Path

    from apverify.errors import UsageError

    out = Path(args.output)
    if out.is_dir():
        raise UsageError(f"OUT {out}: is a directory, expected a file name")
    if out.exists() and not args.force:
        raise UsageError(f"{out} exists; pass --force to overwrite")
    return output_file(out, "OUT")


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
    except (ValueError, ZeroDivisionError):
        from apverify.expr import shorten
        raise UsageError(f"--belief: expected comma-separated numbers, found {shorten(text)}") from None
    if len(values) != n_states:
        raise UsageError(f"--belief: expected {n_states} numbers (one per state), found {len(values)}")
    b = np.array([float(v) for v in values])
    if not np.all(np.isfinite(b)):
        i = int(np.flatnonzero(~np.isfinite(b))[0])
        raise UsageError(f"--belief: entry {i} must be a finite number, found {values[i]}")
    outside = np.flatnonzero((b < 0) | (b > 1))
    if outside.size:
        shown = ", ".join(f"entry {i} is {b[i]:g}" for i in outside[:3]) + (", ..." if outside.size > 3 else "")
        raise UsageError(f"--belief: every entry must be a probability in [0, 1]; {shown}")
    if abs(b.sum() - 1.0) > 1e-9:
        raise UsageError(f"--belief: expected a distribution (entries in [0, 1] summing to 1), found sum {b.sum():.12g}")
    return b
