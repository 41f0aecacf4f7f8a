"""The paper's cell model: the robot drives along cell midpoints (``pso.mode: cells``).

Atiku et al. (WCE 2018, Sec. III) "assume that the robot moves along the
mid-points of the cells from one cell to another"; Tables 1-3 list such paths.
Here a particle is still ``K`` continuous waypoints ``(K, 2)``, so the PSO core
(eqs. 1-5) is unchanged, but they are read as cells:

* each waypoint *snaps* to the cell containing it (``floor``, the far border
  belonging to the last cell); the route visits start cell, the ``K`` snapped
  cells in order, goal cell;
* between two consecutive cells ``a -> b`` the robot takes the *octile route,
  diagonal steps first*: ``min(|dx|, |dy|)`` diagonal steps towards ``b``, then
  ``||dx| - |dy||`` straight steps. After ``t`` steps it stands at
  ``a + sign(b - a) * min(t, |b - a|)`` (per axis), so the segment costs its
  octile distance ``sqrt(2) * min + (max - min)``;
* a step is a violation if it enters a blocked cell, or if it is diagonal and
  one of its two side cells is blocked (it would cut that cell's corner), the
  same rule as :func:`psoviz.reference.grid_optimum` (both read :func:`psoviz.grid.blocked_cells`).

The cost terms::

    length    = sum of octile distances between consecutive cells
    collision = penalty * violations + infeasible_offset * [violations > 0]
    bounds    = 0 (snapping keeps every cell on the grid)

Everything is vectorized over the swarm: segments are padded to the longest
segment in the batch and masked, with no Python loop over particles or segments.
:meth:`CellPathCost.paths` gives the driven polyline (a cell centre and the one
bend of each octile route), :meth:`CellPathCost.route` every cell midpoint
visited, and :meth:`CellPathCost.encode` turns a cell path (e.g. the grid
optimum) back into waypoints. See docs/cells-mode.md.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..grid import blocked_cells
from ..scenario import Scenario
from .base import CostTerms

__all__ = ["CellPathCost"]

_SQRT2_MINUS_1 = float(np.sqrt(2.0) - 1.0)


class CellPathCost:
    """Waypoints snapped to cells, joined by octile routes (diagonal steps first).

    Example::

        cost = CellPathCost(scenario)
        terms = cost(positions)  # positions (n, K, 2) -> CostTerms, each (n,)
        route = cost.route(positions[0])  # every cell midpoint visited, (P, 2)
    """

    def __init__(self, scenario: Scenario):
        self.blocked = blocked_cells(scenario)  # (H, W), indexed [y, x]
        self.height, self.width = self.blocked.shape
        self.start_cell = self.snap(np.asarray(scenario.start, dtype=float))
        self.goal_cell = self.snap(np.asarray(scenario.goal, dtype=float))
        self.penalty = scenario.pso.penalty
        self.infeasible_offset = scenario.pso.infeasible_offset

    # --- cells -----------------------------------------------------------------

    def snap(self, points: np.ndarray) -> np.ndarray:
        """The integer cell ``(x, y)`` containing each point ``(..., 2)``; off-grid points are clamped."""
        cells = np.floor(np.asarray(points, dtype=float)).astype(np.int64)
        return np.clip(cells, 0, np.array([self.width - 1, self.height - 1]))

    def cells(self, positions: np.ndarray) -> np.ndarray:
        """The cells the route passes in order, ``(n, K+2, 2)`` int: start, snapped waypoints, goal."""
        positions = np.asarray(positions, dtype=float)
        n = positions.shape[0]
        first = np.broadcast_to(self.start_cell, (n, 1, 2))
        last = np.broadcast_to(self.goal_cell, (n, 1, 2))
        return np.concatenate([first, self.snap(positions), last], axis=1)

    # --- the swarm interface ---------------------------------------------------

    def paths(self, positions: np.ndarray) -> np.ndarray:
        """The driven polylines ``(n, 2K+3, 2)``: each cell centre followed by the bend before the next.

        An octile route bends at most once, where the diagonal steps end, so
        ``[c0, bend0, c1, bend1, ..., c(K+1)]`` is exactly the path the robot
        drives (a bend equals a cell when its segment is straight or purely
        diagonal). Its polyline length equals the ``length`` term.
        """
        cells = self.cells(positions)
        a, b = cells[:, :-1], cells[:, 1:]
        d = b - a
        bends = a + np.sign(d) * np.abs(d).min(axis=-1, keepdims=True)
        n, segments = a.shape[:2]
        pairs = np.stack([a, bends], axis=2).reshape(n, 2 * segments, 2)
        return np.concatenate([pairs, b[:, -1:]], axis=1) + 0.5

    def __call__(self, positions: np.ndarray) -> CostTerms:
        cells = self.cells(positions)
        d = np.abs(np.diff(cells, axis=1))  # (n, K+1, 2)
        diagonal, steps = d.min(axis=-1), d.max(axis=-1)
        length = (steps + _SQRT2_MINUS_1 * diagonal).sum(axis=-1)
        violations = self._violations(cells).sum(axis=(-1, -2))
        violations = violations + int(self.blocked[self.start_cell[1], self.start_cell[0]])
        collision = np.where(
            violations > 0, self.penalty * violations + self.infeasible_offset, 0.0
        )
        return CostTerms(length=length, collision=collision, bounds=np.zeros_like(length), collision_free=violations == 0)

    def route(self, position: np.ndarray) -> np.ndarray:
        """Every cell midpoint one particle ``(K, 2)`` visits, start to goal: ``(P, 2)``.

        Consecutive points are 8-neighbours; a waypoint in the same cell as the
        one before adds no point.
        """
        cells = self.cells(np.asarray(position, dtype=float)[None])
        x, y, valid, _ = self._walk(cells)
        visited = np.stack([x[0][valid[0]], y[0][valid[0]]], axis=-1)
        return np.concatenate([cells[0, :1], visited], axis=0).astype(float) + 0.5

    def encode(self, path: np.ndarray, waypoints: int) -> np.ndarray:
        """``waypoints`` cell centres ``(K, 2)`` whose route is the cell path ``(P, 2)``, when K allows.

        For seeding the swarm with a known path (``init: expert``), where
        resampling by arc length would land on cell borders and corners. The
        waypoints are the path's turning cells, except where a diagonal run
        turns into a straight run along one of its own axes (the octile route,
        diagonal first, makes that turn by itself); they repeat to fill ``K``.
        With more turns than ``K`` the result is the best effort of evenly
        spaced path cells, and its route may differ from ``path``.
        """
        if waypoints < 1:
            raise InputError(f"encode: expected at least one waypoint, got {waypoints}")
        cells = self.snap(np.asarray(path, dtype=float).reshape(-1, 2))
        if len(cells) == 0:
            raise InputError("encode: expected a path of at least one cell, got an empty path")
        move = np.diff(cells, axis=0)  # (P-1, 2)
        before, after = move[:-1], move[1:]
        turns = np.any(before != after, axis=1)
        diagonal_then_own_axis = np.all(before != 0, axis=1) & np.all((after == 0) | (after == before), axis=1)
        corners = cells[1:-1][turns & ~diagonal_then_own_axis]
        if 0 < len(corners) <= waypoints:
            chosen = corners[np.arange(waypoints) * len(corners) // waypoints]
        else:
            chosen = cells[np.linspace(0, len(cells) - 1, waypoints + 2).round().astype(int)[1:-1]]
        return chosen.astype(float) + 0.5

    # --- the walk --------------------------------------------------------------

    def _walk(self, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Where each step of each segment ends: ``x, y, valid, diagonal``, each ``(n, K+1, L)``.

        ``L`` is the longest segment of the batch in steps; shorter segments are
        padded (``valid`` False). Step ``t`` (1-based) of segment ``a -> b``
        ends at ``a + sign(b - a) * min(t, |b - a|)`` per axis: the first
        ``min(|dx|, |dy|)`` steps are diagonal (``diagonal`` True), the rest straight.
        """
        a = cells[:, :-1, :, None]  # (n, S, 2, 1)
        d = cells[:, 1:, :, None] - a
        size = np.abs(d)
        steps, diagonal_steps = size.max(axis=2), size.min(axis=2)  # (n, S, 1)
        t = np.arange(1, max(int(steps.max(initial=0)), 1) + 1)  # (L,)
        at = a + np.sign(d) * np.minimum(t, size)  # (n, S, 2, L)
        return at[:, :, 0], at[:, :, 1], t <= steps, t <= diagonal_steps

    def _violations(self, cells: np.ndarray) -> np.ndarray:
        """Per step ``(n, K+1, L)``: 1 for a blocked cell entered, +1 for a diagonal cutting a blocked side cell."""
        x, y, valid, diagonal = self._walk(cells)
        blocked = self.blocked.ravel()
        width = self.width
        here = y * width + x
        entered = blocked[here]
        # A diagonal step from (x - sx, y - sy) to (x, y) passes between (x, y - sy) and (x - sx, y).
        sx = np.sign(cells[:, 1:, 0] - cells[:, :-1, 0])[..., None]
        sy = np.sign(cells[:, 1:, 1] - cells[:, :-1, 1])[..., None]
        cut = diagonal & (blocked[here - width * sy] | blocked[here - sx])
        return np.where(valid, entered.astype(np.int64) + cut, 0)
