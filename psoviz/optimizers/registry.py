"""Optimizers by name: the built-in ones and any a user registers.

    from psoviz.optimizers import register, resolve
    register("my-pso", MyPSO)              # a factory: called with no arguments for each run
    psoviz.plan(scenario, optimizer="my-pso")

Light to import (the CLI lists the names at start-up): an optimizer's module loads only when
one is made.
"""

from __future__ import annotations

import importlib
import json
from typing import Any, Callable

from ..errors import InputError
from ..text import shown

__all__ = ["BUILTIN_NAMES", "DEFAULT", "default_description", "describe", "names", "recorded_settings", "register",
           "resolve"]

DEFAULT = "psoviz"
# name -> (module of psoviz.optimizers, factory in it, its arguments)
_BUILTINS: dict[str, tuple[str, str, tuple[Any, ...]]] = {
    "psoviz": ("native", "PsovizPSO", ()),
    "paper": ("native", "PaperPSO", ()),
    "pyswarms-global": ("pyswarms_backend", "PyswarmsPSO", ("global",)),
    "pyswarms-local": ("pyswarms_backend", "PyswarmsPSO", ("local",)),
}
BUILTIN_NAMES = tuple(_BUILTINS)
_REGISTERED: dict[str, Callable[[], Any]] = {}
_METHODS = ("settings", "initialize", "step")


def names() -> tuple[str, ...]:
    """Every optimizer name ``resolve`` knows: the built-in ones, then the registered ones."""
    return BUILTIN_NAMES + tuple(n for n in _REGISTERED if n not in _BUILTINS)


def register(name: str, factory: Callable[[], Any]) -> None:
    """Make ``name`` stand for ``factory()`` (a class or a function making an optimizer).

    A built-in name cannot be taken; registering a name again replaces its factory.
    """
    if not isinstance(name, str) or not name.strip() or name != name.strip():
        raise InputError(f"optimizer name: expected a non-empty name without surrounding spaces, got {shown(name)}")
    if name in _BUILTINS:
        raise InputError(f"optimizer name {name!r} is built in; choose another")
    if not callable(factory):
        raise InputError(f"optimizer {name!r}: expected a factory (a class or function), got {shown(factory)}")
    _REGISTERED[name] = factory


def resolve(optimizer: Any = None, where: str = "optimizer") -> Any:
    """The optimizer object for ``optimizer``: None (the default), a name, or an object itself.

    Raises :class:`~psoviz.errors.InputError` naming ``where`` for an unknown name, an object
    missing part of the interface, or a built-in whose package is not installed.
    """
    if optimizer is None:
        optimizer = DEFAULT
    if isinstance(optimizer, str):
        if optimizer in _BUILTINS:
            module, factory, arguments = _BUILTINS[optimizer]
            made = getattr(importlib.import_module(f"{__package__}.{module}"), factory)(*arguments)
        elif optimizer in _REGISTERED:
            made = _REGISTERED[optimizer]()
        else:
            raise InputError(f"{where}: expected one of {', '.join(names())}, got {shown(optimizer)}")
        return _checked(made, f"{where} {optimizer!r}")
    return _checked(optimizer, where)


def recorded_settings(text: str | None) -> Any:
    """An optimizer's settings from the JSON a recording holds: ``{}`` when there is none (files from
    before recordings named their optimizer were psoviz's planner's), the text itself if not JSON."""
    if not text:
        return {}
    try:
        return json.loads(text)
    except ValueError:
        return text  # shown as written


def default_description() -> dict[str, Any]:
    """:func:`describe` of the default optimizer, psoviz's planner (its settings are the scenario's)."""
    return {"name": DEFAULT, "settings": {}}


def describe(optimizer: Any) -> dict[str, Any]:
    """``{"name": ..., "settings": {...}}``: how runs name their optimizer (--json, the recordings)."""
    return {"name": str(optimizer.name), "settings": dict(optimizer.settings())}


def _checked(optimizer: Any, where: str) -> Any:
    missing = [m for m in _METHODS if not callable(getattr(optimizer, m, None))]
    name = getattr(optimizer, "name", None)
    if missing or not isinstance(name, str) or not name:
        lacks = ", ".join([*([] if isinstance(name, str) and name else ["a name"]), *(f"{m}()" for m in missing)])
        raise InputError(f"{where}: expected an optimizer (name, settings(), initialize(), step()), "
                         f"got {shown(optimizer)} without {lacks}")
    settings = optimizer.settings()
    try:
        json.dumps(settings, sort_keys=True)  # recorded as JSON beside the run
    except (TypeError, ValueError):
        raise InputError(f"{where}: settings() must return a dict of JSON data, got {shown(settings)}") from None
    if not isinstance(settings, dict):
        raise InputError(f"{where}: settings() must return a dict, got {shown(settings)}")
    return optimizer
