"""Optimizers psoviz can drive and record: its own, the paper's, pyswarms', or a user's.

``psoviz.plan(scenario, optimizer="paper")`` or ``optimizer=MyPSO()``; the interface is
:class:`~psoviz.optimizers.base.Optimizer`, the names are in :mod:`psoviz.optimizers.registry`.
The registry is imported eagerly (the CLI lists its names at start-up without numpy); the
rest on first use.
"""

from __future__ import annotations

import importlib
from typing import Any

from .registry import BUILTIN_NAMES, DEFAULT, default_description, describe, names, register, resolve

_LAZY = {
    "Optimizer": "base", "Problem": "base", "iteration_limit": "base",
    "first_state": "states", "next_state": "states",
    "PsovizPSO": "native", "PaperPSO": "native", "PyswarmsPSO": "pyswarms_backend",
}

__all__ = ["BUILTIN_NAMES", "DEFAULT", "default_description", "describe", "names", "register", "resolve", *sorted(_LAZY)]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f".{module}", __name__), name)
