"""The path cost over a whole swarm, as named terms.

A particle is ``K`` intermediate waypoints ``(K, 2)``; its path is start,
waypoints, goal. The cost is::

    total = length + collision + bounds
    collision = penalty * (length inside + escape depth) + infeasible_offset * [length inside > 0]
    (length inside: in the open obstacles, or along a seam of touching ones or of one and the border)
    bounds    = penalty * (length outside the world shrunk by the clearance) + infeasible_offset * [that > 0]

The length-proportional part pulls colliding paths out smoothly; the offset
makes every collision-free path cheaper than every colliding one of similar
length, so the global best ends collision-free rather than a hair inside a
corner (an exact penalty alone leaves it on either side of the edge).
"""

from __future__ import annotations

import sys

import numpy as np

from ..geometry import (
    CONTACT_TOLERANCE, border_frame, escape_depth, interior_length, outside_length, seam_length, seam_lines,
    segment_lengths,
)
from ..scenario import Scenario
from .base import CostTerms

__all__ = ["PathCost"]

_KERNELS = __package__ + "._continuous_numba"
# Segment-rectangle tests (particles x iterations x segments x obstacles) from which a run loads
# the compiled cost (and with it the compiled move, see pso.move) when it is not loaded yet.
# In a new process numba's import and the kernels' cache cost ~0.5-1 s (measured on 2 busy cores:
# numba 0.37-0.44 s, the cost kernel from cache 0.6 s); a test is ~25-30 ns cheaper compiled
# (3 obstacles: 1,060 vs 300-375 us a call at 1,000 particles, 15.2 vs 4.0 ms at 10,000). So the
# load pays from ~2e7 tests. Whole `psoviz run three_obstacles.yaml` (300 iterations, no
# recordings, 3 runs each): 100 particles (8e5 tests) 0.92-0.99 s in numpy vs 1.43-1.66 s with
# the kernels; 10,000 particles (8e7) 7.0-10.6 s vs 4.5-5.3 s. Once loaded the kernels always run:
# they give the numpy code's bits exactly, so which one ran never shows in a recording.
# With the whole iteration in one kernel call (pso._compiled_iteration) a test saves 30-60 ns of
# CPU (peer_pyswarms --scaling: 10,000 and 100 particles), so the load pays from 1.3-2.5e7 tests.
COMPILED_FROM = 20_000_000


def _kernels_cached() -> bool:
    """Whether numba can keep the compiled kernels between processes (else compiling them would cost
    each run ~10-50 s: then numpy, the same bits)."""
    from .. import _numba_support  # numba: imported for a large problem only

    return _numba_support.CACHED


class PathCost:
    """Continuous waypoints joined by straight segments."""

    def __init__(self, scenario: Scenario, compiled: bool | None = None):
        """``compiled``: use the numba kernel (True), numpy (False), or pick by problem size (None)."""
        self.start = np.asarray(scenario.start, dtype=float)
        self.goal = np.asarray(scenario.goal, dtype=float)
        self.rects = scenario.obstacle_bounds(inflated=True)
        self.box = scenario.free_box()
        # The obstacles and the outside of the world, for the seams between them; most layouts
        # have none, and then the cost skips the test (measured: 35 us of a 100-particle step).
        self.walls = np.concatenate([self.rects, border_frame(self.box)])
        self.lines = seam_lines(self.walls)
        self.seams = any(line.size for line in self.lines)
        self.penalty = scenario.pso.penalty
        self.infeasible_offset = scenario.pso.infeasible_offset
        settings = scenario.pso
        self.tests = settings.particles * settings.iterations * (settings.waypoints + 1) * max(len(self.rects), 1)
        if compiled is None:
            compiled = _KERNELS in sys.modules or (self.tests >= COMPILED_FROM and _kernels_cached())
        self.use_compiled = compiled
        # What the compiled PSO iteration (pso.step) takes to evaluate this cost in its own call,
        # packed as psoviz._pso_numba.iteration reads it: numbers, then the walls.
        self.compiled_world = None if not compiled else (np.concatenate([
            self.start, self.goal, self.box,
            [CONTACT_TOLERANCE, self.penalty, self.infeasible_offset, self.seams, len(self.rects), len(self.lines[0])],
            *self.lines]), np.ascontiguousarray(self.walls, dtype=float))
        if compiled:
            # Loaded (or compiled, the first time on a machine) here, before a run opens its
            # recordings and counts its time: not inside the first iteration.
            self.compiled(np.empty((0, settings.waypoints, 2)))

    def paths(self, positions: np.ndarray) -> np.ndarray:
        n, k = positions.shape[:2]
        paths = np.empty((n, k + 2, 2))
        paths[:, 0], paths[:, 1:-1], paths[:, -1] = self.start, positions, self.goal
        return paths

    def route(self, position: np.ndarray) -> np.ndarray:
        return self.paths(position[None])[0]

    def encode(self, path: np.ndarray, waypoints: int) -> np.ndarray:
        """``waypoints`` points ``(K, 2)`` whose path is the polyline ``path`` (e.g. the exact optimum).

        For seeding the swarm with a known path (``init: expert``). Every bend
        of ``path`` becomes a waypoint and the spare ones are spread along its
        segments by length; with more bends than ``K`` the polyline is
        resampled evenly by arc length (best effort: corners get cut).
        """
        path = np.asarray(path, dtype=float)
        bends = path[1:-1]
        legs = segment_lengths(path)
        if len(bends) > waypoints or legs.sum() == 0:
            cumulative = np.concatenate([[0.0], np.cumsum(legs)])
            at = np.arange(1, waypoints + 1) / (waypoints + 1) * cumulative[-1]
            return np.stack([np.interp(at, cumulative, path[:, d]) for d in (0, 1)], axis=1)
        spare = waypoints - len(bends)
        share = legs / legs.sum() * spare
        counts = np.floor(share).astype(int)
        counts[np.argsort(counts - share)[: spare - counts.sum()]] += 1  # largest remainders
        points = []
        for leg, count in enumerate(counts):
            t = np.arange(1, count + 1) / (count + 1)
            points.append(path[leg] + t[:, None] * (path[leg + 1] - path[leg]))
            if leg < len(bends):
                points.append(bends[leg : leg + 1])
        return np.concatenate(points, axis=0)

    def __call__(self, positions: np.ndarray) -> CostTerms:
        return self.compiled(positions) if self.use_compiled else self.numpy(positions)

    def compiled(self, positions: np.ndarray) -> CostTerms:
        """The terms from the numba kernel: the same bits as :meth:`numpy`, in one pass."""
        from . import _continuous_numba as kernels  # numba: imported here, not with the module

        positions = np.ascontiguousarray(positions, dtype=float)
        out, free = np.empty((3, len(positions))), np.empty(len(positions), dtype=bool)
        kernels.path_terms(positions, self.start, self.goal, self.rects, self.box, self.walls, *self.lines,
                           self.seams, CONTACT_TOLERANCE, float(self.penalty), float(self.infeasible_offset), out,
                           free)
        return CostTerms(length=out[0], collision=out[1], bounds=out[2], collision_free=free)

    def numpy(self, positions: np.ndarray) -> CostTerms:
        """The terms in numpy: the oracle of :meth:`compiled`."""
        paths = self.paths(positions)
        a, b = paths[:, :-1], paths[:, 1:]
        lengths = segment_lengths(paths)  # (n, K+1)
        inside = interior_length(a, b, self.rects, lengths)  # (n, K+1, M)
        depth = escape_depth(a, b, self.rects, inside > CONTACT_TOLERANCE)
        inside, depth = inside.sum(axis=(-1, -2)), depth.sum(axis=(-1, -2))
        if self.seams:
            # Along a seam between touching obstacles or an obstacle and the border: inside
            # their union though in no open interior.
            inside = inside + seam_length(a, b, self.walls, lines=self.lines).sum(axis=-1)
        outside = outside_length(a, b, self.box).sum(axis=-1)
        return self._terms(lengths.sum(axis=-1), inside, depth, outside)

    def _terms(self, length: np.ndarray, inside: np.ndarray, depth: np.ndarray, outside: np.ndarray) -> CostTerms:
        return CostTerms(
            length=length,
            collision=self._violation(inside, inside + depth),
            bounds=self._violation(outside, outside),
            collision_free=(inside <= CONTACT_TOLERANCE) & (outside <= CONTACT_TOLERANCE),
        )

    def _violation(self, length: np.ndarray, severity: np.ndarray) -> np.ndarray:
        return np.where(length > CONTACT_TOLERANCE, self.penalty * severity + self.infeasible_offset, 0.0)
