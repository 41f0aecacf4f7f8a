"""numba kernels of :mod:`psoviz.visibility` (imported on first use: numba costs ~0.4 s to import).

Compiled with ``cache=True``: the first process on a machine compiles (a few seconds), later ones
load the machine code from ``__pycache__``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._numba_support import JIT, fmax, fmin



@njit(**JIT)
def _interior(ox, oy, ix, iy, length, r):
    """geometry.interior_length for one segment and one rectangle, the same operations in order."""
    t0x = (r[0] - ox) * ix
    t1x = (r[2] - ox) * ix
    t0y = (r[1] - oy) * iy
    t1y = (r[3] - oy) * iy
    enter = fmax(fmax(0.0, fmin(t0x, t1x)), fmin(t0y, t1y))
    leave = fmin(fmin(1.0, fmax(t0x, t1x)), fmax(t0y, t1y))
    gap = leave - enter
    return (gap if gap > 0.0 else 0.0) * length


@njit(**JIT)
def _seam(ax, ay, bx, by, cand, ncand, rects, slabs, tol):
    """geometry.seam_length of one axis-parallel segment among the candidate rectangles and the slabs."""
    if ay == by and ax != bx:
        along = 0
        c = ay
        lo, hi = min(ax, bx), max(ax, bx)
    elif ax == bx and ay != by:
        along = 1
        c = ax
        lo, hi = min(ay, by), max(ay, by)
    else:
        return 0.0
    across = 1 - along
    # The rectangles whose closed extent meets the segment's line over [lo, hi].
    n = ncand + slabs.shape[0]
    sel = np.empty((n, 4))
    k = 0
    for q in range(n):
        r = rects[cand[q]] if q < ncand else slabs[q - ncand]
        if r[across] <= c <= r[across + 2] and r[along] < hi and r[along + 2] > lo:
            sel[k] = r
            k += 1
    if k < 2:
        return 0.0
    cuts = np.empty(2 * k + 2)
    cuts[0], cuts[1] = lo, hi
    for q in range(k):
        cuts[2 + 2 * q] = min(max(sel[q, along], lo), hi)
        cuts[3 + 2 * q] = min(max(sel[q, along + 2], lo), hi)
    cuts.sort()
    total = 0.0
    for p in range(len(cuts) - 1):
        width = cuts[p + 1] - cuts[p]
        if width <= 0.0:
            continue
        mid = (cuts[p + 1] + cuts[p]) / 2
        above = False
        below = False
        for q in range(k):
            if sel[q, along] < mid < sel[q, along + 2]:
                if sel[q, across] <= c < sel[q, across + 2]:
                    above = True
                if sel[q, across] < c <= sel[q, across + 2]:
                    below = True
        if above and below:
            total += width
            if total > tol:
                return total
    return total


@njit(**JIT)
def _blocked(ax, ay, bx, by, rects, slabs, use_slabs, grid, cell_start, cell_items, stamp, mark, cand, tol):
    """Whether segment a-b is blocked: inside open interiors (summed) > tol, or along a seam > tol.

    Candidate rectangles come from the uniform grid: every cell the segment meets (padded, so
    rounding cannot skip a cell), column by column from a's end (a blocking obstacle is usually
    near an end: the walk stops at the first).
    """
    gx, gy, cs = grid[0], grid[1], grid[2]
    nx, ny = int(grid[3]), int(grid[4])
    dx = bx - ax
    dy = by - ay
    length = math.sqrt(dx * dx + dy * dy)
    ix = 1.0 / dx
    iy = 1.0 / dy
    total = 0.0
    if use_slabs:
        for s in range(slabs.shape[0]):
            total += _interior(ax, ay, ix, iy, length, slabs[s])
        if total > tol:
            return True
    pad = 1e-9 * cs
    ca = int(math.floor((ax - gx) / cs))
    cb = int(math.floor((bx - gx) / cs))
    step = 1 if cb >= ca else -1
    c0 = min(max(int(math.floor((ax - pad * step - gx) / cs)), 0), nx - 1)
    c1 = min(max(int(math.floor((bx + pad * step - gx) / cs)), 0), nx - 1)
    ncand = 0
    col = c0
    while True:
        rs, re_, rstep = _column_rows(ax, ay, bx, by, dx, dy, col, gx, gy, cs, ny, pad)
        row = rs
        while row != re_:
            cell = row * nx + col
            for p in range(cell_start[cell], cell_start[cell + 1]):
                q = cell_items[p]
                if stamp[q] == mark:
                    continue
                stamp[q] = mark
                total += _interior(ax, ay, ix, iy, length, rects[q])
                if total > tol:
                    return True
                if ncand < cand.shape[0]:
                    cand[ncand] = q
                ncand += 1
            row += rstep
        if col == c1:
            break
        col += step
    if (dx == 0.0) != (dy == 0.0):  # axis-parallel: the seam rule
        if ncand > cand.shape[0]:  # more candidates than the buffer: all rectangles
            allq = np.arange(rects.shape[0])
            return _seam(ax, ay, bx, by, allq, rects.shape[0], rects, slabs, tol) > tol
        return _seam(ax, ay, bx, by, cand, ncand, rects, slabs, tol) > tol
    return False


@njit(**JIT)
def _column_rows(ax, ay, bx, by, dx, dy, col, gx, gy, cs, ny, pad):
    """The grid rows segment a-b meets in column ``col``, as (first, stop, step) in its direction."""
    xl = max(gx + col * cs, min(ax, bx))  # the column's x range clipped to the segment
    xh = min(gx + (col + 1) * cs, max(ax, bx))
    if dx != 0.0:
        ya = ay + (xl - ax) * (dy / dx)
        yb = ay + (xh - ax) * (dy / dx)
        ylo, yhi = min(ya, yb), max(ya, yb)
    else:
        ylo, yhi = min(ay, by), max(ay, by)
    ylo = max(ylo, min(ay, by)) - pad
    yhi = min(yhi, max(ay, by)) + pad
    r0 = min(max(int(math.floor((ylo - gy) / cs)), 0), ny - 1)
    r1 = min(max(int(math.floor((yhi - gy) / cs)), 0), ny - 1)
    if dy < 0.0:  # rows in the direction of travel too
        return r1, r0 - 1, -1
    return r0, r1 + 1, 1


NBINS = 64  # angular bins of the occlusion cull, in pseudo-angle (diamond angle) units [0, 4)
NSUB = 16  # sub-bins per bin: a bin is hidden by several obstacles, each hiding some sub-bins
MAX_RINGS = 16  # the cull looks for obstacles at most this many grid cells away


@njit(**JIT)
def _pseudo_angle(dx, dy):
    """A monotone stand-in for atan2 in [0, 4): 0 along +x, 1 along +y, 2 along -x, 3 along -y.

    d(pseudo)/d(angle) lies in [1/2, 1]: an angular margin of m pseudo units is at least m radians.
    """
    p = dy / (abs(dx) + abs(dy))
    if dx >= 0.0:
        a = p if p >= 0.0 else 4.0 + p
    else:
        a = 2.0 - p
    return a if a < 4.0 else a - 4.0


@njit(**JIT)
def _bins(dx, dy):
    """The cull's bins of direction (dx, dy) and of its reverse; dx, dy both nonzero.

    The quadrant from the signs (exact), the bin within it from the pseudo-angle's fraction,
    clamped to the quadrant: rounding can move a direction by an ulp, never across an axis.
    """
    q4 = NBINS // 4
    ax, ay = abs(dx), abs(dy)
    if dx > 0.0:
        q, f = (0, ay / (ax + ay)) if dy > 0.0 else (3, ax / (ax + ay))
    else:
        q, f = (1, ax / (ax + ay)) if dy > 0.0 else (2, ay / (ax + ay))
    k = min(int(f * q4), q4 - 1)
    return q * q4 + k, ((q + 2) % 4) * q4 + k


@njit(**JIT)
def _occlude_from_inside(px, py, r, sub, h):
    """An obstacle whose closed extent holds the node: the quadrants (exact, by the signs of dx
    and dy, as :func:`_bins` assigns them) whose every direction enters its open interior at
    once, with a chord of at least the node's distance to the sides it can leave through."""
    q4 = NBINS * NSUB // 4
    far = 0.0
    for k in range(4):
        cx = r[0] if k == 0 or k == 3 else r[2]
        cy = r[1] if k < 2 else r[3]
        far = max(far, math.sqrt((cx - px) ** 2 + (cy - py) ** 2))
    # For each quadrant (dx, dy signs): entered at once iff the node is below the top (dy > 0 ...).
    for q in range(4):
        sx = 1.0 if q == 0 or q == 3 else -1.0
        sy = 1.0 if q < 2 else -1.0
        room_x = r[2] - px if sx > 0 else px - r[0]
        room_y = r[3] - py if sy > 0 else py - r[1]
        # Entered at once: room on both sides of travel; then the chord is at least min(room).
        if room_x >= 4.0 * h and room_y >= 4.0 * h:
            for b in range(q * q4, (q + 1) * q4):
                if far < sub[b]:
                    sub[b] = far


@njit(**JIT)
def _occlude(px, py, ci, ri, reach, prev, rects, grid, cell_start, cell_items, stamp, mark, sub, ang,
             dist, h, row_hidden):
    """occlusion's work for one node over the obstacles within ``reach`` cells: fills ``sub``.

    ``prev`` >= 0: the cells within ``prev`` are done, and of the others only those towards a bin
    still open (``row_hidden`` inf) are looked at.
    """
    gx, gy, cs = grid[0], grid[1], grid[2]
    nx, ny = int(grid[3]), int(grid[4])
    width = 4.0 / (NBINS * NSUB)
    nsub = NBINS * NSUB
    for row in range(max(ri - reach, 0), min(ri + reach, ny - 1) + 1):
        for col in range(max(ci - reach, 0), min(ci + reach, nx - 1) + 1):
            cell = row * nx + col
            if cell_start[cell] == cell_start[cell + 1]:
                continue
            if prev >= 0:
                if abs(row - ri) <= prev and abs(col - ci) <= prev:
                    continue
                if _cell_hidden(px, py, gx + col * cs, gy + row * cs, gx + (col + 1) * cs,
                                gy + (row + 1) * cs, row_hidden):
                    continue
            for p in range(cell_start[cell], cell_start[cell + 1]):
                q = cell_items[p]
                if stamp[q] == mark:
                    continue
                stamp[q] = mark
                r = rects[q]
                if r[2] - r[0] < 4.0 * h or r[3] - r[1] < 4.0 * h:
                    continue
                if r[0] <= px <= r[2] and r[1] <= py <= r[3]:
                    _occlude_from_inside(px, py, r, sub, h)
                    continue
                far = 0.0
                for k in range(4):
                    cx = r[0] if k == 0 or k == 3 else r[2]
                    cy = r[1] if k < 2 else r[3]
                    ang[k] = _pseudo_angle(cx - px, cy - py)
                    dist[k] = math.sqrt((cx - px) ** 2 + (cy - py) ** 2)
                    far = max(far, dist[k])
                if ang.max() - ang.min() > 2.0:  # the span crosses the +x direction: unwrap
                    for k in range(4):
                        if ang[k] < 2.0:
                            ang[k] += 4.0
                klo, khi = 0, 0
                for k in range(4):
                    if ang[k] < ang[klo]:
                        klo = k
                    if ang[k] > ang[khi]:
                        khi = k
                lo = ang[klo] + 2.0 * h / dist[klo]
                hi = ang[khi] - 2.0 * h / dist[khi]
                b0 = int(math.ceil(lo / width))
                b1 = int(math.floor(hi / width))  # sub-bins b0 .. b1 - 1 lie inside [lo, hi]
                for b in range(b0, b1):
                    bb = b % nsub
                    if far < sub[bb]:
                        sub[bb] = far


@njit(**JIT)
def _direction(a):
    """A direction (unnormalized) of pseudo-angle a in [0, 4]."""
    q = min(int(a), 3)
    f = a - q
    if q == 0:
        return 1.0 - f, f
    if q == 1:
        return -f, 1.0 - f
    if q == 2:
        return f - 1.0, -f
    return f, f - 1.0


@njit(**JIT)
def _exit(px, py, ux, uy, box):
    """Distance from p, inside the closed box, to the box's boundary along direction u."""
    t = np.inf
    if ux > 0.0:
        t = min(t, (box[2] - px) / ux)
    elif ux < 0.0:
        t = min(t, (box[0] - px) / ux)
    if uy > 0.0:
        t = min(t, (box[3] - py) / uy)
    elif uy < 0.0:
        t = min(t, (box[1] - py) / uy)
    return max(t, 0.0) * math.sqrt(ux * ux + uy * uy)


@njit(**JIT)
def _box_reach(px, py, box, b):
    """The farthest point of the closed box from p within bin b's directions (p in the box).

    Along one side the distance is convex in the angle, so its maximum over the bin is at the
    bin's ends or at a box corner's direction inside it.
    """
    width = 4.0 / NBINS
    lo, hi = b * width, (b + 1) * width
    ux, uy = _direction(lo)
    far = _exit(px, py, ux, uy, box)
    ux, uy = _direction(hi)
    far = max(far, _exit(px, py, ux, uy, box))
    for k in range(4):
        cx = box[0] if k == 0 or k == 3 else box[2]
        cy = box[1] if k < 2 else box[3]
        if cx == px and cy == py:
            continue
        a = _pseudo_angle(cx - px, cy - py)
        if lo - 1e-12 <= a <= hi + 1e-12 or (b == 0 and a >= 4.0 - 1e-12):
            far = max(far, math.sqrt((cx - px) ** 2 + (cy - py) ** 2))
    return far


# Only for directions off the axes (dx != 0 and dy != 0); axis-parallel pairs are always tested.
#
# An obstacle R near the node (within some grid cells, not containing the node in its closed
# extent, sides >= 4 h) hides a sub-bin if the sub-bin lies inside R's angular span shrunk at
# each end by 2 h / (distance of that extreme corner) pseudo units: every line from the node in
# that sub-bin then passes at least h from R's extreme corners, so its chord through R is at
# least min(2 h, 4 h) -- far above CONTACT_TOLERANCE, rounding included. A point farther than R's
# farthest corner in such a direction is behind the whole chord: the segment to it is blocked.
# A bin's distance is the largest of its sub-bins'. This only skips pairs that the exact test
# would block; it never decides a visible one.
#
# Sub-bins of directions the node's tangent rule excludes (see :func:`visible_edges`: the open
# quadrants I and III for kind 1, II and IV for kind 2) get 0. A node with a bin still open
# looks again with twice the rings, up to MAX_RINGS.
#
# ``in_box``: all nodes lie in the closed ``box``; then no node lies beyond the box's boundary,
# and a bin's distance is at most the farthest boundary point in it (times 1 + 1e-9).
#
@njit(**JIT)
def occlusion(nodes, kind, rects, grid, cell_start, cell_items, rings, h, box, in_box):
    """(N, NBINS): for each node and direction bin, a distance beyond which everything is hidden."""
    n = nodes.shape[0]
    gx, gy, cs = grid[0], grid[1], grid[2]
    nx, ny = int(grid[3]), int(grid[4])
    hidden = np.full((n, NBINS), np.inf)
    stamp = np.zeros(rects.shape[0], np.int64)
    ang = np.empty(4)
    dist = np.empty(4)
    q4 = NBINS * NSUB // 4
    sub = np.empty(NBINS * NSUB)
    mark = 0
    for i in range(n):
        px, py = nodes[i, 0], nodes[i, 1]
        ci = min(max(int(math.floor((px - gx) / cs)), 0), nx - 1)
        ri = min(max(int(math.floor((py - gy) / cs)), 0), ny - 1)
        sub[:] = np.inf
        # The quadrants the tangent rule excludes (_bins puts a direction in its exact quadrant).
        if kind[i] == 1:
            sub[:q4] = 0.0
            sub[2 * q4:3 * q4] = 0.0
        elif kind[i] == 2:
            sub[q4:2 * q4] = 0.0
            sub[3 * q4:] = 0.0
        reach, prev = rings, -1
        while True:
            mark += 1
            _occlude(px, py, ci, ri, reach, prev, rects, grid, cell_start, cell_items, stamp, mark,
                     sub, ang, dist, h, hidden[i])
            done = True
            for b in range(NBINS):
                v = sub[b * NSUB:(b + 1) * NSUB].max()
                hidden[i, b] = v
                if not v < np.inf:
                    done = False
            if done or reach >= MAX_RINGS or reach >= max(nx, ny):
                break
            reach, prev = 2 * reach, reach
        if in_box:
            for b in range(NBINS):
                v = _box_reach(px, py, box, b) * (1.0 + 1e-9) + 1e-9 * cs
                if v < hidden[i, b]:
                    hidden[i, b] = v
    return hidden


@njit(**JIT)
def _pair(i, j, nodes, kind, hidden, rects, slabs, outside, grid, cell_start, cell_items, stamp, mark, cand, tol):
    """Whether pair (i, j) is an edge: tangent at both ends, not culled, not blocked."""
    ax, ay = nodes[i, 0], nodes[i, 1]
    bx, by = nodes[j, 0], nodes[j, 1]
    dx, dy = bx - ax, by - ay
    prod = dx * dy
    ki, kj = kind[i], kind[j]
    if not ((ki & 1 and prod <= 0.0) or (ki & 2 and prod >= 0.0)):
        return False
    if not ((kj & 1 and prod <= 0.0) or (kj & 2 and prod >= 0.0)):
        return False
    d2 = dx * dx + dy * dy
    if dx != 0.0 and dy != 0.0:  # off the axes: the cull
        bi, bj = _bins(dx, dy)
        far = hidden[i, bi]
        if d2 > far * far * (1.0 + 1e-9):
            return False
        far = hidden[j, bj]  # seen from j
        if d2 > far * far * (1.0 + 1e-9):
            return False
    return not _blocked(ax, ay, bx, by, rects, slabs, outside[i] or outside[j],
                        grid, cell_start, cell_items, stamp, mark, cand, tol)


@njit(**JIT)
def _cell_hidden(px, py, x0, y0, x1, y1, row):
    """Whether every point of the closed cell [x0, x1] x [y0, y1] off p's axes lies beyond p's
    cull distance ``row[bin]`` in its direction (so no node in it can be an edge of p's)."""
    dx = max(x0 - px, 0.0, px - x1)
    dy = max(y0 - py, 0.0, py - y1)
    near2 = dx * dx + dy * dy
    if near2 == 0.0 or (px >= x0 and px <= x1) or (py >= y0 and py <= y1):
        return False  # p's own row or column of cells: the span may reach 180 degrees
    lo, hi = 4.0, 0.0
    for k in range(4):
        a = _pseudo_angle((x0 if k == 0 or k == 3 else x1) - px, (y0 if k < 2 else y1) - py)
        lo, hi = min(lo, a), max(hi, a)
    if hi - lo > 2.0:  # across +x: the corners' angles either side of 0
        lo2, hi2 = 4.0, 0.0
        for k in range(4):
            a = _pseudo_angle((x0 if k == 0 or k == 3 else x1) - px, (y0 if k < 2 else y1) - py)
            if a < 2.0:
                a += 4.0
            lo2, hi2 = min(lo2, a), max(hi2, a)
        lo, hi = lo2, hi2
    # One more bin at either end: rounding can put a direction in a neighbouring bin.
    for b in range(int(math.floor(lo * (NBINS / 4.0))) - 1, int(math.floor(hi * (NBINS / 4.0))) + 2):
        far = row[b % NBINS]
        if not near2 > far * far * (1.0 + 1e-9):
            return False
    return True


# ``kind[v]``: bit 1 if v is an (xmin, ymin) or (xmax, ymax) corner of some rectangle, bit 2 if
# an (xmax, ymin) or (xmin, ymax) corner, 3 for start and goal (no restriction). A shortest path
# bends at a corner only around an obstacle having that corner, and then both its segments are
# tangent to that obstacle there: along directions with dx*dy <= 0 (bit 1) or >= 0 (bit 2).
# Pairs failing that at either end are skipped before any visibility test.
# ``hidden``: :func:`occlusion`'s distances; pairs hidden by it at either end are skipped too,
# and a node that sees nothing beyond a distance R in any direction is paired only with the
# nodes in the grid cells within R (``node_start``/``node_items``: the grid's cell -> nodes) off
# its axes. Along the axes (not culled), only ``axis_pairs`` are tested: each node with the
# next node of equal x (by y) and of equal y (by x). That loses nothing: a free segment through
# a node v splits at v into two free segments, both tangent at v (a line through a corner
# avoids the obstacle's open quadrant both ways only if it is tangent), of the same total
# length. (A collinear row of nodes along a free line was O(row^2) tests; on a lattice, most.)
# ``outside[v]``: v lies outside the closed box (then its segments are tested against the slabs).
#
@njit(**JIT)
def visible_edges(nodes, kind, hidden, rects, slabs, outside, grid, cell_start, cell_items,
                  node_start, node_items, axis_pairs, in_box, tol):
    """All visible node pairs (i < j) that could be edges of a shortest path."""
    n = nodes.shape[0]
    gx, gy, cs = grid[0], grid[1], grid[2]
    nx, ny = int(grid[3]), int(grid[4])
    stamp = np.zeros(rects.shape[0], np.int64)
    cand = np.empty(4096, np.int64)
    ei = np.empty(1024, np.int64)
    ej = np.empty(1024, np.int64)
    m = 0
    mark = 0
    for i in range(n):
        reach = hidden[i].max()
        if np.isfinite(reach) and reach * 2.0 < max(nx, ny) * cs:
            ci = int(math.floor((nodes[i, 0] - gx) / cs))
            ri = int(math.floor((nodes[i, 1] - gy) / cs))
            k = int(math.ceil(reach / cs)) + 1
            for row in range(max(ri - k, 0), min(ri + k, ny - 1) + 1):
                for col in range(max(ci - k, 0), min(ci + k, nx - 1) + 1):
                    cell = row * nx + col
                    if node_start[cell] == node_start[cell + 1]:
                        continue
                    if in_box and _cell_hidden(nodes[i, 0], nodes[i, 1], gx + col * cs, gy + row * cs,
                                               gx + (col + 1) * cs, gy + (row + 1) * cs, hidden[i]):
                        continue
                    for p in range(node_start[cell], node_start[cell + 1]):
                        j = node_items[p]
                        if j <= i or nodes[j, 0] == nodes[i, 0] or nodes[j, 1] == nodes[i, 1]:
                            continue
                        mark += 1
                        if _pair(i, j, nodes, kind, hidden, rects, slabs, outside, grid,
                                 cell_start, cell_items, stamp, mark, cand, tol):
                            ei, ej, m = _push(ei, ej, m, i, j)
        else:
            for j in range(i + 1, n):
                if nodes[j, 0] == nodes[i, 0] or nodes[j, 1] == nodes[i, 1]:
                    continue
                mark += 1
                if _pair(i, j, nodes, kind, hidden, rects, slabs, outside, grid,
                         cell_start, cell_items, stamp, mark, cand, tol):
                    ei, ej, m = _push(ei, ej, m, i, j)
    for p in range(axis_pairs.shape[0]):
        i, j = axis_pairs[p, 0], axis_pairs[p, 1]
        mark += 1
        if _pair(i, j, nodes, kind, hidden, rects, slabs, outside, grid,
                 cell_start, cell_items, stamp, mark, cand, tol):
            ei, ej, m = _push(ei, ej, m, i, j)
    return ei[:m], ej[:m]


@njit(**JIT)
def _push(ei, ej, m, i, j):
    """Append edge (i, j) at position ``m``, doubling the arrays when full."""
    if m == len(ei):
        ei, ej, _ = _grow(ei, ej, m)
    ei[m] = i
    ej[m] = j
    return ei, ej, m + 1


@njit(**JIT)
def _grow(ei, ej, m):
    cap = 2 * len(ei)
    ni = np.empty(cap, np.int64)
    nj = np.empty(cap, np.int64)
    ni[:m] = ei[:m]
    nj[:m] = ej[:m]
    return ni, nj, cap
