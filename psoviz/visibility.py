"""The exact shortest collision-free path among axis-aligned rectangles, for large maps.

:func:`shortest_path` is what ``reference.visibility_optimum`` computes (Dijkstra over the
visibility graph of start, goal and the obstacle corners), in the same semantics, with the
outside of the world as one more obstacle:

* free space is the closed ``box`` minus the open interiors of the obstacles; touching an edge
  or passing through a corner is free;
* a zero-width seam is not: running along the shared edge of two touching obstacles is blocked,
  and so is running along the world border where an obstacle is flush with it (the outside of
  the box is four slabs, obstacles in the seam rule like any other);
* a segment is blocked when its length inside the open interiors (summed over obstacles), out of
  the box, or along a seam exceeds ``CONTACT_TOLERANCE``.

How it scales (benchmarks/optimum_scaling.py: 1,000 random obstacles in ~0.15 s, 10,000 in ~2 s;
the numpy oracle tests all node pairs against all obstacles, O(N^2 M)):

* **an ellipse round start and goal**: only nodes v with |start - v| + |v - goal| <= a bound on
  the optimum can be on a shortest path; the bound is 5 % over the straight line first, then the
  length found (see :func:`shortest_path`);

* **tangent pruning**: a shortest path bends at a corner only around an obstacle having that
  corner, with both its segments tangent to it there. At an (xmin, ymin) or (xmax, ymax) corner
  that is a direction with dx*dy <= 0, at the other two dx*dy >= 0. A pair failing this at
  either end is dropped before any geometry: about three quarters of the pairs;
* **an occlusion cull**: for each node, the obstacles near it hide angular bins beyond some
  distance (with margins that make the chord through the obstacle >= 1e-6, far above the
  tolerance). A node is paired only with the nodes in grid cells that some bin leaves in view,
  plus the nodes of equal x or y (axis directions are never culled). This replaces the O(N^2)
  pair enumeration by roughly O(N * visible neighbourhood);
* **a uniform grid** of the obstacles: a pair's segment is tested only against the obstacles in
  the cells it crosses, walked from one end and stopped at the first blocking one;
* all in numba kernels (:mod:`psoviz._visibility_numba`, imported on the first call, compiled
  once per machine: ``cache=True``). The per-obstacle test is ``geometry.interior_length``'s
  arithmetic operation for operation (also on the same node order), so the visibility decisions
  are the numpy code's; the seam rule is ``geometry.seam_length``'s with the four slabs added.

The cull only skips pairs the exact test would block (tests/test_visibility.py checks the edge
sets with and without it). Worst cases: an open world where everything in the ellipse sees
everything (O(N^2) visible pairs, each walked), and an enclosed goal (the whole graph, after
the rounds).
"""

from __future__ import annotations

import numpy as np

from .geometry import CONTACT_TOLERANCE, border_frame

__all__ = ["shortest_path", "visibility_graph", "visibility_nodes"]

OCCLUSION_RINGS = 2  # the occlusion cull looks at obstacles within this many grid cells of a node


def visibility_nodes(rects: np.ndarray, box: np.ndarray, start, goal) -> tuple[np.ndarray, np.ndarray]:
    """Nodes ``(N, 2)``: start, goal, then the distinct obstacle corners in the closed box and not
    strictly inside another obstacle (sorted, as ``reference.visibility_optimum`` orders them);
    and each node's corner kinds (see :func:`psoviz._visibility_numba.visible_edges`)."""
    rects = np.asarray(rects, float).reshape(-1, 4)
    box = np.asarray(box, float)
    corners = np.concatenate([rects[:, [0, 1]], rects[:, [2, 3]], rects[:, [2, 1]], rects[:, [0, 3]]])
    kinds = np.repeat(np.array([1, 1, 2, 2], np.int64), len(rects))
    in_world = np.all((corners >= box[:2]) & (corners <= box[2:]), axis=1)
    corners, kinds = corners[in_world], kinds[in_world]
    keep = ~_strictly_inside(corners, rects)
    unique, inverse = np.unique(corners[keep], axis=0, return_inverse=True)
    kind = np.zeros(len(unique), np.int64)
    np.bitwise_or.at(kind, inverse.reshape(-1), kinds[keep])
    nodes = np.concatenate([np.array([start, goal], float).reshape(2, 2), unique.reshape(-1, 2)])
    return nodes, np.concatenate([[3, 3], kind]).astype(np.int64)


def _strictly_inside(points: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """Whether each point lies in the open interior of some rectangle (sort-and-sweep over x)."""
    inside = np.zeros(len(points), bool)
    if len(rects) == 0 or len(points) == 0:
        return inside
    # Rectangles in blocks, points pre-selected by x with a sorted search: memory stays linear.
    order = np.argsort(points[:, 0], kind="stable")
    xs = points[order, 0]
    for r in rects:
        lo, hi = np.searchsorted(xs, r[0], side="right"), np.searchsorted(xs, r[2], side="left")
        if hi <= lo:
            continue
        idx = order[lo:hi]
        p = points[idx]
        hit = (r[0] < p[:, 0]) & (p[:, 0] < r[2]) & (r[1] < p[:, 1]) & (p[:, 1] < r[3])
        inside[idx[hit]] = True
    return inside


def _grid(rects: np.ndarray, box: np.ndarray, like: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A uniform grid over the box: (x0, y0, cell, nx, ny), CSR cell -> obstacles (closed extents).

    ``like``: the cells of that grid instead of ones sized for these rectangles."""
    x0, y0, x1, y1 = (float(v) for v in box)
    w, h = max(x1 - x0, 1e-12), max(y1 - y0, 1e-12)
    m = max(len(rects), 1)
    cell = np.sqrt(w * h / m)  # about one obstacle per cell
    if len(rects):
        typical = float(np.median(np.maximum(rects[:, 2] - rects[:, 0], rects[:, 3] - rects[:, 1])))
        cell = max(cell, 0.5 * typical) if typical > 0 else cell
    cell = max(cell, max(w, h) / 2048)
    nx, ny = int(np.ceil(w / cell)) or 1, int(np.ceil(h / cell)) or 1
    if like is not None:
        cell, nx, ny = float(like[2]), int(like[3]), int(like[4])
    cx0 = np.clip(np.floor((rects[:, 0] - x0) / cell), 0, nx - 1).astype(np.int64)
    cx1 = np.clip(np.floor((rects[:, 2] - x0) / cell), 0, nx - 1).astype(np.int64)
    cy0 = np.clip(np.floor((rects[:, 1] - y0) / cell), 0, ny - 1).astype(np.int64)
    cy1 = np.clip(np.floor((rects[:, 3] - y0) / cell), 0, ny - 1).astype(np.int64)
    # Obstacles entirely outside the box are not registered (the slabs cover them for the tests).
    outside = (rects[:, 2] < x0) | (rects[:, 0] > x1) | (rects[:, 3] < y0) | (rects[:, 1] > y1)
    cells, items = [], []
    for q in np.flatnonzero(~outside):
        xs, ys = np.arange(cx0[q], cx1[q] + 1), np.arange(cy0[q], cy1[q] + 1)
        c = (ys[:, None] * nx + xs[None, :]).reshape(-1)
        cells.append(c)
        items.append(np.full(len(c), q, np.int64))
    cells = np.concatenate(cells) if cells else np.zeros(0, np.int64)
    items = np.concatenate(items) if items else np.zeros(0, np.int64)
    order = np.argsort(cells, kind="stable")
    start = np.zeros(nx * ny + 1, np.int64)
    np.cumsum(np.bincount(cells, minlength=nx * ny), out=start[1:])
    return np.array([x0, y0, cell, nx, ny], float), start, items[order]


def _node_grid(nodes: np.ndarray, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """CSR cell -> nodes of the obstacle grid (nodes off the grid clamped to its border cells)."""
    x0, y0, cell, nx, ny = grid
    nx, ny = int(nx), int(ny)
    cx = np.clip(np.floor((nodes[:, 0] - x0) / cell), 0, nx - 1).astype(np.int64)
    cy = np.clip(np.floor((nodes[:, 1] - y0) / cell), 0, ny - 1).astype(np.int64)
    cells = cy * nx + cx
    start = np.zeros(nx * ny + 1, np.int64)
    np.cumsum(np.bincount(cells, minlength=nx * ny), out=start[1:])
    return start, np.argsort(cells, kind="stable").astype(np.int64)


def _strips(rects: np.ndarray) -> np.ndarray:
    """Occluders for the cull: the obstacles, plus the runs of obstacles touching or overlapping
    end to end with the same y extent (merged along x) or the same x extent (along y).

    A merged strip's interior lies in the union of the closed obstacles, so a line off the axes
    crossing it runs inside their open interiors for its whole chord but finitely many points:
    it hides what an obstacle would. On a lattice of unit cells this covers the directions
    through the cells' shared corners, which no single cell can.
    """
    out = [rects]
    for axis in (0, 1):
        lo, hi = axis, axis + 2  # merged along this axis
        other_lo, other_hi = 1 - axis, 3 - axis
        order = np.lexsort((rects[:, lo], rects[:, other_hi], rects[:, other_lo]))
        r = rects[order]
        merged = []
        current, count = None, 0
        for row in r:
            if (current is not None and row[other_lo] == current[other_lo] and row[other_hi] == current[other_hi]
                    and row[lo] <= current[hi]):
                current[hi] = max(current[hi], row[hi])
                count += 1
            else:
                if current is not None and count > 1:
                    merged.append(current)
                current, count = row.copy(), 1
        if current is not None and count > 1:
            merged.append(current)
        if merged:
            out.append(np.array(merged))
    return np.ascontiguousarray(np.concatenate(out))


def _axis_pairs(nodes: np.ndarray) -> np.ndarray:
    """(K, 2) i < j: each node with the next node of equal x (in y order) and of equal y (in x
    order); a node at the same point as another (start on a corner) is paired with it once."""
    pairs = []
    for axis in (0, 1):
        order = np.lexsort((nodes[:, 1 - axis], nodes[:, axis]))
        a, b = order[:-1], order[1:]
        same = nodes[a, axis] == nodes[b, axis]
        if axis == 1:
            same &= nodes[a, 0] != nodes[b, 0]  # the same point: paired in the x pass
        pairs.append(np.stack([np.minimum(a, b)[same], np.maximum(a, b)[same]], axis=1))
    return np.ascontiguousarray(np.concatenate(pairs).astype(np.int64))


def visibility_graph(rects, box, start, goal, cull: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pruned visibility graph: nodes ``(N, 2)`` (0 start, 1 goal, then
    :func:`visibility_nodes`' corners) and its edges ``i < j`` (two int arrays).

    Edges: the visible pairs tangent at their corner ends (all that a shortest path can use).
    ``cull=False`` tests every tangent pair instead of skipping the ones the occlusion cull
    proves hidden: the same edges, slower (for tests).
    """
    rects = np.ascontiguousarray(np.asarray(rects, float).reshape(-1, 4))
    box = np.asarray(box, float).reshape(4)
    nodes, kind = visibility_nodes(rects, box, start, goal)
    i, j = _edges(rects, box, np.ascontiguousarray(nodes), kind, cull)
    return nodes, i, j


def _prepare(rects: np.ndarray, box: np.ndarray, cull: bool) -> tuple:
    """What the edge search needs of the obstacles alone (the same for every node set)."""
    grid = _grid(rects, box)
    if not cull:
        return grid, None
    occluders = _strips(rects)
    return grid, (occluders, *_grid(occluders, box, grid[0]))


def _edges(rects: np.ndarray, box: np.ndarray, nodes: np.ndarray, kind: np.ndarray, cull: bool, prepared=None):
    from . import _visibility_numba as kernels  # numba: imported here, not with the module

    (grid, cell_start, cell_items), occlusion = prepared or _prepare(rects, box, cull)
    extent = np.abs(np.concatenate([rects.reshape(-1), box, nodes.reshape(-1)])).max()
    slabs = border_frame(box, 2.0 * extent + 1.0)
    outside = np.any((nodes < box[:2]) | (nodes > box[2:]), axis=1)
    in_box = bool(cull and not outside.any())
    if cull:
        hidden = kernels.occlusion(nodes, kind, *occlusion, OCCLUSION_RINGS, max(1e-6, 1e-9 * extent), box, in_box)
    else:
        hidden = np.full((len(nodes), kernels.NBINS), np.inf)
    node_start, node_items = _node_grid(nodes, grid)
    return kernels.visible_edges(
        nodes, kind, hidden, rects, slabs, outside, grid, cell_start, cell_items,
        node_start, node_items, _axis_pairs(nodes), in_box, CONTACT_TOLERANCE,
    )


ELLIPSE_SLACK = 1.05  # the first round's bound: 5 % over the straight line


def shortest_path(rects, box, start, goal) -> tuple[float, np.ndarray]:
    """The exact shortest collision-free path from ``start`` to ``goal``.

    ``rects``: ``(M, 4)`` obstacles ``xmin, ymin, xmax, ymax`` (already inflated by any
    clearance); ``box``: ``(4,)`` the region the path may use (``Scenario.free_box()``).
    Returns ``(length, path (P, 2))`` from start to goal; ``(inf, (0, 2) array)`` when the goal
    cannot be reached.

    In rounds over the nodes of an ellipse: a path through node v is at least
    |start - v| + |v - goal| long, so with a bound U on the optimum only the nodes with that sum
    <= U matter. Round one takes U = 5 % over the straight line; if the subgraph's optimum L is
    within U it is the optimum; if L > U, round two takes U = L (then exact); if no path was found,
    U doubles, up to all nodes (an enclosed goal costs the full graph and the rounds before).
    """
    rects = np.ascontiguousarray(np.asarray(rects, float).reshape(-1, 4))
    box = np.asarray(box, float).reshape(4)
    nodes, kind = visibility_nodes(rects, box, start, goal)
    reach = np.linalg.norm(nodes - nodes[0], axis=1) + np.linalg.norm(nodes - nodes[1], axis=1)
    bound = ELLIPSE_SLACK * reach[0]
    prepared = _prepare(rects, box, True)
    while True:
        keep = reach <= bound * (1 + 1e-9) + 1e-12
        keep[:2] = True
        index = np.flatnonzero(keep)
        edges = _edges(rects, box, np.ascontiguousarray(nodes[index]), kind[index], True, prepared)
        length, path = _dijkstra(nodes[index], *edges)
        if keep.all() or length <= bound:
            return length, path
        if np.isfinite(length):
            bound = length
        else:  # twice as far, and at least one more node
            bound = max(2.0 * bound, float(reach[~keep].min()))


def _dijkstra(nodes: np.ndarray, i: np.ndarray, j: np.ndarray) -> tuple[float, np.ndarray]:
    """Dijkstra from node 0 to node 1 over undirected edges (i, j) of Euclidean length."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    weights = np.linalg.norm(nodes[i] - nodes[j], axis=1)
    n = len(nodes)
    graph = coo_matrix((weights, (i, j)), shape=(n, n)).tocsr()
    distances, predecessors = dijkstra(graph, directed=False, indices=0, return_predecessors=True)
    if not np.isfinite(distances[1]):
        return float("inf"), np.zeros((0, 2))
    order = [1]
    while order[-1] != 0:
        order.append(int(predecessors[order[-1]]))
    return float(distances[1]), nodes[order[::-1]]
