"""Errors a user can cause, each with the exit code the command line maps it to (DESIGN.md)."""

from __future__ import annotations

__all__ = ["InputError", "NotCertifiedError", "ToolpathError", "UsageError"]


class ToolpathError(Exception):
    """Base class: an error that is the user's to fix, never a bug.

    Examples
    --------
    >>> import toolpath
    >>> try:
    ...     toolpath.smooth([[0, 0], [1, 1]], corners="maybe")
    ... except toolpath.ToolpathError as exc:
    ...     print(exc.exit_code, exc)
    2 corners must be one of 'split', 'error', 'ignore', got 'maybe'
    """

    exit_code = 1


class UsageError(ToolpathError, ValueError):
    """Options that contradict each other or ask for something impossible (exit 2).

    A ``ValueError`` too, so that library callers can catch it as one.

    Examples
    --------
    >>> import toolpath
    >>> try:
    ...     toolpath.smooth([[0, 0], [1, 1]], step=-1)
    ... except ValueError as exc:
    ...     print(type(exc).__name__, exc)
    UsageError step must be a positive finite number, got -1
    """

    exit_code = 2


class InputError(ToolpathError, ValueError):
    """Bad input data (exit 3). The message names the source, the line and, where it helps, the column.

    A ``ValueError`` too, so that library callers can catch it as one.

    Examples
    --------
    >>> str(InputError("non-numeric field 'a'", "path.csv", 3, 2))
    "path.csv:3:2: non-numeric field 'a'"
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
    """The curve could not be certified and the policy said so (exit 4).

    Not a ``ValueError``: the parameters are fine, the path is what breaks a rule.

    Examples
    --------
    >>> import toolpath
    >>> toolpath.smooth([[0, 0], [10, 0], [0, 1]], corners="error")
    Traceback (most recent call last):
    ...
    toolpath.errors.NotCertifiedError: 1 corner at or below 60° (adjacent rule, §5): waypoint 1 (5.7°)
    """

    exit_code = 4
