"""Errors of the application itself (sessions, jobs, the server, the viewer), apart from
the core library's (:class:`core.errors.CoreError`): both are said to the user the same
way, one line on the command line and a 4xx status over HTTP."""

from __future__ import annotations

from core.errors import CoreError

__all__ = ["AppError", "P2V_ERRORS"]


class AppError(Exception):
    """Base class of every error the application raises on purpose."""


P2V_ERRORS: tuple[type[Exception], ...] = (CoreError, AppError)
"""What p2v raises on purpose, core or app: caught to tell the user, never a bug's trace."""
