"""Exact, vectorized geometry of polylines against axis-aligned rectangles.

Conventions used throughout psoviz:

* a rectangle is ``(xmin, ymin, xmax, ymax)``; obstacles are stacked as ``(M, 4)``;
* segments are given by their start and end points, arrays ``(..., 2)``;
* an obstacle blocks only its *open interior*: a path may touch an edge, run
  along it, or pass through a corner (also between two diagonal cells);
* lengths within :data:`CONTACT_TOLERANCE` of zero count as touching, so that
  paths through corners computed in floating point are not called collisions.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "CONTACT_TOLERANCE",
    "clipped_fraction",
    "interior_length",
    "outside_length",
    "escape_depth",
    "seam_length",
    "border_frame",
    "path_collision_length",
    "segment_lengths",
    "polyline_length",
    "segment_rectangle_distance",
    "path_clearance",
    "path_smoothness",
]

CONTACT_TOLERANCE = 1e-9


def segment_lengths(points: np.ndarray) -> np.ndarray:
    """Lengths of the segments of polylines ``(..., P, 2)`` -> ``(..., P-1)``.

    Spelled out, the arithmetic of ``np.linalg.norm(np.diff(points, axis=-2), axis=-1)`` (the
    same bits) at a third of its overhead: the cost takes every particle's length each iteration.
    """
    points = _inexact(points)
    d = points[..., 1:, :] - points[..., :-1, :]
    if d.shape[-1] != 2:  # 3-D polylines too, as norm does (psoviz itself is 2-D)
        return np.sqrt(np.add.reduce(d * d, axis=-1))
    squares = d * d
    return np.sqrt(squares[..., 0] + squares[..., 1])


def _inexact(points: np.ndarray) -> np.ndarray:
    """Floating-point points: integers become float64, floats stay as they are (no copy)."""
    points = np.asarray(points)
    return points if np.issubdtype(points.dtype, np.inexact) else points.astype(float)


def _segments(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segment ends as floating-point arrays of one shape (either may be broadcast, e.g. one start)."""
    a, b = _inexact(a), _inexact(b)
    if a.shape != b.shape:
        a, b = np.broadcast_arrays(a, b)
    return a, b


def _coordinates(points: np.ndarray) -> np.ndarray:
    """Points ``(..., 2)`` as ``(2, ...)``, contiguous: each coordinate one block to loop over.

    numpy is slow on a trailing axis of two or a handful of elements (``(2,)`` or ``(M,)``
    operands broadcast over it): the loops below run over all the points at once instead.
    """
    return points.transpose((points.ndim - 1,) + tuple(range(points.ndim - 1))).copy()


def _within(points: np.ndarray, box: np.ndarray) -> bool:
    """Whether all points ``(..., 2)`` lie in the closed box ``(4,)`` (a NaN does not)."""
    coordinates = points.T.reshape(2, -1)  # x and y rows, the points in any order
    x0, y0 = coordinates.min(axis=1, initial=np.inf).tolist()
    x1, y1 = coordinates.max(axis=1, initial=-np.inf).tolist()
    return bool(box[0] <= x0 and box[1] <= y0 and x1 <= box[2] and y1 <= box[3])


def polyline_length(points: np.ndarray) -> np.ndarray:
    """Total length of polylines ``(..., P, 2)`` -> ``(...)``."""
    return segment_lengths(points).sum(axis=-1)


def clipped_fraction(
    a: np.ndarray, b: np.ndarray, rects: np.ndarray, open_interior: bool
) -> np.ndarray:
    """Fraction of each segment inside each rectangle (Liang-Barsky clipping).

    ``a``, ``b``: ``(..., 2)``; ``rects``: ``(M, 4)``; returns ``(..., M)`` in
    [0, 1]. With ``open_interior`` a segment lying on a rectangle's edge line is
    outside it (touching is free); otherwise the closed rectangle counts.
    """
    a = a[..., None, :]
    d = b[..., None, :] - a
    lo, hi = rects[:, :2], rects[:, 2:]
    # Per axis: the parameter interval [t_enter, t_exit] inside the slab lo < a + t d < hi.
    with np.errstate(divide="ignore", invalid="ignore"):
        t_lo = (lo - a) / d
        t_hi = (hi - a) / d
    t_enter = np.where(d > 0, t_lo, t_hi)
    t_exit = np.where(d > 0, t_hi, t_lo)
    parallel = d == 0
    if open_interior:
        in_slab = (lo < a) & (a < hi)
    else:
        in_slab = (lo <= a) & (a <= hi)
    t_enter = np.where(parallel, np.where(in_slab, -np.inf, np.inf), t_enter)
    t_exit = np.where(parallel, np.where(in_slab, np.inf, -np.inf), t_exit)
    start = np.maximum(np.max(t_enter, axis=-1), 0.0)
    stop = np.minimum(np.min(t_exit, axis=-1), 1.0)
    return np.clip(stop - start, 0.0, 1.0)


# Segment-rectangle pairs per block of interior_length. Its largest temporary, four doubles a
# pair, then stays below the 128 KiB from which malloc maps fresh pages for an array (to be
# faulted in anew on every call, which took several times the arithmetic for 1,000 particles).
_BLOCK_PAIRS = 3072


def interior_length(a: np.ndarray, b: np.ndarray, rects: np.ndarray, lengths: np.ndarray | None = None) -> np.ndarray:
    """Length of each segment inside the open interior of each rectangle: ``(..., M)``.

    The hot path of the cost: per axis, the parameters where the segment
    crosses the slab's two lines. A segment parallel to an axis gets +-inf,
    or NaN when it lies on a line; ``fmin``/``fmax`` skip the NaN, which
    leaves exactly the segments strictly inside the slab, so running along
    an edge is free.

    Worked out rectangle-major, ``(M, segments)`` (see ``_coordinates``), in blocks of
    segments: elementwise the same operations in the same order as segment by segment.
    Measured against the same arithmetic broadcast as ``(..., M, 2)`` (same bits; best of 5):
    55 vs 189 us for 100 particles x 9 segments x 3 obstacles, 574 vs 2,486 us with 30.
    ``lengths``: the segments' lengths ``(...)`` when the caller has them already (the cost
    does, from :func:`segment_lengths`: the same values).
    """
    a, b = _segments(a, b)
    rects = _inexact(rects)
    origin = _coordinates(a)  # (axis, ...)
    d = _coordinates(b) - origin
    if lengths is None:
        squares = d * d
        length = np.sqrt(squares[0] + squares[1])
    else:
        length = np.asarray(lengths)
    m = rects.shape[0]
    out = np.empty(length.shape + (m,), dtype=np.result_type(length, rects))
    if m == 0:
        return out
    # (side, axis, M, 1): [[xmin, ymin], [xmax, ymax]], contiguous so that numpy lays out the
    # results below in this order too.
    lines = rects.T.copy().reshape(2, 2, m, 1)
    # All the segments in a row: (axis, 1, S), (S,) and (S, M).
    origin, length, flat = origin.reshape(2, 1, -1), length.reshape(-1), out.reshape(-1, m)
    size = max(_BLOCK_PAIRS // m, 16)
    with np.errstate(divide="ignore", invalid="ignore"):
        inverse = (1.0 / d).reshape(2, 1, -1)
        for lo in range(0, len(length), size):
            block = slice(lo, lo + size)
            t = lines - origin[..., block]  # (side, axis, M, block)
            t *= inverse[..., block]
            near, far = np.fmin(t[0], t[1]), np.fmax(t[0], t[1])  # (axis, M, block)
            enter = np.fmax(np.fmax(0.0, near[0]), near[1])
            leave = np.fmin(np.fmin(1.0, far[0]), far[1])
            flat[block] = (np.maximum(leave - enter, 0.0) * length[block]).T
    return out


# Rectangle columns of the corners (xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax).
_CORNER_X, _CORNER_Y = np.array([0, 2, 2, 0]), np.array([1, 1, 3, 3])


def escape_depth(a: np.ndarray, b: np.ndarray, rects: np.ndarray, crossing: np.ndarray) -> np.ndarray:
    """How far each segment's line must slide sideways to clear each rectangle: ``(..., M)``.

    ``crossing`` ``(..., M)`` marks the pairs that collide (e.g.
    ``interior_length(...) > 0``); the others get zero. Unlike the length
    inside, which is flat along a wall, this grows towards the middle of an
    obstacle and so points a colliding path to the obstacle's nearer end.
    """
    out = np.zeros(crossing.shape)
    a, b = _segments(a, b)
    pairs = crossing.reshape(-1).nonzero()[0]  # usually few: computed for the colliding pairs only
    if pairs.size == 0:
        return out
    segment, rect = np.divmod(pairs, rects.shape[0])
    start = a.reshape(-1, 2).take(segment, axis=0).T  # (2, C), coordinate-major as in interior_length
    d = b.reshape(-1, 2).take(segment, axis=0).T - start
    length = np.maximum(np.sqrt(d[1] * d[1] + d[0] * d[0]), 1e-300)  # of the normal (-dy, dx)
    normal = -d[1] / length, d[0] / length
    edges = rects.T.take(rect, axis=1)  # (4, C)
    # (corner - start) . normal, (4, C): the corners in the order of _CORNER_X and _CORNER_Y
    offsets = (
        (edges.take(_CORNER_X, axis=0) - start[0]) * normal[0]
        + (edges.take(_CORNER_Y, axis=0) - start[1]) * normal[1]
    )
    out.put(pairs, np.maximum(np.minimum(-offsets.min(axis=0), offsets.max(axis=0)), 0.0))
    return out


def outside_length(a: np.ndarray, b: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Length of each segment outside the closed box ``(4,)``: ``(...)``."""
    a, b = _segments(a, b)
    if _within(a, box) and _within(b, box):
        # The box is convex: segments between points inside it stay inside (the usual case,
        # since the PSO keeps waypoints in the world).
        return np.zeros(a.shape[:-1])
    length = np.linalg.norm(b - a, axis=-1)
    inside = clipped_fraction(a, b, box[None, :], open_interior=False)[..., 0]
    return np.maximum(length * (1.0 - inside), 0.0)


def border_frame(box: np.ndarray, thickness: float | None = None) -> np.ndarray:
    """The outside of the closed box ``(4,)`` as four overlapping rectangles ``(4, 4)``.

    The outside of the world is one more obstacle for the seam rule: an obstacle flush with the
    border leaves a zero-width seam between them that a path must not run along. The pieces
    overlap at the corners so that they leave no seams among themselves; any thickness would
    do (only their inner edges meet the world), the box's extent keeps them in scale.
    ``thickness``: thicker, for points outside the box that must still fall inside the frame.
    """
    x0, y0, x1, y1 = (float(v) for v in box)
    t = max(x1 - x0, y1 - y0, 1.0) if thickness is None else float(thickness)
    return np.array([
        [x0 - t, y0 - t, x0, y1 + t],  # left
        [x1, y0 - t, x1 + t, y1 + t],  # right
        [x0 - t, y0 - t, x1 + t, y0],  # bottom
        [x0 - t, y1, x1 + t, y1 + t],  # top
    ])


def seam_lines(rects: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The lines a seam can lie on: ``(x values, y values)``.

    A piece of a seam lies in no open interior, so the rectangles covering it from either side
    both have an edge on its line: one's low edge is the other's high edge there, and the two
    overlap along the line. Without such a pair (the usual layout) there is no seam.
    """
    rects = _inexact(rects).reshape(-1, 4)
    lines = []
    for across in (0, 1):
        along = 1 - across
        meet = rects[:, None, across + 2] == rects[None, :, across]  # [i, j]: i's high edge is j's low
        overlap = (np.maximum(rects[:, None, along], rects[None, :, along])
                   < np.minimum(rects[:, None, along + 2], rects[None, :, along + 2]))
        lines.append(np.unique(rects[:, across + 2][(meet & overlap).any(axis=1)]))
    return lines[0], lines[1]


def seam_length(a: np.ndarray, b: np.ndarray, rects: np.ndarray, box: np.ndarray | None = None,
                lines: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Length of axis-parallel segments running along a seam between rectangles.

    A segment on the shared edge of two touching obstacles is inside neither
    open interior but inside their union, e.g. along ``y = 1`` between cells
    ``[4,5]x[0,1]`` and ``[4,5]x[1,2]``. With ``box`` the outside of the box is
    one more obstacle (:func:`border_frame`), so a path may not run between the
    border and an obstacle flush with it either. Exact for any layout: the
    segment is split at every rectangle edge and each piece counts when it is
    covered from both sides but lies in no open interior (that length is
    :func:`interior_length`'s). ``a``, ``b``: ``(..., 2)``; returns ``(...)``. ``lines``: the
    rectangles' :func:`seam_lines` (with ``box``: including its frame), when the caller has them.
    """
    a, b = _segments(a, b)
    shape = a.shape[:-1]
    a, b = a.reshape(-1, 2), b.reshape(-1, 2)
    rects = _inexact(rects).reshape(-1, 4)
    if box is not None:
        rects = np.concatenate([rects, border_frame(box)])
    out = np.zeros(a.shape[0])
    if rects.shape[0] < 2:
        return out.reshape(shape)
    lines = seam_lines(rects) if lines is None else lines
    for along in (0, 1):
        across = 1 - along
        # Candidates first (usually none): axis-parallel segments on a line a seam can lie on.
        line = a[:, across]
        parallel = (line == b[:, across]) & (a[:, along] != b[:, along])
        if lines[across].size == 0 or not parallel.any():
            continue
        candidates = np.flatnonzero(parallel & np.isin(line, lines[across]))
        if candidates.size == 0:
            continue
        c = line[candidates][:, None, None]  # (C, 1, 1)
        lo = np.minimum(a[candidates, along], b[candidates, along])[:, None]
        hi = np.maximum(a[candidates, along], b[candidates, along])[:, None]
        edges = np.broadcast_to(rects[:, [along, along + 2]].reshape(1, -1), (len(candidates), 2 * len(rects)))
        cuts = np.sort(np.clip(np.concatenate([lo, hi, edges], axis=1), lo, hi), axis=1)  # (C, 2M+2)
        mids, widths = (cuts[:, 1:] + cuts[:, :-1])[..., None] / 2, np.diff(cuts, axis=1)
        spans = (rects[:, along] < mids) & (mids < rects[:, along + 2])  # (C, pieces, M)
        low, high = rects[:, across], rects[:, across + 2]
        above = (spans & (low <= c) & (c < high)).any(axis=-1)
        below = (spans & (low < c) & (c <= high)).any(axis=-1)
        within = (spans & (low < c) & (c < high)).any(axis=-1)
        out[candidates] += np.where(above & below & ~within, widths, 0.0).sum(axis=1)
    return out.reshape(shape)


def path_collision_length(path: np.ndarray, rects: np.ndarray, box: np.ndarray) -> tuple[float, float]:
    """Exact verification of one path ``(P, 2)``: (length in obstacles, length out of bounds)."""
    a, b = path[:-1], path[1:]
    inside = interior_length(a, b, rects).sum() + seam_length(a, b, rects, box).sum()
    return float(inside), float(outside_length(a, b, box).sum())


def _point_rectangle_distance(p: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """Distance of points ``(..., 2)`` to rectangles ``(M, 4)``: ``(..., M)``."""
    p = p[..., None, :]
    gap = np.maximum(np.maximum(rects[:, :2] - p, p - rects[:, 2:]), 0.0)
    return np.linalg.norm(gap, axis=-1)


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = b - a
    denom = np.maximum((d * d).sum(-1), 1e-300)
    t = np.clip(((p - a) * d).sum(-1) / denom, 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * d), axis=-1)


def segment_rectangle_distance(a: np.ndarray, b: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """Distance between segments ``(S, 2)`` and rectangles ``(M, 4)``: ``(S, M)``, 0 if they meet."""
    closed = clipped_fraction(a, b, rects, open_interior=False) > 0
    touches = closed | (_point_rectangle_distance(a, rects) == 0)
    ends = np.minimum(_point_rectangle_distance(a, rects), _point_rectangle_distance(b, rects))
    corners = np.stack(
        [rects[:, [0, 1]], rects[:, [2, 1]], rects[:, [2, 3]], rects[:, [0, 3]]], axis=1
    )  # (M, 4, 2)
    to_corners = _point_segment_distance(corners[None], a[:, None, None, :], b[:, None, None, :]).min(-1)
    return np.where(touches, 0.0, np.minimum(ends, to_corners))


def path_clearance(path: np.ndarray, rects: np.ndarray, world: np.ndarray) -> float:
    """Minimum distance from a path to any obstacle or the world border (OMPL's clearance)."""
    a, b = path[:-1], path[1:]
    border = np.min(np.minimum(path - world[:2], world[2:] - path))
    if rects.shape[0] == 0:
        return float(border)
    return float(min(border, segment_rectangle_distance(a, b, rects).min()))


def path_smoothness(path: np.ndarray) -> float:
    """OMPL's smoothness: sum over interior vertices of (2 (pi - angle) / (a + b))^2; 0 is straight."""
    if len(path) < 3:
        return 0.0
    seg = np.diff(path, axis=0)
    a, b = np.linalg.norm(seg[:-1], axis=1), np.linalg.norm(seg[1:], axis=1)
    c = np.linalg.norm(path[2:] - path[:-2], axis=1)
    keep = (a > 0) & (b > 0)
    a, b, c = a[keep], b[keep], c[keep]
    cos = (a * a + b * b - c * c) / (2 * a * b)
    valid = (cos > -1) & (cos < 1)
    turn = np.pi - np.arccos(cos[valid])
    return float(np.sum((2 * turn / (a[valid] + b[valid])) ** 2))
