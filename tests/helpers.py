"""What many test modules share: where the shipped scenarios are, and a small run of one."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

import psoviz
from psoviz.optimizers import Problem, first_state, next_state

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
PAPER_SCENARIOS = ("no_obstacle", "one_obstacle", "two_obstacles", "three_obstacles")


def small_scenario(particles: int, iterations: int, name: str = "three_obstacles", **changes: Any) -> psoviz.Scenario:
    """A shipped scenario cut down to ``particles`` x ``iterations`` (and any other PSO ``changes``)."""
    return psoviz.load_scenario(SCENARIOS / f"{name}.yaml").with_pso(particles=particles, iterations=iterations,
                                                                     **changes)


class RandomSearch:
    """A user's optimizer, written here: each particle jumps to a random point near its personal best."""

    name = "random-search"

    def __init__(self, radius: float = 0.5):
        self.radius = radius

    def settings(self) -> dict[str, Any]:
        return {"radius": self.radius}

    def initialize(self, problem: Problem, rng: np.random.Generator) -> psoviz.SwarmState:
        low, high = problem.bounds[:2], problem.bounds[2:]
        positions = rng.uniform(low, high, size=problem.shape)
        return first_state(problem, positions, np.zeros(problem.shape))

    def step(self, problem: Problem, state: psoviz.SwarmState, rng: np.random.Generator) -> psoviz.SwarmState:
        jump = rng.uniform(-self.radius, self.radius, size=problem.shape)
        positions = np.clip(state.pbest_positions + jump, problem.bounds[:2], problem.bounds[2:])
        return next_state(problem, state, positions, positions - state.positions)
