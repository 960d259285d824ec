"""The ``apverify`` command.

Subcommands are the modules of :mod:`apverify.commands`. :func:`main` returns the exit code
instead of exiting, so tests can call it; the console script exits with it:

* 0 — success; every check holds, is vacuous, inconclusive or violated-if-assumed (conditional on an assumption);
* 1 — a checked claim was violated (never a crash);
* 2 — bad input or usage, or a request over a resource limit (``--max-memory``, ``--max-nodes``,
  ``--max-work``, ``--max-seconds``): one line on stderr, ``apverify: error: ...``, without a
  traceback. A request whose estimate exceeds a limit is refused before the work; work that
  reaches a limit while it runs (``--max-seconds``' deadline, polled in the engines' loops; a
  tree level over ``--max-memory``) is stopped, also with exit 2, the line saying where it
  stopped and what was completed (a solve's completed horizons, a suite's finished results,
  kept in its journal). 130 stays for an interrupt by the user (Ctrl-C);
* 3 — a check could not run (a suite's error results), or apverify itself failed (an internal
  error: the traceback is printed, please report it).
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import pkgutil
import re
import sys

from apverify import __version__
from apverify.errors import INPUT_ERRORS, ResourceLimitExceeded, TimeLimitExceeded

__all__ = ["main", "build_parser", "EXIT_OK", "EXIT_VIOLATED", "EXIT_USAGE", "EXIT_ERROR", "EXIT_CODES"]

EXIT_OK, EXIT_VIOLATED, EXIT_USAGE, EXIT_ERROR = 0, 1, 2, 3

EXIT_CODES = ("exit codes: 0 every check holds, is vacuous, inconclusive or violated-if-assumed; 1 a claim was violated; "
              "2 bad input, usage, a request over --max-memory/--max-nodes/--max-work, or work stopped at a "
              "limit (--max-seconds), saying what was completed; 3 a check could not run "
              "(error results) or an internal error; 130 interrupted (Ctrl-C; completed work kept)")


class _UsageExit(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse prints the usage block otherwise)
        raise _UsageExit(f"{message} (see '{self.prog} --help')")


def _command_modules(only: str | None = None):
    """The command modules, by name; ``only``: that one module alone when it exists (the parser of
    one command line then imports no other command's dependencies)."""
    from apverify import commands

    names = sorted(info.name for info in pkgutil.iter_modules(commands.__path__) if not info.name.startswith("_"))
    if only is not None and only in names:
        names = [only]
    return [importlib.import_module(f"apverify.commands.{name}") for name in names]


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or with ``command`` (a command module's name, e.g. ``argv[0]``)
    of that command alone: ``apverify value ...`` does not import what ``check``, ``tangents`` or
    ``suite`` need (their parsers' choices pull in sympy and the checks). Any other ``command``
    (an option, a typo) builds them all, so that the usage and its error list every command."""
    from apverify.commands import add_limit_options

    parser = _Parser(prog="apverify", description="Active-perception POMDPs under test "
                     "(Satsangi, Whiteson, Oliehoek, Spaan).", epilog=EXIT_CODES)
    parser.add_argument("--version", action="version", version=f"apverify {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    mods = _command_modules(command)
    if command is not None and [m.NAME for m in mods] != [command]:
        mods = _command_modules()
    for mod in mods:
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP, epilog=EXIT_CODES)
        mod.configure(p)
        add_limit_options(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv=None) -> int:
    """Run the command line ``argv`` (``sys.argv[1:]`` by default); return the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        parser = build_parser(argv[0] if argv else None)
        args = parser.parse_args(argv)
        if getattr(args, "_run", None) is None:
            raise _UsageExit("a COMMAND is required (see 'apverify --help')")
        from apverify import resources
        from apverify.commands import blas_threads_from_args, limits_from_args

        limits, threads = limits_from_args(args), blas_threads_from_args(args)
        explicit = getattr(args, "blas_threads", None) is not None
        with resources.using(limits), resources.blas_threads(threads, {} if explicit else None), \
                _wall_clock_guard(limits):
            return int(args._run(args))
    except SystemExit as exc:  # --help, --version, --list: argparse's own clean exits
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else EXIT_USAGE)
    except _UsageExit as exc:
        sys.stderr.write(f"apverify: error: {_cut_long_tokens(str(exc))}\n")
        return EXIT_USAGE
    except INPUT_ERRORS + (ResourceLimitExceeded, TimeLimitExceeded) as exc:
        sys.stderr.write(f"apverify: error: {_one_line(exc)}\n")
        return EXIT_USAGE
    except OSError as exc:
        if exc.filename is None and exc.errno in _WRITE_ERRNOS:   # e.g. the suite's journal on a full disk
            sys.stderr.write(f"apverify: error: cannot write an output file ({exc.strerror or exc})\n")
            return EXIT_USAGE
        if exc.filename is None:   # not about a file the user named: treated as internal below
            return _internal()
        # a file named on the command line cannot be read or written (full disk, not a directory, ...)
        sys.stderr.write(f"apverify: error: {_one_line(exc)}\n")
        return EXIT_USAGE
    except MemoryError:
        sys.stderr.write("apverify: error: out of memory although the estimate was within --max-memory; "
                         "lower --max-memory or --max-nodes, or use a smaller model\n")
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write("apverify: interrupted\n")
        return 130
    except BrokenPipeError:   # `apverify ... | head`
        return EXIT_OK
    except Exception:   # noqa: BLE001 - a bug: never exit 1, which means "violated"
        return _internal()


#: Seconds past ``--max-seconds`` after which :func:`_wall_clock_guard` stops work that has not
#: reached one of the engines' polls (:func:`apverify.resources.poll`): max(GRACE, 10% of the limit).
WALL_CLOCK_GRACE = 1.0


@contextlib.contextmanager
def _wall_clock_guard(limits):
    """A backstop for ``--max-seconds``: the engines poll the deadline in their loops and stop
    cleanly, saying what they completed; code between two polls (one long numpy call, a user's
    policy, a check's own loop) is stopped by SIGALRM shortly after the deadline, with the same
    one-line error. Only in the main thread; an alarm already set (a caller's) is kept and
    restored."""
    import signal
    import threading
    import time

    deadline = getattr(limits, "deadline", None)
    if deadline is None or threading.current_thread() is not threading.main_thread() \
            or not hasattr(signal, "setitimer"):
        yield
        return
    from apverify import resources
    from apverify.errors import TimeLimitExceeded

    delay = max(deadline - time.time(), 0.0) + max(WALL_CLOCK_GRACE, 0.1 * (limits.max_seconds or 0))
    started = time.monotonic()
    old_delay, old_interval = signal.getitimer(signal.ITIMER_REAL)
    if old_delay and old_delay <= delay:       # the caller's alarm comes first: leave it alone
        yield
        return

    def stop(signum, frame):
        raise TimeLimitExceeded(resources.time_message(limits, "the work (between two of the engines' polls)"),
                                seconds=limits.max_seconds)

    old_handler = signal.signal(signal.SIGALRM, stop)
    signal.setitimer(signal.ITIMER_REAL, delay)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old_handler)
        if old_delay:
            left = old_delay - (time.monotonic() - started)
            signal.setitimer(signal.ITIMER_REAL, max(left, 1e-3), old_interval)


#: A write that failed for lack of room or rights (the output's fault, not a bug): exit 2, one line.
_WRITE_ERRNOS = frozenset(getattr(errno, n) for n in ("ENOSPC", "EDQUOT", "EFBIG", "EROFS") if hasattr(errno, n))


def _one_line(exc: BaseException) -> str:
    """The message of an input error on one line; ``FILE: reason`` for an OSError about a file.

    An echoed input is cut (:func:`_cut_long_tokens`): a 4 KB token is named, not repeated.
    """
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        return _cut_long_tokens(f"{exc.filename}: {exc.strerror}")
    return _cut_long_tokens(" ".join(str(exc).split()))


#: Characters of a quoted token kept in a message; longer ones end in ``... (N characters)``.
ECHO_QUOTED = 60
#: Characters of an unquoted token (a path, a number) kept in a message.
ECHO_BARE = 300
_QUOTED_TOKEN = re.compile("'[^'\n]{%d,}'|\"[^\"\n]{%d,}\"" % (ECHO_QUOTED + 20, ECHO_QUOTED + 20))
_BARE_TOKEN = re.compile(r"[^\s'\"]{%d,}" % (ECHO_BARE + 1))


def _cut_long_tokens(message: str) -> str:
    """``message`` with quoted tokens over ~:data:`ECHO_QUOTED` characters and bare ones over
    :data:`ECHO_BARE` cut, each saying how long it was."""
    def quoted(m):
        token = m.group(0)
        return f"{token[:ECHO_QUOTED + 1]}{token[0]}... ({len(token) - 2} characters)"

    def bare(m):
        token = m.group(0)
        end = ":" if token.endswith(":") else ""   # FILE: reason
        return f"{token[:ECHO_BARE]}... ({len(token) - len(end)} characters){end}"

    return _BARE_TOKEN.sub(bare, _QUOTED_TOKEN.sub(quoted, message))


def _internal() -> int:
    """A bug (or an unexpected failure): the traceback, and exit 3 (never 1, which means "violated")."""
    import traceback

    traceback.print_exc()
    sys.stderr.write("apverify: internal error (exit 3); please report the traceback above\n")
    return EXIT_ERROR


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
