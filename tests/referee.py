"""An independent referee of collision verdicts and exact optima: shapely and networkx.

Nothing here shares code with psoviz.geometry. The free space is the closed world minus the
open obstacles; a zero-width seam between touching obstacles, or between an obstacle and the
border, is forbidden. So: forbidden = union of the obstacles' boxes and of the outside of the
world, and a path is free iff its length in the *interior* of that set is (nearly) zero, which
lets it touch an edge from the free side but not run along a seam (a seam is interior to the
union).
"""

from __future__ import annotations

import itertools

import networkx as nx
import numpy as np
from shapely import LineString, box, unary_union
from shapely.geometry.base import BaseGeometry


def forbidden(rects: np.ndarray, world: np.ndarray) -> BaseGeometry:
    """The union of the obstacles ``(M, 4)`` and of a big box minus the world box ``(4,)``."""
    x0, y0, x1, y1 = (float(v) for v in world)
    margin = 10.0 * max(x1 - x0, y1 - y0)
    outside = box(x0 - margin, y0 - margin, x1 + margin, y1 + margin).difference(box(x0, y0, x1, y1))
    return unary_union([box(*map(float, r)) for r in rects] + [outside])


def interior_length(path: np.ndarray, region: BaseGeometry) -> float:
    """Length of the polyline ``(P, 2)`` in the interior of ``region``: in it minus on its boundary."""
    length = 0.0
    for a, b in zip(path[:-1], path[1:]):
        if np.array_equal(a, b):
            continue
        segment = LineString([tuple(a), tuple(b)])
        length += segment.intersection(region).length - segment.intersection(region.boundary).length
    return max(length, 0.0)


def is_free(path: np.ndarray, region: BaseGeometry) -> bool:
    total = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
    return interior_length(path, region) <= 1e-9 * max(total, 1.0)


def visibility_optimum(start, goal, rects: np.ndarray, world: np.ndarray) -> float:
    """Shortest free path by Dijkstra over start, goal and every obstacle corner."""
    region = forbidden(rects, world)
    corners = [(r[i], r[j]) for r in rects for i, j in ((0, 1), (2, 1), (2, 3), (0, 3))]
    nodes = list(dict.fromkeys([tuple(map(float, start)), tuple(map(float, goal))]
                                + [(float(x), float(y)) for x, y in corners]))
    graph = nx.Graph()
    graph.add_nodes_from(range(len(nodes)))
    for i, j in itertools.combinations(range(len(nodes)), 2):
        segment = np.array([nodes[i], nodes[j]])
        if is_free(segment, region):
            graph.add_edge(i, j, weight=float(np.hypot(*(segment[1] - segment[0]))))
    try:
        return float(nx.dijkstra_path_length(graph, 0, 1))
    except nx.NetworkXNoPath:
        return float("inf")
