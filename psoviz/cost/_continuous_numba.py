"""numba kernel of :class:`psoviz.cost.PathCost` (imported on first use: numba costs ~0.4 s to import).

One loop over particles x segments x rectangles instead of numpy's passes over temporaries. Every
operation is the numpy code's own, in its order, summations included (numpy's pairwise sum is
spelled out in :func:`_pairwise`): the terms are bit-identical to the numpy oracle, so recordings
do not depend on which of the two ran. Compiled with ``cache=True``: the first process on a machine
compiles (a few seconds), later ones load the machine code from ``__pycache__``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._numba_support import JIT, fmax, fmin, maximum, minimum


_BLOCK = 128  # numpy's PW_BLOCKSIZE


@njit(**JIT)
def _leaf(values, lo, n):
    """numpy's pairwise_sum of ``values[lo:lo + n]`` for n <= 128: one block, eight accumulators."""
    if n < 8:
        res = -0.0
        for i in range(n):
            res += values[lo + i]
        return res
    r0, r1, r2, r3 = values[lo], values[lo + 1], values[lo + 2], values[lo + 3]
    r4, r5, r6, r7 = values[lo + 4], values[lo + 5], values[lo + 6], values[lo + 7]
    i = 8
    while i < n - n % 8:
        r0 += values[lo + i]
        r1 += values[lo + i + 1]
        r2 += values[lo + i + 2]
        r3 += values[lo + i + 3]
        r4 += values[lo + i + 4]
        r5 += values[lo + i + 5]
        r6 += values[lo + i + 6]
        r7 += values[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += values[lo + i]
        i += 1
    return res


@njit(**JIT)
def _pairwise(values, n):
    """numpy's pairwise_sum of ``values[:n]`` (``np.add.reduce`` on a contiguous axis).

    Above a block numpy recurses on halves (cut at a multiple of 8); here the same tree with an
    explicit stack (a recursive function loaded from numba's cache crashed the process).
    """
    if n <= _BLOCK:
        return _leaf(values, 0, n)
    los, sizes, split = np.empty(128, np.int64), np.empty(128, np.int64), np.zeros(128, np.bool_)
    sums = np.empty(128)
    top, done = 0, 0
    los[0], sizes[0] = 0, n
    while top >= 0:
        lo, size = los[top], sizes[top]
        if size <= _BLOCK:
            sums[done] = _leaf(values, lo, size)
            done += 1
            top -= 1
        elif not split[top]:
            split[top] = True
            half = size // 2
            half -= half % 8
            los[top + 1], sizes[top + 1], split[top + 1] = lo + half, size - half, False
            los[top + 2], sizes[top + 2], split[top + 2] = lo, half, False
            top += 2
        else:  # both halves summed: left, then right on the stack of sums
            sums[done - 2] = sums[done - 2] + sums[done - 1]
            done -= 1
            top -= 1
    return sums[0]


@njit(**JIT)
def _sum(values, n):
    """``values[:n].sum()``: the reduction starts from add's identity, 0.0."""
    return 0.0 + _pairwise(values, n)


@njit(**JIT)
def _interior(ox, oy, ix, iy, length, x0, y0, x1, y1):
    """geometry.interior_length of one segment and one rectangle, the same operations in order."""
    t0x = (x0 - ox) * ix
    t1x = (x1 - ox) * ix
    t0y = (y0 - oy) * iy
    t1y = (y1 - oy) * iy
    enter = fmax(fmax(0.0, fmin(t0x, t1x)), fmin(t0y, t1y))
    leave = fmin(fmin(1.0, fmax(t0x, t1x)), fmax(t0y, t1y))
    gap = leave - enter
    if gap != gap:
        return gap * length
    return (gap if gap > 0.0 else 0.0) * length


@njit(**JIT)
def _escape(ox, oy, dx, dy, x0, y0, x1, y1):
    """geometry.escape_depth of one colliding segment and rectangle."""
    length = maximum(math.sqrt(dy * dy + dx * dx), 1e-300)
    n0, n1 = -dy / length, dx / length
    o0 = (x0 - ox) * n0 + (y0 - oy) * n1
    o1 = (x1 - ox) * n0 + (y0 - oy) * n1
    o2 = (x1 - ox) * n0 + (y1 - oy) * n1
    o3 = (x0 - ox) * n0 + (y1 - oy) * n1
    low = minimum(minimum(minimum(o0, o1), o2), o3)
    high = maximum(maximum(maximum(o0, o1), o2), o3)
    return maximum(minimum(-low, high), 0.0)


@njit(**JIT)
def _slab(a, d, lo, hi):
    """clipped_fraction's closed slab of one axis: (t_enter, t_exit)."""
    if d == 0.0:
        if lo <= a and a <= hi:
            return -np.inf, np.inf
        return np.inf, -np.inf
    t_lo, t_hi = (lo - a) / d, (hi - a) / d
    if d > 0.0:
        return t_lo, t_hi
    return t_hi, t_lo


@njit(**JIT)
def _outside(ax, ay, bx, by, box):
    """geometry.outside_length of one segment (0 when both ends are in the box, as there)."""
    if (box[0] <= ax and box[1] <= ay and ax <= box[2] and ay <= box[3]
            and box[0] <= bx and box[1] <= by and bx <= box[2] and by <= box[3]):
        return 0.0
    dx, dy = bx - ax, by - ay
    length = math.sqrt(dx * dx + dy * dy)
    ex, fx = _slab(ax, dx, box[0], box[2])
    ey, fy = _slab(ay, dy, box[1], box[3])
    start = maximum(maximum(ex, ey), 0.0)
    stop = minimum(minimum(fx, fy), 1.0)
    inside = minimum(maximum(stop - start, 0.0), 1.0)
    return maximum(length * (1.0 - inside), 0.0)


@njit(**JIT)
def _seam(ax, ay, bx, by, walls, lines_x, lines_y, cuts, widths):
    """geometry.seam_length of one segment among ``walls`` (obstacles and border frame)."""
    if ay == by and ax != bx:
        along, c, lines = 0, ay, lines_y
    elif ax == bx and ay != by:
        along, c, lines = 1, ax, lines_x
    else:
        return 0.0
    hit = False
    for v in lines:
        hit = hit or v == c
    if not hit:
        return 0.0
    across = 1 - along
    a_al, b_al = (ax, bx) if along == 0 else (ay, by)
    lo, hi = min(a_al, b_al), max(a_al, b_al)
    m = walls.shape[0]
    cuts[0], cuts[1] = lo, hi
    for q in range(m):
        cuts[2 + 2 * q] = min(max(walls[q, along], lo), hi)
        cuts[3 + 2 * q] = min(max(walls[q, along + 2], lo), hi)
    ordered = np.sort(cuts)
    for piece in range(2 * m + 1):
        mid = (ordered[piece + 1] + ordered[piece]) / 2
        above = below = within = False
        for q in range(m):
            if walls[q, along] < mid and mid < walls[q, along + 2]:
                low, high = walls[q, across], walls[q, across + 2]
                above = above or (low <= c and c < high)
                below = below or (low < c and c <= high)
                within = within or (low < c and c < high)
        widths[piece] = ordered[piece + 1] - ordered[piece] if above and below and not within else 0.0
    return 0.0 + _sum(widths, 2 * m + 1)


@njit(**JIT)
def _extent(rects, box):
    """The largest coordinate of the world's rectangles and box, in absolute value."""
    extent = 0.0
    for q in range(4):
        extent = max(extent, abs(box[q]))
    for q in range(rects.shape[0]):
        for c in range(4):
            extent = max(extent, abs(rects[q, c]))
    return extent


@njit(**JIT)
def path_terms(positions, start, goal, rects, box, walls, lines_x, lines_y, seams, tolerance, penalty, offset,
               out, free):
    """PathCost's terms per particle: ``out`` (3, n) length, collision, bounds; ``free`` (n,) bool.

    A rectangle more than a margin away from a segment's bounding box is skipped: there numpy's
    operations give exactly 0.0 (the slab parameters of the near side are >= 1 or < 0 whatever the
    rounding, for a margin of a few ulps of the coordinates; 1e-12 of them is used), and most pairs
    are such. Not with an infinite length (0 * inf is NaN there) or NaN coordinates (every
    comparison is False). Sums of values all 0.0 are 0.0 without numpy's pairwise summation.
    """
    n, k = positions.shape[0], positions.shape[1]
    s, m = k + 1, rects.shape[0]
    lengths, outside, seam = np.empty(s), np.empty(s), np.empty(s)
    inside, depth = np.empty(s * m), np.empty(s * m)
    cuts, widths = np.empty(2 * walls.shape[0] + 2), np.empty(2 * walls.shape[0] + 1)
    extent = _extent(rects, box)
    for p in range(n):
        touched = away = False
        for j in range(s):
            ax, ay = (start[0], start[1]) if j == 0 else (positions[p, j - 1, 0], positions[p, j - 1, 1])
            bx, by = (goal[0], goal[1]) if j == k else (positions[p, j, 0], positions[p, j, 1])
            dx, dy = bx - ax, by - ay
            length = math.sqrt(dx * dx + dy * dy)
            lengths[j] = length
            lx, hx, ly, hy = min(ax, bx), max(ax, bx), min(ay, by), max(ay, by)
            margin = 1e-12 * (extent + max(max(abs(ax), abs(bx)), max(abs(ay), abs(by))))
            skip = length < np.inf
            ix, iy = 1.0 / dx, 1.0 / dy
            for q in range(m):
                x0, y0, x1, y1 = rects[q, 0], rects[q, 1], rects[q, 2], rects[q, 3]
                if skip and max(max(lx - x1, x0 - hx), max(ly - y1, y0 - hy)) > margin:  # one branch: measured 7 % less
                    inside[j * m + q] = 0.0
                    depth[j * m + q] = 0.0
                    continue
                v = _interior(ax, ay, ix, iy, length, x0, y0, x1, y1)
                inside[j * m + q] = v
                depth[j * m + q] = _escape(ax, ay, dx, dy, x0, y0, x1, y1) if v > tolerance else 0.0
                touched = touched or v != 0.0
            outside[j] = _outside(ax, ay, bx, by, box)
            away = away or outside[j] != 0.0
            if seams:
                seam[j] = _seam(ax, ay, bx, by, walls, lines_x, lines_y, cuts, widths)
        out[0, p] = _sum(lengths, s)
        within = _sum(inside, s * m) if touched else 0.0
        if seams:
            within = within + _sum(seam, s)
        beyond = _sum(outside, s) if away else 0.0
        # PathCost._terms: where(length > tolerance, penalty * severity + offset, 0.0)
        out[1, p] = penalty * (within + (_sum(depth, s * m) if touched else 0.0)) + offset if within > tolerance else 0.0
        out[2, p] = penalty * beyond + offset if beyond > tolerance else 0.0
        free[p] = within <= tolerance and beyond <= tolerance
