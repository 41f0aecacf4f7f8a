"""Scenario files: YAML read and validated once into a :class:`~psoviz.scenario.Scenario`.

Loading checks every field and raises :class:`~psoviz.errors.ScenarioError` with one line
naming the file, the field path and what was expected, e.g.
``three.yaml: obstacles[2].size: expected two positive numbers, got [1, -1]``.
The PSO settings' keys, defaults and parsers come from :class:`~psoviz.scenario.PSOSettings`.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import Field, fields
from pathlib import Path
from typing import Any, Callable, Mapping

import yaml

from .errors import ScenarioError
from .scenario import Obstacle, PSOSettings, Scenario, show_value

__all__ = ["load_scenario", "parse_scenario"]


class _Fields:
    """Reads one mapping, reporting problems with the file and the field path."""

    def __init__(self, source: str, path: str, data: Any, allowed: tuple[str, ...]):
        self.source, self.path = source, path
        if not isinstance(data, Mapping):
            self.fail(path or "(top level)", "expected a mapping", data)
        for key in data:
            if key not in allowed:
                close = difflib.get_close_matches(str(key), allowed, n=1)
                hint = f"did you mean '{close[0]}'?" if close else f"expected one of {', '.join(allowed)}"
                self.fail(self.child(str(key)), f"unknown key ({hint})")
        self.data = data

    def child(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def fail(self, where: str, expected: str, got: Any = ...) -> None:
        shown = "" if got is ... else f", got {show_value(got)}"
        raise ScenarioError(f"{self.source}: {where}: {expected}{shown}")

    def get(self, key: str, parse, default: Any = ..., required: bool = False) -> Any:
        if key not in self.data:
            if required:
                self.fail(self.child(key), "missing required key")
            return default
        return parse(self, self.child(key), self.data[key])


def _is_number(value: Any) -> bool:
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:  # an integer too large for a float
        return False


def _number(f: _Fields, where: str, value: Any, minimum: float | None = None, positive: bool = False) -> float:
    if not _is_number(value):
        f.fail(where, "expected a number", value)
    if positive and value <= 0:
        f.fail(where, "expected a positive number", value)
    if minimum is not None and value < minimum:
        f.fail(where, f"expected a number >= {minimum:g}", value)
    return float(value)


def _count(f: _Fields, where: str, value: Any, minimum: int = 1) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        f.fail(where, f"expected a whole number >= {minimum}", value)
    return int(value)


def _fraction(f: _Fields, where: str, value: Any) -> float:
    if not _is_number(value) or not 0 <= value <= 1:
        f.fail(where, "expected a number between 0 and 1", value)
    return float(value)


def _pair(f: _Fields, where: str, value: Any, positive: bool = False) -> tuple[float, float]:
    what = "two positive numbers" if positive else "two numbers [x, y]"
    if not isinstance(value, (list, tuple)) or len(value) != 2 or not all(map(_is_number, value)):
        f.fail(where, f"expected {what}", value)
    if positive and min(value) <= 0:
        f.fail(where, f"expected {what}", value)
    return (float(value[0]), float(value[1]))


def _grid(f: _Fields, where: str, value: Any) -> tuple[float, float]:
    if isinstance(value, int) and not isinstance(value, bool):
        if value <= 0:
            f.fail(where, "expected a positive whole number N or [width, height]", value)
        return (float(value), float(value))
    if isinstance(value, (list, tuple)) and len(value) == 2 and all(
        isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in value
    ):
        return (float(value[0]), float(value[1]))
    f.fail(where, "expected a positive whole number N or [width, height]", value)
    raise AssertionError("unreachable")


def _string(f: _Fields, where: str, value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        f.fail(where, "expected a non-empty string", value)
    return value


def _choice(options: tuple[str, ...]):
    def parse(f: _Fields, where: str, value: Any) -> str:
        if value not in options:
            f.fail(where, f"expected one of {', '.join(options)}", value)
        return value

    return parse


def _bool(f: _Fields, where: str, value: Any) -> bool:
    if not isinstance(value, bool):
        f.fail(where, "expected true or false", value)
    return value


def _inertia(f: _Fields, where: str, value: Any) -> tuple[float, float]:
    if _is_number(value):
        return (_number(f, where, value, minimum=0), float(value))
    sub = _Fields(f.source, where, value, ("start", "end"))
    start = sub.get("start", lambda s, w, v: _number(s, w, v, minimum=0), required=True)
    end = sub.get("end", lambda s, w, v: _number(s, w, v, minimum=0), required=True)
    return (start, end)


def _obstacle(f: _Fields, where: str, value: Any) -> Obstacle:
    sub = _Fields(f.source, where, value, ("center", "size"))
    center = sub.get("center", _pair, required=True)
    size = sub.get("size", lambda s, w, v: _pair(s, w, v, positive=True), default=(1.0, 1.0))
    return Obstacle(center=center, size=size)


def _obstacles(f: _Fields, where: str, value: Any) -> tuple[Obstacle, ...]:
    if value is None:
        return ()
    if not isinstance(value, list):
        f.fail(where, "expected a list of obstacles", value)
    return tuple(_obstacle(f, f"{where}[{i}]", item) for i, item in enumerate(value))


# The parsers a PSO setting can name in its metadata (psoviz.scenario.setting).
_PARSERS: dict[str, Callable[..., Any]] = {
    "count": _count,
    "number": _number,
    "positive": lambda f, where, value: _number(f, where, value, positive=True),
    "fraction": _fraction,
    "bool": _bool,
    "choice": lambda f, where, value, choices: _choice(choices)(f, where, value),
    "inertia": _inertia,
}


def _pso_keys() -> dict[str, list[Field[Any]]]:
    """The YAML keys of the PSO settings, in field order, each with the fields it fills."""
    keys: dict[str, list[Field[Any]]] = {}
    for f in fields(PSOSettings):
        keys.setdefault(f.metadata.get("key", f.name), []).append(f)
    return keys


def _pso(f: _Fields, where: str, value: Any) -> dict[str, Any]:
    keys = _pso_keys()
    sub = _Fields(f.source, where, value, tuple(keys))
    out: dict[str, Any] = {}
    for key, group in keys.items():
        options = {k: v for k, v in group[0].metadata.items() if k not in ("parse", "key")}
        parser = _PARSERS[group[0].metadata["parse"]]
        parse = lambda s, w, v, parser=parser, options=options: parser(s, w, v, **options)  # noqa: E731
        defaults = tuple(g.default for g in group)
        parsed = sub.get(key, parse, defaults if len(group) > 1 else defaults[0])
        out.update(zip((g.name for g in group), parsed if len(group) > 1 else (parsed,)))
    return out


def parse_scenario(data: Any, source: str = "<scenario>") -> Scenario:
    """Validate already-parsed YAML data into a Scenario."""
    if data is None:
        raise ScenarioError(f"{source}: the file is empty (expected a scenario mapping)")
    top = _Fields(
        source, "", data, ("name", "description", "grid", "start", "goal", "obstacles", "robot", "pso")
    )
    name = top.get("name", _string, required=True)
    description = top.get("description", lambda s, w, v: v if isinstance(v, str) else s.fail(w, "expected a string", v), "")
    width, height = top.get("grid", _grid, required=True)
    start = top.get("start", _pair, required=True)
    goal = top.get("goal", _pair, required=True)
    obstacles = top.get("obstacles", _obstacles, ())
    robot = top.get("robot", lambda s, w, v: _Fields(s.source, w, v, ("clearance",)), None)
    clearance = robot.get("clearance", lambda s, w, v: _number(s, w, v, minimum=0), 0.0) if robot else 0.0
    pso = PSOSettings(**top.get("pso", _pso, {}))
    scenario = Scenario(
        name=name, description=description, width=width, height=height, start=start, goal=goal,
        obstacles=obstacles, clearance=clearance, pso=pso, source=source,
    )
    scenario.check_geometry()
    return scenario


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file."""
    path = Path(path)
    source = path.name
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ScenarioError(f"{path}: is a directory, expected a scenario YAML file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot read ({exc})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}: " if mark is not None else ""
        problem = getattr(exc, "problem", None) or "invalid syntax"
        raise ScenarioError(f"{source}: {where}not valid YAML ({problem})") from None
    return parse_scenario(data, source=source)
