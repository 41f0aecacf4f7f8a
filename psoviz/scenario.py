"""The planning problem as data: the world, the robot and the PSO settings.

A scenario is immutable. Files are read and validated by :mod:`psoviz.scenario_yaml`;
each PSO setting declares its YAML parsing beside its default (:func:`setting`), so a
new setting is one line here.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import numpy as np

from .budget import available_memory, estimate_run_memory
from .errors import ScenarioError
from .text import shown
from .validation import check_settings, parse_pso_changes

__all__ = ["INITIALIZATIONS", "MODES", "Obstacle", "PSOSettings", "Scenario", "setting"]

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


def setting(default: Any, parse: str, **options: Any) -> Any:
    """A PSO setting: its default and how the YAML loader parses it.

    ``parse`` names a parser of :mod:`psoviz.scenario_yaml` ("count", "number", "positive",
    "fraction", "bool", "choice", "inertia"), ``options`` are its arguments (``minimum=0``,
    ``choices=MODES``), ``key`` the YAML key when it is not the field's name (fields sharing a
    key are parsed together, e.g. ``inertia: {start, end}``).
    """
    return field(default=default, metadata={"parse": parse, **options})


@dataclass(frozen=True)
class PSOSettings:
    """The optimizer's parameters, each with its symbol in the paper."""

    particles: int = setting(100, "count")  # N
    iterations: int = setting(300, "count")  # iteration limit
    waypoints: int = setting(8, "count")  # K intermediate waypoints per particle
    inertia_start: float = setting(0.9, "inertia", key="inertia")  # omega at the first iteration
    # omega at the iteration limit (linear decrease). 0.3, not 0.4: with the wider initialization the
    # finish needs to contract further (60 seeds, median gap three_obstacles 0.060 % at 0.4, 0.051 % at 0.3)
    inertia_end: float = setting(0.3, "inertia", key="inertia")
    c1: float = setting(1.49445, "number", minimum=0)  # cognitive coefficient
    c2: float = setting(1.49445, "number", minimum=0)  # social coefficient
    gcpso: bool = setting(True, "bool")  # perturb the global-best particle, eq. (5)
    rho: float = setting(0.1, "positive")  # initial GCPSO search radius (beta in eq. 5), a fraction of the world extent
    success_threshold: int = setting(15, "count")  # s_c: successes before rho doubles
    failure_threshold: int = setting(5, "count")  # f_c: failures before rho halves
    velocity_clamp: float = setting(0.2, "positive")  # v_max as a fraction of the world's extent
    epsilon: float = setting(1e-9, "number", minimum=0)  # convergence: gbest improvement deemed zero
    patience: int = setting(100, "count")  # iterations without improvement > epsilon before stopping
    penalty: float = setting(100.0, "positive")  # cost per unit of path length in collision or out of bounds
    infeasible_offset: float = setting(1000.0, "number", minimum=0)  # added once to any path that collides
    # Sub-swarms (islands): particle i belongs to sub-swarm i mod S and its social term in eq. (3)
    # pulls it to the best of its own sub-swarm, so S homotopy classes compete instead of the
    # first feasible one taking the whole swarm. Eq. (2)'s gbest stays the best of all particles,
    # and eq. (5) perturbs it. After merge_fraction of the iterations, one gbest swarm (the paper's).
    subswarms: int = setting(20, "count")  # S (at most one per particle), 1 = the paper's single gbest swarm throughout
    merge_fraction: float = setting(0.4, "fraction")  # fraction of the iteration limit run as sub-swarms
    merge_share: bool = setting(True, "bool")  # at the merge, particles outside gbest's sub-swarm take gbest as pbest
    # An island still without a collision-free path after each restart_every iterations starts again
    # from fresh random paths (never the island holding the global best); 0: never.
    restart_every: int = setting(30, "count", minimum=0)
    # Every refine_every iterations each island's leader (after the merge: the global best) tries
    # its best one-waypoint change, onto a nearby obstacle corner or between its neighbours, kept
    # if the path cost drops (psoviz/refinement.py, event "refine: ..."); 0: never.
    refine_every: int = setting(10, "count", minimum=0)
    mode: str = setting("continuous", "choice", choices=MODES)  # "continuous" waypoints or paper's "cells"
    init: str = setting("random", "choice", choices=INITIALIZATIONS)  # "random" or "expert" (seeded by the exact optimum)
    seed: int = setting(0, "count", minimum=0, maximum=2**63 - 1)

    def __post_init__(self) -> None:
        check_settings(self, "PSOSettings")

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
        """A copy with some PSO settings replaced, spelled and checked as in a file (None values are ignored).

        ``with_pso(inertia=0.5)`` or ``inertia={"start": 0.9, "end": 0.4}``; a wrong value or an
        unknown key raises the :class:`~psoviz.errors.ScenarioError` the file would.
        """
        changes = {k: v for k, v in changes.items() if v is not None}
        if not changes:
            return self
        parsed = parse_pso_changes(changes, fields(PSOSettings), source=self.source or self.name)
        scenario = replace(self, pso=replace(self.pso, **parsed))
        scenario.check_geometry()  # cells mode asks more of start and goal than the file was checked for
        scenario.check_resources()
        return scenario

    def check_resources(self) -> None:
        """Raise :class:`~psoviz.errors.ScenarioError` if a run would need more memory than there is."""
        cells = int(self.width) * int(self.height) if self.pso.mode == "cells" else None
        need = estimate_run_memory(self.pso.particles, self.pso.waypoints, len(self.obstacles), cells)
        have = available_memory()
        if have is not None and need.bytes > 0.8 * have:
            raise ScenarioError(
                f"{self.source or self.name}: {need.driver}: a run needs {need.describe()} of memory, "
                f"more than the {have / 1e9:.1f} GB available here"
            )

    def check_geometry(self) -> None:
        """Raise :class:`~psoviz.errors.ScenarioError` unless start, goal and robot fit the world."""

        def fail(where: str, expected: str, got: Any) -> None:
            raise ScenarioError(f"{self.source}: {where}: {expected}, got {shown(got)}")

        if 2 * self.clearance >= min(self.width, self.height):
            fail("robot.clearance", "expected a robot smaller than the world", self.clearance)
        if self.start == self.goal:
            fail("goal", "expected a point other than the start", list(self.goal))
        if self.pso.mode == "cells" and tuple(map(math.floor, self.start)) == tuple(map(math.floor, self.goal)):
            fail("goal", "expected a cell other than the start's (pso.mode: cells)", list(self.goal))
        xmin, ymin, xmax, ymax = self.free_box()
        rects = self.obstacle_bounds()
        for key in ("start", "goal"):
            x, y = getattr(self, key)
            if not (xmin <= x <= xmax and ymin <= y <= ymax):
                inside = "inside the world" if not self.clearance else f"at least {self.clearance:g} from the border"
                fail(key, f"expected a point {inside} [0, {self.width:g}] x [0, {self.height:g}]", [x, y])
            hits = np.flatnonzero((rects[:, 0] < x) & (x < rects[:, 2]) & (rects[:, 1] < y) & (y < rects[:, 3]))
            if hits.size:
                fail(key, f"expected a free point, but it lies inside obstacles[{hits[0]}]", [x, y])

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as plain data (every default filled in)."""
        data = asdict(self)
        data.pop("source")
        data["obstacles"] = [
            {"center": list(o.center), "size": list(o.size)} for o in self.obstacles
        ]
        data["start"], data["goal"] = list(self.start), list(self.goal)
        return data
