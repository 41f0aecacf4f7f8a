"""The optimizer interface: what ``psoviz.plan`` drives, one iteration at a time.

An optimizer is any object with a ``name``, its ``settings()`` and two methods, in the
spirit of cmaes' and evosax's ask/tell loops but handing back the whole swarm::

    class MyPSO:
        name = "my-pso"

        def settings(self) -> dict:                      # recorded beside the run
            return {"w": 0.7}

        def initialize(self, problem, rng) -> SwarmState:  # iteration 0, evaluated
            ...

        def step(self, problem, state, rng) -> SwarmState:  # iteration state.iteration + 1
            ...

    psoviz.plan(scenario, optimizer=MyPSO())

``rng`` is the run's :class:`numpy.random.Generator`, seeded from the scenario's seed: an
optimizer that draws only from it is deterministic. An optional ``stop_reason(problem,
state)`` ends the run early (a string: why); without one the run stops at the iteration
limit. The problem is immutable and so are states: an optimizer keeps nothing between
calls but what the state holds, so one object can plan many runs.
:func:`psoviz.optimizers.states.first_state` and ``next_state`` build states from plain
positions and velocities for optimizers that have no GCPSO radius or sub-swarms.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..cost.base import SwarmCost
from ..pso import SwarmLimits, SwarmState
from ..scenario import PSOSettings, Scenario

__all__ = ["Optimizer", "Problem", "iteration_limit"]


@dataclass(frozen=True, eq=False)
class Problem:
    """What every optimizer is given: the scenario and the one path cost they all minimize."""

    scenario: Scenario  # resolved: overrides and the seed applied
    cost: SwarmCost  # positions (n, K, 2) -> cost terms; psoviz's cost for the scenario's mode
    bounds: np.ndarray  # (4,) xmin, ymin, xmax, ymax: where waypoints may be (the free box)
    seed_positions: np.ndarray | None = None  # (m, K, 2) particles to start from (``init: expert``)
    # Per-run constants, built on first use: settings with changes, clamps per swarm shape.
    _settings: dict[tuple[tuple[str, Any], ...], PSOSettings] = field(default_factory=dict, repr=False)
    _limits: dict[tuple[int, ...], tuple[PSOSettings, SwarmLimits]] = field(default_factory=dict, repr=False)

    @property
    def settings(self) -> PSOSettings:
        return self.scenario.pso

    @property
    def start(self) -> np.ndarray:
        return np.asarray(self.scenario.start, dtype=float)

    @property
    def goal(self) -> np.ndarray:
        return np.asarray(self.scenario.goal, dtype=float)

    @property
    def shape(self) -> tuple[int, int, int]:
        """A swarm's positions: (particles, waypoints, 2)."""
        return (self.settings.particles, self.settings.waypoints, 2)

    def settings_with(self, changes: tuple[tuple[str, Any], ...]) -> PSOSettings:
        """The scenario's PSO settings with ``changes`` ((name, value) pairs), built and checked once per run."""
        if not changes:
            return self.settings
        if changes not in self._settings:
            self._settings[changes] = replace(self.settings, **dict(changes))
        return self._settings[changes]

    def limits(self, settings: PSOSettings, shape: tuple[int, ...]) -> SwarmLimits:
        """psoviz's velocity and position clamps of ``settings`` for ``shape``, built once per run."""
        cached = self._limits.get(shape)
        if cached is None or cached[0] is not settings:
            cached = self._limits[shape] = (settings, SwarmLimits.of(settings, self.bounds, shape))
        return cached[1]


@runtime_checkable
class Optimizer(Protocol):
    """What ``psoviz.plan(scenario, optimizer=...)`` accepts (see the module docstring)."""

    name: str

    def settings(self) -> dict[str, Any]:
        """The optimizer's own parameters as plain JSON data, recorded with the run."""

    def initialize(self, problem: Problem, rng: np.random.Generator) -> SwarmState:
        """The evaluated initial swarm, iteration 0."""

    def step(self, problem: Problem, state: SwarmState, rng: np.random.Generator) -> SwarmState:
        """The swarm one iteration on, evaluated."""


def iteration_limit(problem: Problem, state: SwarmState) -> str | None:
    """The stop criterion of an optimizer that has none of its own: the scenario's iteration limit."""
    return "iteration limit" if state.iteration >= problem.settings.iterations else None
