"""Errors a user can cause, each with the exit code the command line maps it to (DESIGN.md)."""

from __future__ import annotations


class ToolpathError(Exception):
    """Base class: an error that is the user's to fix, never a bug."""

    exit_code = 1


class UsageError(ToolpathError, ValueError):
    """Options that contradict each other or ask for something impossible (exit 2).

    A ``ValueError`` too, so that library callers can catch it as one.
    """

    exit_code = 2


class InputError(ToolpathError, ValueError):
    """Bad input data (exit 3). The message names the source, the line and, where it helps, the column.

    A ``ValueError`` too, so that library callers can catch it as one.
    """

    exit_code = 3

    def __init__(self, message: str, source: str | None = None, line: int | None = None,
                 column: int | None = None):
        self.message = message
        self.source = source
        self.line = line
        self.column = column
        super().__init__(str(self))

    def __str__(self) -> str:
        where = self.source or "<input>"
        if self.line:
            where += f":{self.line}"
            if self.column:
                where += f":{self.column}"
        return f"{where}: {self.message}"


class NotCertifiedError(ToolpathError):
    """The curve could not be certified and the policy said so (exit 4)."""

    exit_code = 4
