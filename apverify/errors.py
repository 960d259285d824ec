"""Errors that the ``apverify`` command reports as exit 2 with a one-line message."""

from __future__ import annotations

from apverify.conventions import ConventionError
from apverify.expr import ExpressionError
from apverify.model import ModelError

__all__ = ["ConventionError", "UsageError", "FormatError", "ModelError", "ExpressionError", "ResourceLimitExceeded",
           "TreeTooLarge", "Interrupted", "PolicyError", "TimeLimitExceeded", "INPUT_ERRORS"]


class UsageError(ValueError):
    """Bad arguments or an unknown name (a claim, a solver, a generator)."""


class FormatError(ValueError):
    """A model file that does not parse.

    The message names the file, the line (when known) and what was expected.
    """

    def __init__(self, path, line: int | None, message: str):
        self.path = str(path)
        self.line = line
        self.detail = message
        where = self.path if line is None else f"{self.path}:{line}"
        super().__init__(f"{where}: {message}")


class PolicyError(Exception):
    """A policy a user named (``--policy``, ``-o policy=``) that cannot be loaded or returned
    something that is not an action, raised or exited (:mod:`apverify.user_policy`).

    Not a ``ValueError``: code that handles a model's ``ValueError`` (an undecided hypothesis, a
    fallback) must not swallow the user's error; the command reports it (exit 2, one line).
    """


class ResourceLimitExceeded(ValueError):
    """A request whose size (memory, nodes, work) exceeds a stated limit; refused, never attempted."""


class TimeLimitExceeded(Exception):
    """Work stopped at the wall-clock limit ``--max-seconds`` (:func:`apverify.resources.poll`).

    Raised by the engine's loop that polls the deadline once it has passed: ``completed`` says
    what was done (e.g. "horizons 0..3 of 6"), ``seconds`` the limit. Exit 2 like every limit,
    one line. Not a ``ValueError`` (nor a :class:`ResourceLimitExceeded`, which checks catch to
    fall back to another method): nothing between the engine and the command may swallow it.
    """

    def __init__(self, message: str, *, seconds: float | None = None, completed: str | None = None):
        self.seconds, self.completed = seconds, completed
        super().__init__(message)


class TreeTooLarge(ResourceLimitExceeded):
    """A belief or policy tree would exceed ``max_nodes`` at some level.

    The one tree-size error of apverify: every exact engine raises it, every check catches it.
    ``depth`` (levels already built), ``nodes`` (the level's size) and ``max_nodes`` are set when
    known.
    """

    def __init__(self, message: str, *, depth: int | None = None, nodes: int | None = None,
                 max_nodes: int | None = None):
        self.depth, self.nodes, self.max_nodes = depth, nodes, max_nodes
        super().__init__(message)


class Interrupted(KeyboardInterrupt):
    """A horizon-by-horizon solve stopped by the user (Ctrl-C, SIGINT) between or inside a horizon.

    A ``KeyboardInterrupt`` (code that does not know it stops as before), carrying the work done:
    ``partial`` is the :class:`~apverify.results.SolveResult` of the horizons completed (its
    ``horizon`` the last one, ``stats["interrupted"]`` True), ``requested`` the horizon asked for.
    """

    def __init__(self, partial, requested: int):
        self.partial, self.requested = partial, int(requested)
        super().__init__(f"interrupted after horizon {partial.horizon} of {self.requested}")


#: Exceptions that mean "bad input" (exit 2), never a bug.
INPUT_ERRORS = (UsageError, FormatError, ModelError, ConventionError, ExpressionError, PolicyError,
                FileNotFoundError, IsADirectoryError, PermissionError)
