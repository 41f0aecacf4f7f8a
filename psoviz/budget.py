"""The memory a run will need, estimated before anything big is allocated.

A scenario can ask for a million waypoints or a 20,000 x 20,000 cell grid in a few bytes
of YAML; numpy would then fail deep inside an allocation (or the machine would swap).
The estimate counts the arrays the largest steps hold at once, from the sizes alone,
and a run that would need more than the memory available is refused with the figure.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

__all__ = ["MemoryEstimate", "available_memory", "estimate_run_memory"]

FLOAT = 8
# Swarm-sized float arrays alive at once in a step, counted in (particles, waypoints + 2, 2):
# positions, velocities, personal bests, three random draws, the new velocity, the paths the
# cost evaluates, its segment terms, and a recorder's copy per file. Measured (peak RSS less the
# ~70 MB of interpreter and libraries, three_obstacles, 3 iterations): 100,000 particles x 8
# waypoints 250 MB bare and 310 MB with the MCAP, 16 and 19 arrays of 16 MB; 100 particles x
# 10,000 waypoints 275 MB bare, 17 arrays.
SWARM_ARRAYS = 24
# Per cell of a cells-mode grid: its blocked flag and centre, the 8-connected graph's edges
# (two indices and a weight each) in COO and CSR form, and Dijkstra's arrays. Measured the same
# way: 370 bytes a cell on 1,000 x 1,000 and 2,000 x 2,000 grids.
BYTES_PER_CELL = 16 + 8 * (8 + 8 + 8) * 2 + 32


@dataclass(frozen=True)
class MemoryEstimate:
    bytes: int
    driver: str  # the field whose size dominates, for the message: "pso.particles", "grid", ...

    def describe(self) -> str:
        return f"about {self.bytes / 1e9:.1f} GB"


def estimate_run_memory(particles: int, waypoints: int, obstacles: int, cells: int | None) -> MemoryEstimate:
    """The peak bytes of a run: the swarm's arrays, the cost's per-rectangle blocks, a cells grid."""
    swarm = particles * (waypoints + 2) * 2 * FLOAT * SWARM_ARRAYS
    corners = 4 * obstacles + 2
    visibility = min(corners * corners // 2, 2_000_000) * FLOAT * 8  # pairs are tested in chunks
    grid = 0 if cells is None else cells * BYTES_PER_CELL
    total = swarm + visibility + grid
    if grid > swarm:
        driver = "grid"
    else:
        driver = "pso.waypoints" if waypoints > particles else "pso.particles"
    return MemoryEstimate(bytes=int(total), driver=driver)


def available_memory() -> int | None:
    """Bytes the run may use: MemAvailable on Linux, else the physical memory; None if unknown."""
    try:
        with open("/proc/meminfo") as info:
            for line in info:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None
