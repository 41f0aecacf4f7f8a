"""One error tree for psoviz.

Every error a user can cause derives from :class:`PsovizError` and carries a
message that stands on its own as one line. The CLI maps each kind to an exit
code; library callers can catch either the psoviz kind or the builtin base.
"""

from __future__ import annotations


class PsovizError(Exception):
    """Base of every error psoviz raises on purpose."""

    exit_code = 1


class ScenarioError(PsovizError, ValueError):
    """A scenario file is missing, unreadable or invalid."""

    exit_code = 2


class InputError(PsovizError, ValueError):
    """A command-line or API argument is invalid (bad option, unreadable file)."""

    exit_code = 2


class RecordingError(PsovizError, OSError):
    """A recording cannot be written, read or is not a psoviz recording."""

    exit_code = 2


class NoPathError(PsovizError):
    """No collision-free path exists, or PSO found none."""

    exit_code = 3


class UnreachableGoalError(NoPathError):
    """No collision-free path exists at all (the exact optimum says so); ``scenario`` is the problem's name."""

    def __init__(self, message: str, scenario: str):
        super().__init__(message)
        self.scenario = scenario


class RenderError(PsovizError, RuntimeError):
    """The headless viewer cannot run or cannot take a picture."""

    exit_code = 2


class NoAdapterError(RenderError):
    """No graphics adapter: the viewer cannot render on this machine at all."""


def unreadable(path: object, exc: OSError, expected: str) -> str:
    """The one line for a file psoviz was asked to read and could not open."""
    if isinstance(exc, FileNotFoundError):
        return f"{path}: no such file"
    if isinstance(exc, IsADirectoryError):
        return f"{path}: is a directory, expected {expected}"
    return f"{path}: cannot read ({exc.strerror or exc})"
