"""Errors that the ``apverify`` command reports as exit 2 with a one-line message."""

from __future__ import annotations

from apverify.model import ModelError

__all__ = ["UsageError", "FormatError", "ModelError", "INPUT_ERRORS"]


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


#: Exceptions that mean "bad input" (exit 2), never a bug.
INPUT_ERRORS = (UsageError, FormatError, ModelError, FileNotFoundError, IsADirectoryError,
                PermissionError)
