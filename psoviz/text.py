"""Text for one-line messages and terminals: values cut short, control characters escaped."""

from __future__ import annotations

import unicodedata
from typing import Any

__all__ = ["SHOWN_CHARACTERS", "printable", "shown"]

SHOWN_CHARACTERS = 60


def printable(text: str) -> str:
    """``text`` with control characters escaped (``\\n``, ``\\x1b``), safe to print on one line."""
    if not any(unicodedata.category(ch)[0] == "C" for ch in text):
        return text
    return "".join(
        ch if unicodedata.category(ch)[0] != "C" else ch.encode("unicode_escape").decode("ascii")
        for ch in text
    )


def shown(value: Any, limit: int = SHOWN_CHARACTERS) -> str:
    """``value`` as a message shows it (lists in brackets, strings quoted), cut to about ``limit``.

    Walks only as much of the value as it shows, so an alias tree with billions of leaves
    costs no more than a short list.
    """
    parts: list[str] = []
    budget = [limit]

    def emit(text: str) -> bool:
        if budget[0] <= 0:
            return False
        if len(text) > budget[0]:
            text = text[: budget[0]]
        parts.append(text)
        budget[0] -= len(text)
        return budget[0] > 0

    def walk(item: Any, depth: int) -> bool:
        if isinstance(item, (list, tuple)):
            if depth >= 4:
                return emit("[...]")
            if not emit("["):
                return False
            for i, element in enumerate(item):
                if (i and not emit(", ")) or not walk(element, depth + 1):
                    return False
            return emit("]")
        if isinstance(item, dict):
            return emit("{...}")
        if isinstance(item, str):
            return emit(printable(repr(item[: limit + 2])))
        if item is None:
            return emit("nothing")
        if isinstance(item, int) and item.bit_length() > 200:  # str() of a huge int is slow, or refused
            return emit(f"an integer of about {int(item.bit_length() * 0.30103) + 1} digits")
        return emit(printable(str(item)[: limit + 2]))

    complete = walk(value, 0)
    text = "".join(parts)
    return text if complete else text + "..."
