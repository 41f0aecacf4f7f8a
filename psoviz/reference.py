"""Exact optima, the referee beside every PSO run.

* :func:`visibility_optimum`: the shortest collision-free polyline in the
  continuous world. Shortest paths among polygonal obstacles bend only at
  obstacle vertices, so Dijkstra over the visibility graph of start, goal and
  the (inflated) rectangle corners is exact.
* :func:`grid_optimum`: the shortest 8-connected path over cell midpoints
  (the paper's cell model); a diagonal move needs both side cells free.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from .errors import UnreachableGoalError
from .geometry import CONTACT_TOLERANCE, interior_length, outside_length, seam_length
from .grid import blocked_cells
from .scenario import Scenario

__all__ = ["Optimum", "numpy_visibility_optimum", "visibility_optimum", "grid_optimum", "optimum_for",
           "reachable_optimum"]


@dataclass(frozen=True)
class Optimum:
    """A shortest path, or none (``path`` empty, ``length`` inf) when the goal is enclosed."""

    length: float
    path: np.ndarray  # (P, 2), start to goal
    method: str  # "visibility graph" or "8-connected grid"

    @property
    def reachable(self) -> bool:
        return bool(np.isfinite(self.length))


def _shortest(nodes: np.ndarray, i: np.ndarray, j: np.ndarray, weights: np.ndarray, method: str) -> Optimum:
    """Dijkstra from node 0 to node 1 over undirected edges (i, j)."""
    n = len(nodes)
    graph = coo_matrix((weights, (i, j)), shape=(n, n)).tocsr()
    distances, predecessors = dijkstra(graph, directed=False, indices=0, return_predecessors=True)
    if not np.isfinite(distances[1]):
        return Optimum(length=float("inf"), path=np.zeros((0, 2)), method=method)
    order = [1]
    while order[-1] != 0:
        order.append(int(predecessors[order[-1]]))
    path = nodes[order[::-1]]
    return Optimum(length=float(distances[1]), path=path, method=method)


# From this many obstacles on, the compiled visibility graph (psoviz.visibility) is used. Below,
# numpy's all-pairs test is cheaper than loading the compiled kernels in a new process (~0.8 s
# from numba's cache): measured 0.2 s for 100 obstacles and 3.4 s for 300 in numpy, against
# 0.01 s and 0.06 s compiled once loaded (benchmarks/optimum_scaling.py).
COMPILED_FROM = 200


def visibility_optimum(scenario: Scenario) -> Optimum:
    """The exact shortest collision-free path in the continuous world."""
    rects = scenario.obstacle_bounds(inflated=True)
    if len(rects) < COMPILED_FROM:
        return numpy_visibility_optimum(scenario)
    from .visibility import shortest_path

    length, path = shortest_path(rects, scenario.free_box(), scenario.start, scenario.goal)
    return Optimum(length=float(length), path=path, method="visibility graph")


def numpy_visibility_optimum(scenario: Scenario) -> Optimum:
    """:func:`visibility_optimum` by testing every pair of nodes against every obstacle, in numpy.

    The test oracle of the compiled graph, and the faster one for small maps.
    """
    rects = scenario.obstacle_bounds(inflated=True)
    box = scenario.free_box()
    corners = np.concatenate(
        [rects[:, [0, 1]], rects[:, [2, 1]], rects[:, [2, 3]], rects[:, [0, 3]]], axis=0
    )
    in_world = np.all((corners >= box[:2]) & (corners <= box[2:]), axis=1)
    inside_other = (
        (rects[None, :, 0] < corners[:, None, 0]) & (corners[:, None, 0] < rects[None, :, 2])
        & (rects[None, :, 1] < corners[:, None, 1]) & (corners[:, None, 1] < rects[None, :, 3])
    ).any(axis=1) if len(rects) else np.zeros(len(corners), bool)
    corners = np.unique(corners[in_world & ~inside_other], axis=0)
    nodes = np.concatenate([[scenario.start, scenario.goal], corners]).astype(float)

    i, j = np.triu_indices(len(nodes), k=1)
    keep = np.ones(len(i), bool)
    # Chunked so that large maps stay within memory: (pairs x obstacles) per chunk.
    chunk = max(1, 2_000_000 // max(len(rects), 1))
    for lo in range(0, len(i), chunk):
        a, b = nodes[i[lo:lo + chunk]], nodes[j[lo:lo + chunk]]
        blocked = interior_length(a, b, rects).sum(-1) > CONTACT_TOLERANCE
        blocked |= outside_length(a, b, box) > CONTACT_TOLERANCE
        keep[lo:lo + chunk] = ~blocked
    i, j = i[keep], j[keep]
    seams = seam_length(nodes[i], nodes[j], rects, box) > CONTACT_TOLERANCE
    i, j = i[~seams], j[~seams]
    weights = np.linalg.norm(nodes[i] - nodes[j], axis=1)
    return _shortest(nodes, i, j, weights, "visibility graph")


def grid_optimum(scenario: Scenario) -> Optimum:
    """Shortest 8-connected path between the cells of start and goal, over cell midpoints."""
    blocked = blocked_cells(scenario)
    h, w = blocked.shape
    index = np.arange(h * w).reshape(h, w)
    i_list, j_list, weights = [], [], []
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        y0, y1 = slice(0, h - dy), slice(dy, h)
        x0, x1 = (slice(0, w - dx), slice(dx, w)) if dx >= 0 else (slice(-dx, w), slice(0, w + dx))
        free = ~blocked[y0, x0] & ~blocked[y1, x1]
        if dx and dy:
            # Diagonal moves may not cut the corner of a blocked side cell.
            free &= ~blocked[y0, x1] & ~blocked[y1, x0]
        i_list.append(index[y0, x0][free])
        j_list.append(index[y1, x1][free])
        weights.append(np.full(int(free.sum()), np.hypot(dx, dy)))
    cells = np.stack(np.divmod(np.arange(h * w), w)[::-1], axis=1) + 0.5  # (x, y) midpoints
    start = _cell_of(scenario.start, w, h)
    goal = _cell_of(scenario.goal, w, h)
    # Node 0 is the start cell and node 1 the goal cell, as _shortest expects.
    order = np.concatenate([[start, goal], np.setdiff1d(np.arange(h * w), [start, goal])])
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    i = rank[np.concatenate(i_list)]
    j = rank[np.concatenate(j_list)]
    if blocked.flat[start] or blocked.flat[goal] or start == goal:
        length = 0.0 if start == goal and not blocked.flat[start] else float("inf")
        path = cells[[start]] if np.isfinite(length) else np.zeros((0, 2))
        return Optimum(length=length, path=path, method="8-connected grid")
    return _shortest(cells[order], i, j, np.concatenate(weights), "8-connected grid")


def _cell_of(point: tuple[float, float], w: int, h: int) -> int:
    x = min(int(np.floor(point[0])), w - 1)
    y = min(int(np.floor(point[1])), h - 1)
    return y * w + x


def optimum_for(scenario: Scenario) -> Optimum:
    """The referee for the scenario's mode."""
    if scenario.pso.mode == "cells":
        return grid_optimum(scenario)
    return visibility_optimum(scenario)


def reachable_optimum(scenario: Scenario, where: str | None = None) -> Optimum:
    """:func:`optimum_for`, or :class:`~psoviz.errors.UnreachableGoalError` naming ``where``
    (default: the scenario's name) when no collision-free path exists at all."""
    optimum = optimum_for(scenario)
    if not optimum.reachable:
        raise UnreachableGoalError(f"{where or scenario.name}: the goal cannot be reached: no collision-free path "
                                   f"exists ({optimum.method})", scenario.name)
    return optimum
