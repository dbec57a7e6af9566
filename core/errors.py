"""The one exception hierarchy of p2v's core library."""

from __future__ import annotations

import os

__all__ = ["CoreError", "FormatError", "ParameterError", "NotFittedError", "DataError",
           "EditError"]


class CoreError(Exception):
    """Base class of every error p2v raises on purpose."""


class FormatError(CoreError):
    """A file could not be read: names the file, the line and what was expected.

    Args:
        message: what was wrong and what was expected.
        path: the file that was being read.
        line: 1-based line number, when the problem has one.
    """

    def __init__(self, message: str, *, path: str | os.PathLike[str] | None = None,
                 line: int | None = None) -> None:
        self.message = message
        self.path = None if path is None else os.fspath(path)
        self.line = line
        where = ""
        if self.path is not None:
            where = self.path + (f":{line}" if line is not None else "") + ": "
        super().__init__(where + message)


class ParameterError(CoreError, ValueError):
    """A parameter has a value outside what is allowed."""


class NotFittedError(CoreError, AttributeError):
    """A learner was used before ``fit``."""


class DataError(CoreError, ValueError):
    """Input data cannot be used as given (too short, NaN, constant...)."""


class EditError(CoreError, ValueError):
    """A vocabulary edit names something that is not there or cannot be done."""
