"""Scenario files: the world, the robot and the PSO settings, validated once.

A scenario is immutable. Loading checks every field and raises
:class:`~psoviz.errors.ScenarioError` with one line naming the file, the field
path and what was expected, e.g.
``three.yaml: obstacles[2].size: expected two positive numbers, got [1, -1]``.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from .errors import ScenarioError

__all__ = [
    "Obstacle",
    "PSOSettings",
    "Scenario",
    "load_scenario",
    "parse_scenario",
]

MODES = ("continuous", "cells")
INITIALIZATIONS = ("random", "expert")


@dataclass(frozen=True)
class Obstacle:
    """An axis-aligned rectangle given by its centre and size."""

    center: tuple[float, float]
    size: tuple[float, float] = (1.0, 1.0)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax)."""
        (cx, cy), (w, h) = self.center, self.size
        return (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)


@dataclass(frozen=True)
class PSOSettings:
    """The optimizer's parameters, each with its symbol in the paper."""

    particles: int = 100  # N
    iterations: int = 300  # iteration limit
    waypoints: int = 8  # K intermediate waypoints per particle
    inertia_start: float = 0.9  # omega at the first iteration
    inertia_end: float = 0.4  # omega at the iteration limit (linear decrease)
    c1: float = 1.49445  # cognitive coefficient
    c2: float = 1.49445  # social coefficient
    gcpso: bool = True  # perturb the global-best particle, eq. (5)
    rho: float = 0.1  # initial GCPSO search radius (beta in eq. 5), a fraction of the world extent
    success_threshold: int = 15  # s_c: successes before rho doubles
    failure_threshold: int = 5  # f_c: failures before rho halves
    velocity_clamp: float = 0.2  # v_max as a fraction of the world's extent
    epsilon: float = 1e-9  # convergence: gbest improvement deemed zero
    patience: int = 100  # iterations without improvement > epsilon before stopping
    penalty: float = 100.0  # cost per unit of path length in collision or out of bounds
    infeasible_offset: float = 1000.0  # added once to any path that collides
    # Sub-swarms (islands): particle i belongs to sub-swarm i mod S and its social term in eq. (3)
    # pulls it to the best of its own sub-swarm, so S homotopy classes compete instead of the
    # first feasible one taking the whole swarm. Eq. (2)'s gbest stays the best of all particles,
    # and eq. (5) perturbs it. After merge_fraction of the iterations, one gbest swarm (the paper's).
    subswarms: int = 20  # S (at most one per particle), 1 = the paper's single gbest swarm throughout
    merge_fraction: float = 0.4  # fraction of the iteration limit run as sub-swarms
    merge_share: bool = True  # at the merge, particles outside gbest's sub-swarm take gbest as pbest
    mode: str = "continuous"  # "continuous" waypoints or paper's "cells"
    init: str = "random"  # "random" (no planner) or "expert" (seeded by the exact optimum)
    seed: int = 0

    def inertia(self, iteration: int) -> float:
        """omega at an iteration: linear from start to end over the limit."""
        if self.iterations <= 1:
            return self.inertia_start
        fraction = min(iteration / (self.iterations - 1), 1.0)
        return self.inertia_start + (self.inertia_end - self.inertia_start) * fraction

    @property
    def merge_iteration(self) -> int:
        """The iteration at which the sub-swarms become one gbest swarm."""
        return int(round(self.merge_fraction * self.iterations))


@dataclass(frozen=True)
class Scenario:
    """A planning problem: world [0, W] x [0, H], start, goal, obstacles, robot, PSO."""

    name: str
    width: float
    height: float
    start: tuple[float, float]
    goal: tuple[float, float]
    obstacles: tuple[Obstacle, ...] = ()
    clearance: float = 0.0
    pso: PSOSettings = field(default_factory=PSOSettings)
    description: str = ""
    source: str = ""  # the file it came from, for messages; not part of the problem

    def obstacle_bounds(self, inflated: bool = True) -> np.ndarray:
        """(M, 4) array of xmin, ymin, xmax, ymax, inflated by the clearance by default."""
        if not self.obstacles:
            return np.zeros((0, 4))
        bounds = np.array([o.bounds for o in self.obstacles], dtype=float)
        if inflated and self.clearance:
            bounds += np.array([-1.0, -1.0, 1.0, 1.0]) * self.clearance
        return bounds

    def free_box(self) -> np.ndarray:
        """The region the robot's centre may occupy: the world shrunk by the clearance."""
        r = self.clearance
        return np.array([r, r, self.width - r, self.height - r], dtype=float)

    def with_pso(self, **changes: Any) -> "Scenario":
        """A copy with some PSO settings replaced (None values are ignored)."""
        changes = {k: v for k, v in changes.items() if v is not None}
        if not changes:
            return self
        scenario = replace(self, pso=replace(self.pso, **changes))
        if "mode" in changes:  # cells mode asks more of start and goal than the file was checked for
            _check_geometry(scenario, _Fields(self.source, "", {}, ()))
        return scenario

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as plain data (every default filled in)."""
        data = asdict(self)
        data.pop("source")
        data["obstacles"] = [
            {"center": list(o.center), "size": list(o.size)} for o in self.obstacles
        ]
        data["start"], data["goal"] = list(self.start), list(self.goal)
        return data


# --- loading -----------------------------------------------------------------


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
        shown = "" if got is ... else f", got {_show(got)}"
        raise ScenarioError(f"{self.source}: {where}: {expected}{shown}")

    def get(self, key: str, parse, default: Any = ..., required: bool = False) -> Any:
        if key not in self.data:
            if required:
                self.fail(self.child(key), "missing required key")
            return default
        return parse(self, self.child(key), self.data[key])


def _show(value: Any) -> str:
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_show(v) for v in value) + "]"
    if isinstance(value, str):
        return repr(value)
    if value is None:
        return "nothing"
    return str(value)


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


def _pso(f: _Fields, where: str, value: Any) -> dict[str, Any]:
    defaults = PSOSettings()
    keys = (
        "particles", "iterations", "waypoints", "inertia", "c1", "c2", "gcpso", "rho",
        "success_threshold", "failure_threshold", "velocity_clamp", "epsilon", "patience",
        "penalty", "infeasible_offset", "subswarms", "merge_fraction",
        "merge_share", "mode", "init", "seed",
    )
    sub = _Fields(f.source, where, value, keys)
    number = lambda s, w, v: _number(s, w, v, minimum=0)  # noqa: E731
    positive = lambda s, w, v: _number(s, w, v, positive=True)  # noqa: E731
    out: dict[str, Any] = {
        "particles": sub.get("particles", _count, defaults.particles),
        "iterations": sub.get("iterations", _count, defaults.iterations),
        "waypoints": sub.get("waypoints", _count, defaults.waypoints),
        "c1": sub.get("c1", number, defaults.c1),
        "c2": sub.get("c2", number, defaults.c2),
        "gcpso": sub.get("gcpso", _bool, defaults.gcpso),
        "rho": sub.get("rho", positive, defaults.rho),
        "success_threshold": sub.get("success_threshold", _count, defaults.success_threshold),
        "failure_threshold": sub.get("failure_threshold", _count, defaults.failure_threshold),
        "velocity_clamp": sub.get("velocity_clamp", positive, defaults.velocity_clamp),
        "epsilon": sub.get("epsilon", number, defaults.epsilon),
        "patience": sub.get("patience", _count, defaults.patience),
        "penalty": sub.get("penalty", positive, defaults.penalty),
        "infeasible_offset": sub.get("infeasible_offset", number, defaults.infeasible_offset),
        "subswarms": sub.get("subswarms", _count, defaults.subswarms),
        "merge_fraction": sub.get("merge_fraction", _fraction, defaults.merge_fraction),
        "merge_share": sub.get("merge_share", _bool, defaults.merge_share),
        "mode": sub.get("mode", _choice(MODES), defaults.mode),
        "init": sub.get("init", _choice(INITIALIZATIONS), defaults.init),
        "seed": sub.get("seed", lambda s, w, v: _count(s, w, v, minimum=0), defaults.seed),
    }
    out["inertia_start"], out["inertia_end"] = sub.get(
        "inertia", _inertia, (defaults.inertia_start, defaults.inertia_end)
    )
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
    _check_geometry(scenario, top)
    return scenario


def _check_geometry(scenario: Scenario, top: _Fields) -> None:
    if 2 * scenario.clearance >= min(scenario.width, scenario.height):
        top.fail("robot.clearance", "expected a robot smaller than the world", scenario.clearance)
    if scenario.start == scenario.goal:
        top.fail("goal", "expected a point other than the start", list(scenario.goal))
    if scenario.pso.mode == "cells" and tuple(map(math.floor, scenario.start)) == tuple(map(math.floor, scenario.goal)):
        top.fail("goal", "expected a cell other than the start's (pso.mode: cells)", list(scenario.goal))
    xmin, ymin, xmax, ymax = scenario.free_box()
    rects = scenario.obstacle_bounds()
    for key in ("start", "goal"):
        x, y = getattr(scenario, key)
        if not (xmin <= x <= xmax and ymin <= y <= ymax):
            inside = "inside the world" if not scenario.clearance else f"at least {scenario.clearance:g} from the border"
            top.fail(key, f"expected a point {inside} [0, {scenario.width:g}] x [0, {scenario.height:g}]", [x, y])
        hits = np.flatnonzero((rects[:, 0] < x) & (x < rects[:, 2]) & (rects[:, 1] < y) & (y < rects[:, 3]))
        if hits.size:
            top.fail(key, f"expected a free point, but it lies inside obstacles[{hits[0]}]", [x, y])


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
