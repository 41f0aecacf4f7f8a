"""Path costs over a whole swarm: the base (CostTerms, SwarmCost), the continuous and the cells cost."""

from __future__ import annotations

from ..scenario import Scenario
from .base import CostTerms, SwarmCost
from .cells import CellPathCost
from .continuous import PathCost

__all__ = ["CellPathCost", "CostTerms", "PathCost", "SwarmCost", "make_cost"]


def make_cost(scenario: Scenario) -> SwarmCost:
    """The cost for the scenario's mode."""
    if scenario.pso.mode == "cells":
        return CellPathCost(scenario)
    return PathCost(scenario)
