"""Scenario files: YAML read and validated once into a :class:`~psoviz.scenario.Scenario`.

Loading checks every field and raises :class:`~psoviz.errors.ScenarioError` with one line
naming the file, the field path and what was expected, e.g.
``three.yaml: obstacles[2].size: expected two positive numbers, got [1, -1]``.
The PSO settings' keys, defaults and parsers come from :class:`~psoviz.scenario.PSOSettings`.
"""

from __future__ import annotations

import re
from dataclasses import fields
from pathlib import Path
from typing import Any, Sequence

import yaml

from .errors import ScenarioError, unreadable
from .scenario import Obstacle, PSOSettings, Scenario
from .text import shown
from .untrusted import UntrustedInputError, load_yaml, read_text
from .validation import Fields, grid, number, pair, parse_pso, string

__all__ = ["apply_overrides", "load_scenario", "parse_scenario"]


def _obstacle(f: Fields, where: str, value: Any) -> Obstacle:
    sub = Fields(f.source, where, value, ("center", "size"))
    center = sub.get("center", pair, required=True)
    size = sub.get("size", lambda s, w, v: pair(s, w, v, positive=True), default=(1.0, 1.0))
    return Obstacle(center=center, size=size)


def _obstacles(f: Fields, where: str, value: Any) -> tuple[Obstacle, ...]:
    if value is None:
        return ()
    if not isinstance(value, list):
        f.fail(where, "expected a list of obstacles", value)
    return tuple(_obstacle(f, f"{where}[{i}]", item) for i, item in enumerate(value))


def parse_scenario(data: Any, source: str = "<scenario>") -> Scenario:
    """Validate already-parsed YAML data into a Scenario."""
    if data is None:
        raise ScenarioError(f"{source}: the file is empty (expected a scenario mapping)")
    top = Fields(
        source, "", data, ("name", "description", "grid", "start", "goal", "obstacles", "robot", "pso")
    )
    name = top.get("name", string, required=True)
    description = top.get("description", lambda s, w, v: string(s, w, v, empty=True), "")
    width, height = top.get("grid", grid, required=True)
    start = top.get("start", pair, required=True)
    goal = top.get("goal", pair, required=True)
    obstacles = top.get("obstacles", _obstacles, ())
    robot = top.get("robot", lambda s, w, v: Fields(s.source, w, v, ("clearance",)), None)
    clearance = robot.get("clearance", lambda s, w, v: number(s, w, v, minimum=0), 0.0) if robot else 0.0
    pso = PSOSettings(**top.get("pso", lambda s, w, v: parse_pso(s, w, v, fields(PSOSettings)), {}))
    scenario = Scenario(
        name=name, description=description, width=width, height=height, start=start, goal=goal,
        obstacles=obstacles, clearance=clearance, pso=pso, source=source,
    )
    scenario.check_geometry()
    scenario.check_resources()
    return scenario


def apply_overrides(data: Any, assignments: Sequence[str], source: str) -> Any:
    """``data`` with ``KEY=VALUE`` assignments applied, before validation (so they are checked as the file is).

    KEY is a field's path as error messages name it (``pso.c1``, ``robot.clearance``,
    ``obstacles[2].size``); VALUE is YAML (``1.7``, ``[1, 2]``, ``{start: 0.9, end: 0.3}``).
    """
    for assignment in assignments:
        key, equals, text = assignment.partition("=")
        steps = re.findall(r"[^.\[\]]+|\[\d+\]", key.strip())
        if not equals or not steps or "".join(s if s.startswith("[") else f".{s}" for s in steps).lstrip(".") != key.strip():
            raise ScenarioError(f"--set {shown(assignment)}: expected KEY=VALUE, e.g. pso.c1=1.7")
        try:
            value = load_yaml(text)
        except (UntrustedInputError, yaml.YAMLError):
            raise ScenarioError(f"--set {shown(assignment)}: the value is not valid YAML") from None
        if not isinstance(data, dict):
            data = {}
        node = data
        for step, following in zip(steps, [*steps[1:], None]):
            index = int(step[1:-1]) if step.startswith("[") else None
            if index is not None:
                if not isinstance(node, list) or index >= len(node):
                    raise ScenarioError(f"{source}: --set {shown(key)}: there is no item {index} to set")
            elif not isinstance(node, dict):
                raise ScenarioError(f"{source}: --set {shown(key)}: {step} is not inside a mapping")
            slot = index if index is not None else step
            if following is None:
                node[slot] = value
            else:
                if index is None and step not in node:
                    node[step] = {}  # e.g. robot.clearance in a file without a robot section
                node = node[slot]
    return data


def load_scenario(path: str | Path, overrides: Sequence[str] = ()) -> Scenario:
    """Read and validate a scenario YAML file (at most 16 MB, no YAML bombs: see psoviz.untrusted).

    ``overrides``: ``KEY=VALUE`` assignments (``pso.c1=1.7``), validated with the file.
    """
    path = Path(path)
    source = path.name
    try:
        data = load_yaml(read_text(path))
    except UntrustedInputError as exc:
        raise ScenarioError(f"{path}: {exc}") from None
    except OSError as exc:
        raise ScenarioError(unreadable(path, exc, "a scenario YAML file")) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}: " if mark is not None else ""
        problem = getattr(exc, "problem", None) or "invalid syntax"
        raise ScenarioError(f"{source}: {where}not valid YAML ({str(problem)[:100]})") from None
    return parse_scenario(apply_overrides(data, overrides, source), source=source)
