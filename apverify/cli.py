"""The ``apverify`` command.

Subcommands are the modules of :mod:`apverify.commands`. :func:`main` returns the exit code
(0 success, 1 a checked claim was violated, 2 bad input or usage) instead of exiting, so tests
can call it; the console script exits with it. Bad input is reported as one line on stderr,
``apverify: error: ...``, without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from apverify import __version__
from apverify.errors import INPUT_ERRORS

__all__ = ["main", "build_parser", "EXIT_OK", "EXIT_VIOLATED", "EXIT_USAGE"]

EXIT_OK, EXIT_VIOLATED, EXIT_USAGE = 0, 1, 2


class _UsageExit(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse prints the usage block otherwise)
        raise _UsageExit(f"{message} (see '{self.prog} --help')")


def _command_modules():
    from apverify import commands

    mods = []
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        mods.append(importlib.import_module(f"apverify.commands.{info.name}"))
    return mods


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="apverify", description="Active-perception POMDPs under test "
                     "(Satsangi, Whiteson, Oliehoek, Spaan).")
    parser.add_argument("--version", action="version", version=f"apverify {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for mod in _command_modules():
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
        mod.configure(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv=None) -> int:
    """Run the command line ``argv`` (``sys.argv[1:]`` by default); return the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if getattr(args, "_run", None) is None:
            parser.print_help(sys.stderr)
            return EXIT_USAGE
        return int(args._run(args))
    except SystemExit as exc:  # --help, --version, --list: argparse's own clean exits
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else EXIT_USAGE)
    except _UsageExit as exc:
        sys.stderr.write(f"apverify: error: {exc}\n")
        return EXIT_USAGE
    except INPUT_ERRORS as exc:
        msg = str(exc).replace("\n", " ")
        sys.stderr.write(f"apverify: error: {msg}\n")
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write("apverify: interrupted\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
