"""Checking values the way a scenario file's are checked, whoever supplies them.

The YAML loader, ``Scenario.with_pso`` and ``PSOSettings(...)`` all go through these
parsers, so a value is refused with the same one line whichever way it arrives:
``three.yaml: obstacles[2].size: expected two positive numbers, got [1, -1]``.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import Field
from typing import Any, Callable, Iterable, Mapping

from .errors import ScenarioError
from .text import shown

__all__ = [
    "MAX_MAGNITUDE", "PARSERS", "Fields", "boolean", "check_settings", "choice", "count", "fraction", "grid", "inertia",
    "is_number", "number", "pair", "parse_pso", "parse_pso_changes", "pso_keys", "string",
]

# Larger numbers overflow the path cost (squares of coordinates, penalties times lengths) or
# leave no precision for a path: refused, not run into inf and NaN.
MAX_MAGNITUDE = 1e12


class Fields:
    """Reads one mapping, reporting problems with the file and the field path."""

    def __init__(self, source: str, path: str, data: Any, allowed: tuple[str, ...]):
        self.source, self.path = source, path
        if not isinstance(data, Mapping):
            self.fail(path or "(top level)", "expected a mapping", data)
        for key in data:
            if key not in allowed:
                close = difflib.get_close_matches(str(key)[:100], allowed, n=1)
                hint = f"did you mean '{close[0]}'?" if close else f"expected one of {', '.join(allowed)}"
                self.fail(self.child(shown(key, 40).strip("'")), f"unknown key ({hint})")
        self.data = data

    def child(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def fail(self, where: str, expected: str, got: Any = ...) -> None:
        value = "" if got is ... else f", got {shown(got)}"
        raise ScenarioError(f"{self.source}: {where}: {expected}{value}")

    def get(self, key: str, parse, default: Any = ..., required: bool = False) -> Any:
        if key not in self.data:
            if required:
                self.fail(self.child(key), "missing required key")
            return default
        return parse(self, self.child(key), self.data[key])


def is_number(value: Any) -> bool:
    """A finite int or float of magnitude at most :data:`MAX_MAGNITUDE` (bool is no number)."""
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return False
    try:
        return math.isfinite(value) and abs(value) <= MAX_MAGNITUDE
    except OverflowError:  # an integer too large for a float
        return False


def number(f: Fields, where: str, value: Any, minimum: float | None = None, positive: bool = False) -> float:
    if not is_number(value):
        numeric = isinstance(value, (int, float)) and not isinstance(value, bool)
        f.fail(where, f"expected a number of magnitude at most {MAX_MAGNITUDE:g}" if numeric else "expected a number",
               value)
    if positive and value <= 0:
        f.fail(where, "expected a positive number", value)
    if minimum is not None and value < minimum:
        f.fail(where, f"expected a number >= {minimum:g}", value)
    return float(value)


# Counts are stored as 32-bit integers by the recordings (seeds: 64-bit), and nothing larger is a run.
MAX_COUNT = 2**31 - 1
MAX_SEED = 2**63 - 1


def count(f: Fields, where: str, value: Any, minimum: int = 1, maximum: int = MAX_COUNT) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        f.fail(where, f"expected a whole number >= {minimum}", value)
    if value > maximum:
        f.fail(where, f"expected a whole number <= {maximum}", value)
    return int(value)


def fraction(f: Fields, where: str, value: Any) -> float:
    if not is_number(value) or not 0 <= value <= 1:
        f.fail(where, "expected a number between 0 and 1", value)
    return float(value)


def pair(f: Fields, where: str, value: Any, positive: bool = False) -> tuple[float, float]:
    what = "two positive numbers" if positive else "two numbers [x, y]"
    if not isinstance(value, (list, tuple)) or len(value) != 2 or not all(map(is_number, value)):
        f.fail(where, f"expected {what}", value)
    if positive and min(value) <= 0:
        f.fail(where, f"expected {what}", value)
    return (float(value[0]), float(value[1]))


def grid(f: Fields, where: str, value: Any) -> tuple[float, float]:
    def side(v: Any) -> bool:
        return isinstance(v, int) and not isinstance(v, bool) and v > 0

    sides = [value] if side(value) else list(value) if isinstance(value, (list, tuple)) and len(value) == 2 else []
    if not sides or not all(map(side, sides)):
        f.fail(where, "expected a positive whole number N or [width, height]", value)
    if max(sides) > MAX_MAGNITUDE:
        f.fail(where, f"expected sides of at most {MAX_MAGNITUDE:g}", value)
    return (float(sides[0]), float(sides[-1]))


def string(f: Fields, where: str, value: Any, empty: bool = False) -> str:
    if not isinstance(value, str) or not (empty or value.strip()):
        f.fail(where, "expected a string" if empty else "expected a non-empty string", value)
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:  # a lone surrogate, e.g. "\\ud800" in the YAML
        f.fail(where, "expected text (valid Unicode)", value)
    return value


def choice(options: tuple[str, ...]):
    def parse(f: Fields, where: str, value: Any) -> str:
        if value not in options:
            f.fail(where, f"expected one of {', '.join(options)}", value)
        return value

    return parse


def boolean(f: Fields, where: str, value: Any) -> bool:
    if not isinstance(value, bool):
        f.fail(where, "expected true or false", value)
    return value


def inertia(f: Fields, where: str, value: Any) -> tuple[float, float]:
    if is_number(value):
        return (number(f, where, value, minimum=0), float(value))
    if not isinstance(value, Mapping):
        f.fail(where, "expected a number or {start: number, end: number}", value)
    sub = Fields(f.source, where, value, ("start", "end"))
    start = sub.get("start", lambda s, w, v: number(s, w, v, minimum=0), required=True)
    end = sub.get("end", lambda s, w, v: number(s, w, v, minimum=0), required=True)
    return (start, end)


# The parsers a PSO setting can name in its metadata (psoviz.scenario.setting).
PARSERS: dict[str, Callable[..., Any]] = {
    "count": count,
    "number": number,
    "positive": lambda f, where, value: number(f, where, value, positive=True),
    "fraction": fraction,
    "bool": boolean,
    "choice": lambda f, where, value, choices: choice(choices)(f, where, value),
    "inertia": inertia,
}


def pso_keys(settings: Iterable[Field[Any]]) -> dict[str, list[Field[Any]]]:
    """The YAML keys of the PSO settings, in field order, each with the fields it fills."""
    keys: dict[str, list[Field[Any]]] = {}
    for f in settings:
        keys.setdefault(f.metadata.get("key", f.name), []).append(f)
    return keys


def _parser(setting: Field[Any]) -> Callable[[Fields, str, Any], Any]:
    """The parser a setting names in its metadata, with the options it gives it."""
    options = {k: v for k, v in setting.metadata.items() if k not in ("parse", "key")}
    parser = PARSERS[setting.metadata["parse"]]
    return lambda f, where, value: parser(f, where, value, **options)


def parse_pso(f: Fields, where: str, value: Any, settings: Iterable[Field[Any]]) -> dict[str, Any]:
    """The ``pso:`` mapping of a file: every key parsed, the missing ones at their defaults."""
    keys = pso_keys(settings)
    sub = Fields(f.source, where, value, tuple(keys))
    out: dict[str, Any] = {}
    for key, group in keys.items():
        defaults = tuple(g.default for g in group)
        parsed = sub.get(key, _parser(group[0]), defaults if len(group) > 1 else defaults[0])
        out.update(zip((g.name for g in group), parsed if len(group) > 1 else (parsed,)))
    return out


def parse_pso_changes(changes: Mapping[str, Any], settings: Iterable[Field[Any]], source: str) -> dict[str, Any]:
    """The fields that PSO ``changes`` (spelled as in a file: ``inertia=0.5``, ``c1=1.7``) set.

    Unknown keys get the file's "did you mean" line; every value goes through its setting's parser.
    """
    keys = pso_keys(settings)
    sub = Fields(source, "pso", changes, tuple(keys))
    out: dict[str, Any] = {}
    for key in changes:
        group = keys[key]
        parsed = sub.get(key, _parser(group[0]))
        out.update(zip((g.name for g in group), parsed if len(group) > 1 else (parsed,)))
    return out


def check_settings(settings: Any, source: str) -> None:
    """Refuse PSO settings built directly (``PSOSettings(particles=0)``) as the file would."""
    f = Fields(source, "pso", {}, ())
    for field in settings.__dataclass_fields__.values():
        kind = field.metadata.get("parse")
        if kind is None:
            continue
        value = getattr(settings, field.name)
        if kind == "inertia":  # one number per field here; the file spells both as `inertia`
            number(f, f"pso.{field.name}", value, minimum=0)
        else:
            _parser(field)(f, f"pso.{field.name}", value)
