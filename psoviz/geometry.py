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
    "path_collision_length",
    "segment_lengths",
    "polyline_length",
    "segment_rectangle_distance",
    "path_clearance",
    "path_smoothness",
]

CONTACT_TOLERANCE = 1e-9


def segment_lengths(points: np.ndarray) -> np.ndarray:
    """Lengths of the segments of polylines ``(..., P, 2)`` -> ``(..., P-1)``."""
    return np.linalg.norm(np.diff(points, axis=-2), axis=-1)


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


def interior_length(a: np.ndarray, b: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """Length of each segment inside the open interior of each rectangle: ``(..., M)``.

    The hot path of the cost: per axis, the parameters where the segment
    crosses the slab's two lines. A segment parallel to an axis gets +-inf,
    or NaN when it lies on a line; ``fmin``/``fmax`` skip the NaN, which
    leaves exactly the segments strictly inside the slab, so running along
    an edge is free.
    """
    length = np.sqrt(((b - a) ** 2).sum(-1))[..., None]
    if rects.shape[0] == 0:
        return np.zeros(length.shape[:-1] + (0,))
    enter, leave = np.zeros_like(length), np.ones_like(length)
    with np.errstate(divide="ignore", invalid="ignore"):
        for axis in (0, 1):
            origin = a[..., axis, None]
            inverse = 1.0 / (b[..., axis, None] - origin)
            t_lo = (rects[:, axis] - origin) * inverse
            t_hi = (rects[:, axis + 2] - origin) * inverse
            enter = np.fmax(enter, np.fmin(t_lo, t_hi))
            leave = np.fmin(leave, np.fmax(t_lo, t_hi))
    return np.maximum(leave - enter, 0.0) * length


def escape_depth(a: np.ndarray, b: np.ndarray, rects: np.ndarray, crossing: np.ndarray) -> np.ndarray:
    """How far each segment's line must slide sideways to clear each rectangle: ``(..., M)``.

    ``crossing`` ``(..., M)`` marks the pairs that collide (e.g.
    ``interior_length(...) > 0``); the others get zero. Unlike the length
    inside, which is flat along a wall, this grows towards the middle of an
    obstacle and so points a colliding path to the obstacle's nearer end.
    """
    out = np.zeros(crossing.shape)
    *segment, rect = np.nonzero(crossing)  # usually few: computed for the colliding pairs only
    if rect.size == 0:
        return out
    start, d = a[tuple(segment)], (b - a)[tuple(segment)]
    normal = np.stack([-d[:, 1], d[:, 0]], axis=-1)
    normal /= np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), 1e-300)
    r = rects[rect]
    corners = np.stack([r[:, [0, 1]], r[:, [2, 1]], r[:, [2, 3]], r[:, [0, 3]]], axis=1)  # (C, 4, 2)
    offsets = ((corners - start[:, None, :]) * normal[:, None, :]).sum(-1)  # (C, 4)
    out[crossing] = np.maximum(np.minimum(-offsets.min(-1), offsets.max(-1)), 0.0)
    return out


def outside_length(a: np.ndarray, b: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Length of each segment outside the closed box ``(4,)``: ``(...)``."""
    lo, hi = box[:2], box[2:]
    if np.all((a >= lo) & (a <= hi)) and np.all((b >= lo) & (b <= hi)):
        # The box is convex: segments between points inside it stay inside (the usual case,
        # since the PSO keeps waypoints in the world).
        return np.zeros(a.shape[:-1])
    length = np.linalg.norm(b - a, axis=-1)
    inside = clipped_fraction(a, b, box[None, :], open_interior=False)[..., 0]
    return np.maximum(length * (1.0 - inside), 0.0)


def seam_length(a: np.ndarray, b: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """Length of axis-parallel segments running along a seam between rectangles.

    A segment on the shared edge of two touching obstacles is inside neither
    open interior but inside their union, e.g. along ``y = 1`` between cells
    ``[4,5]x[0,1]`` and ``[4,5]x[1,2]``. Exact for any layout: the segment is
    split at every rectangle edge and each piece is tested for being covered
    from both sides. ``a``, ``b``: ``(S, 2)``; returns ``(S,)``.
    """
    out = np.zeros(a.shape[0])
    if rects.shape[0] < 2:
        return out
    for axis in (0, 1):
        along, across = axis, 1 - axis
        on_line = (a[:, across] == b[:, across]) & (a[:, along] != b[:, along])
        line = a[:, across][:, None]
        on_some_edge = ((rects[None, :, across] == line) | (rects[None, :, across + 2] == line)).any(axis=1)
        for s in np.flatnonzero(on_line & on_some_edge):
            lo, hi = sorted((a[s, along], b[s, along]))
            cuts = np.unique(np.clip(np.concatenate(([lo, hi], rects[:, along], rects[:, along + 2])), lo, hi))
            mids, widths = (cuts[1:] + cuts[:-1]) / 2, np.diff(cuts)
            c = a[s, across]
            spans = (rects[None, :, along] < mids[:, None]) & (mids[:, None] < rects[None, :, along + 2])
            above = (spans & (rects[None, :, across] <= c) & (c < rects[None, :, across + 2])).any(axis=1)
            below = (spans & (rects[None, :, across] < c) & (c <= rects[None, :, across + 2])).any(axis=1)
            out[s] += widths[above & below].sum()
    return out


def path_collision_length(path: np.ndarray, rects: np.ndarray, box: np.ndarray) -> tuple[float, float]:
    """Exact verification of one path ``(P, 2)``: (length in obstacles, length out of bounds)."""
    a, b = path[:-1], path[1:]
    inside = interior_length(a, b, rects).sum() + seam_length(a, b, rects).sum()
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
