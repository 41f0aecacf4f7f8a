"""One wording for a recording that cannot be read: the path, then the reader's first line."""

from __future__ import annotations

from pathlib import Path

from ..errors import RecordingError

__all__ = ["failure", "first_line", "short_reason"]


def failure(path: Path, what: str) -> RecordingError:
    """``<path>: <what>``, the error every reader raises."""
    return RecordingError(f"{path}: {what}")


def first_line(exc: BaseException) -> str:
    """The first line of a reader's message: Rerun's run to several lines and repeat the path."""
    text = str(exc).strip().splitlines()
    message = text[0] if text else type(exc).__name__
    return message.replace("Failed to read RRD file at ", "").strip()


def short_reason(exc: BaseException) -> str:
    """``ExceptionType: first line``: the mcap library's exceptions say little without their type."""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__
