"""An independent referee of collision verdicts and exact optima: shapely and networkx.

Nothing here shares code with psoviz.geometry. The free space is the closed world minus the
open obstacles; a zero-width seam between touching obstacles, or between an obstacle and the
border, is forbidden. So: forbidden = union of the obstacles' boxes and of the outside of the
world, and a path is free iff its length in the *interior* of that set is (nearly) zero, which
lets it touch an edge from the free side but not run along a seam (a seam is interior to the
union).
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import shapely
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
    """The shortest path by shapely + networkx, from the definition.

    Forbidden region F = union of the closed obstacles and of the outside of the world (a big box
    minus the world box). Free space is the complement of F's *interior*: touching an edge or a
    corner is free; a seam between two touching obstacles, or between an obstacle and the outside,
    is in F's interior (the union dissolves it) and so is not.

    A segment is allowed iff its length inside interior(F) is <= 1e-9. Measured exactly for these
    axis-aligned layouts: the segment is cut at every vertical line x = (an obstacle's or the
    world's x) and every horizontal line y = (... y). Each piece then lies inside one open cell of
    that grid, or (an axis-parallel segment) inside one open edge of it, and whether a point lies in
    interior(F) is the same all along such a piece; so the piece's midpoint, tested with
    ``contains`` (true only for interior points, not for the boundary), decides for the whole
    piece. (``segment.intersection(F).length`` would not do: it counts running along F's
    boundary, which is allowed.)

    Nodes: start, goal and every obstacle corner (corners inside obstacles or outside the world
    get no allowed edges anyway).
    """
    rects = np.asarray(rects, float).reshape(-1, 4)
    x0, y0, x1, y1 = (float(v) for v in world)
    big = 10.0 * (abs(np.concatenate([rects.reshape(-1), [x0, y0, x1, y1]])).max() + 1.0)
    outside = shapely.box(-big, -big, big, big).difference(shapely.box(x0, y0, x1, y1))
    region = unary_union([shapely.box(*r) for r in rects] + [outside])
    shapely.prepare(region)
    xs = np.unique(np.concatenate([rects[:, [0, 2]].reshape(-1), [x0, x1]]))
    ys = np.unique(np.concatenate([rects[:, [1, 3]].reshape(-1), [y0, y1]]))
    corners = np.concatenate([rects[:, [0, 1]], rects[:, [2, 1]], rects[:, [2, 3]], rects[:, [0, 3]]])
    nodes = np.concatenate([[start, goal], corners]).astype(float)
    graph = nx.Graph()
    graph.add_nodes_from(range(len(nodes)))
    for i in range(len(nodes)):
        for j in range(i + 1, len(nodes)):
            a, b = nodes[i], nodes[j]
            d = b - a
            cuts = [0.0, 1.0]
            with np.errstate(divide="ignore", invalid="ignore"):
                for axis, lines in ((0, xs), (1, ys)):
                    if d[axis] != 0:
                        t = (lines - a[axis]) / d[axis]
                        cuts.extend(t[(t > 0) & (t < 1)].tolist())
            t = np.unique(cuts)
            mid = (t[1:] + t[:-1]) / 2
            px, py = a[0] + mid * d[0], a[1] + mid * d[1]
            if d[0] == 0:
                px = np.full_like(mid, a[0])  # exactly on its line, not a rounding away
            if d[1] == 0:
                py = np.full_like(mid, a[1])
            inside = shapely.contains_xy(region, px, py)
            if np.diff(t)[inside].sum() * np.hypot(*d) <= 1e-9:
                graph.add_edge(i, j, weight=float(np.hypot(*d)))
    try:
        return float(nx.dijkstra_path_length(graph, 0, 1))
    except nx.NetworkXNoPath:
        return float("inf")
