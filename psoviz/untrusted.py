"""Reading text nobody vetted: a scenario file may be huge, endless, deeply nested or a YAML bomb.

Each guard turns a way of exhausting memory, time or the stack into one line saying what
was wrong, before the expensive step: the size is checked before reading, the nesting and
the aliases while composing the YAML (before any Python object is built), and values are
shown in messages cut short, never expanded (:func:`psoviz.text.shown`: a "billion laughs"
alias tree is small as YAML and astronomically large as text).
"""

from __future__ import annotations

import os
import stat
from typing import Any

import yaml

__all__ = ["MAX_ALIASES", "MAX_DEPTH", "MAX_FILE_BYTES", "UntrustedInputError", "load_yaml", "read_text"]

MAX_FILE_BYTES = 16 * 1024 * 1024  # a 10,000-obstacle map is about 0.4 MB
MAX_DEPTH = 64  # the deepest scenario structure is 4 levels
MAX_ALIASES = 10_000


class UntrustedInputError(ValueError):
    """The input is refused as a whole; the message says why, without the file's name."""


def read_text(path: str | os.PathLike[str], limit: int = MAX_FILE_BYTES) -> str:
    """The file's text, if it is a file of at most ``limit`` bytes of UTF-8.

    Not-regular files (a pipe, ``/dev/zero``) are read up to ``limit`` and refused past it.
    Raises :class:`UntrustedInputError` for what the file holds and ``OSError`` for reaching it.
    """
    with open(path, "rb") as stream:
        info = os.fstat(stream.fileno())
        if stat.S_ISDIR(info.st_mode):
            raise IsADirectoryError(21, "is a directory", str(path))
        if stat.S_ISREG(info.st_mode) and info.st_size > limit:
            raise UntrustedInputError(f"{_megabytes(info.st_size)}, more than a scenario file may hold "
                                      f"({_megabytes(limit)})")
        data = stream.read(limit + 1)
    if len(data) > limit:
        raise UntrustedInputError(f"more than a scenario file may hold ({_megabytes(limit)}): "
                                  "an endless or huge input")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise UntrustedInputError(f"not UTF-8 text (byte {exc.start})") from None


def _megabytes(size: int) -> str:
    return f"{size / 1e6:.1f} MB"


class _GuardedLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses deep nesting and alias bombs while composing."""

    def __init__(self, stream: str):
        super().__init__(stream)
        self._path: list[str] = []  # the keys and indices down to the node being composed
        self._aliases = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_ALIASES:
                raise UntrustedInputError(f"{self._where()}more than {MAX_ALIASES} YAML aliases")
        # A mapping's value is composed with its key node as the index, a list item with a number.
        step = f"[{index}]" if isinstance(index, int) else str(getattr(index, "value", ""))[:40]
        self._path.append(step)
        try:
            if len(self._path) > MAX_DEPTH:
                raise UntrustedInputError(f"{self._where()}nested more than {MAX_DEPTH} levels deep")
            return super().compose_node(parent, index)
        finally:
            self._path.pop()

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        # YAML lets a key repeat and keeps the last; in a scenario that hides a mistake.
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else None
            if key is not None and key in seen:
                raise UntrustedInputError(f"line {key_node.start_mark.line + 1}: the key "
                                          f"{str(key)[:40]!r} appears twice in one mapping")
            seen.add(key)
        return super().construct_mapping(node, deep=deep)

    def _where(self) -> str:
        keys = [step for step in self._path[1:4] if step]  # [0] is the document itself
        if not keys:
            return ""
        joined = "".join(k if k.startswith("[") else f".{k}" for k in keys).lstrip(".")
        return f"{joined}{'...' if len(self._path) > 4 else ''}: "


def load_yaml(text: str) -> Any:
    """``yaml.safe_load`` with the guards; raises :class:`UntrustedInputError` or ``yaml.YAMLError``."""
    loader = _GuardedLoader(text)
    try:
        return loader.get_single_data()
    except RecursionError:  # the scanner's own recursion, before a node is composed
        raise UntrustedInputError(f"nested more than {MAX_DEPTH} levels deep") from None
    finally:
        loader.dispose()
