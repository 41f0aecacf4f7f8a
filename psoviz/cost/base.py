"""What every path cost gives the PSO core: named cost terms over a swarm, and the protocol.

The costs themselves: :mod:`psoviz.cost.continuous` (waypoints joined by straight segments)
and :mod:`psoviz.cost.cells` (the paper's cell model); :func:`psoviz.cost.make_cost` picks one.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Protocol

import numpy as np

__all__ = ["CostTerms", "SwarmCost"]


@dataclass(frozen=True)
class CostTerms:
    """Per-particle cost terms, each ``(n,)``, and whether each path is collision-free.

    ``collision_free`` is the cost's own verdict, stored rather than read back from the
    terms' values (a penalty too small to change a long path's float total would pass).
    """

    length: np.ndarray
    collision: np.ndarray
    bounds: np.ndarray
    collision_free: np.ndarray = field(metadata={"term": False})  # (n,) bool

    @property
    def total(self) -> np.ndarray:
        return self.length + self.collision + self.bounds

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The terms that add up to the total: length, collision, bounds."""
        return tuple(f.name for f in fields(cls) if f.metadata.get("term", True))

    def as_dict(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in self.names()}


class SwarmCost(Protocol):
    """What the PSO core needs from a cost: paths to show and terms to minimize.

    Costs may also offer ``encode(path, K)``, the waypoints that stand for a given
    path (for ``init: expert``), and ``compiled_world``: None, or the packed arguments of the
    compiled path cost's kernel, with which ``pso.step`` does a whole iteration in one call.
    """

    def paths(self, positions: np.ndarray) -> np.ndarray:
        """The polylines ``(n, P, 2)`` that particles ``(n, K, 2)`` stand for."""

    def route(self, position: np.ndarray) -> np.ndarray:
        """The path ``(P, 2)`` the robot drives for one particle ``(K, 2)`` (cells mode: every cell)."""

    def __call__(self, positions: np.ndarray) -> CostTerms:
        """Cost terms of particles ``(n, K, 2)``."""
