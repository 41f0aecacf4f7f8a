"""What many test modules share: where the shipped scenarios are, and a small run of one."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import psoviz

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
PAPER_SCENARIOS = ("no_obstacle", "one_obstacle", "two_obstacles", "three_obstacles")


def small_scenario(particles: int, iterations: int, name: str = "three_obstacles", **changes: Any) -> psoviz.Scenario:
    """A shipped scenario cut down to ``particles`` x ``iterations`` (and any other PSO ``changes``)."""
    return psoviz.load_scenario(SCENARIOS / f"{name}.yaml").with_pso(particles=particles, iterations=iterations,
                                                                     **changes)
