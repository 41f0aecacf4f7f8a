"""numba kernels of :mod:`psoviz.visibility` (imported on first use: numba costs ~0.4 s to import).

Compiled with ``cache=True``: the first process on a machine compiles (a few seconds), later ones
load the machine code from ``__pycache__``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_JIT = dict(cache=True, nogil=True, error_model="numpy")  # error_model: 1/0 is inf, as in numpy


@njit(**_JIT)
def _fmin(a, b):
    """np.fmin: the other operand when one is NaN."""
    if a != a:
        return b
    if b != b:
        return a
    return a if a <= b else b


@njit(**_JIT)
def _fmax(a, b):
    if a != a:
        return b
    if b != b:
        return a
    return a if a >= b else b


@njit(**_JIT)
def _interior(ox, oy, ix, iy, length, r):
    """geometry.interior_length for one segment and one rectangle, the same operations in order."""
    t0x = (r[0] - ox) * ix
    t1x = (r[2] - ox) * ix
    t0y = (r[1] - oy) * iy
    t1y = (r[3] - oy) * iy
    enter = _fmax(_fmax(0.0, _fmin(t0x, t1x)), _fmin(t0y, t1y))
    leave = _fmin(_fmin(1.0, _fmax(t0x, t1x)), _fmax(t0y, t1y))
    gap = leave - enter
    return (gap if gap > 0.0 else 0.0) * length


@njit(**_JIT)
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


@njit(**_JIT)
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
        # The segment's y range within this column (x range clipped to the segment).
        xl = max(gx + col * cs, min(ax, bx))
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
            rs, re_, rstep = r1, r0 - 1, -1
        else:
            rs, re_, rstep = r0, r1 + 1, 1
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


@njit(**_JIT)
def visible_edges(nodes, kind, rects, slabs, outside, grid, cell_start, cell_items, tol):
    """All visible node pairs (i < j) that could be edges of a shortest path.

    ``kind[v]``: bit 1 if v is an (xmin, ymin) or (xmax, ymax) corner of some rectangle, bit 2 if
    an (xmax, ymin) or (xmin, ymax) corner, 3 for start and goal (no restriction). A shortest path
    bends at a corner only around an obstacle having that corner, and then both its segments are
    tangent to that obstacle there: along directions with dx*dy <= 0 (bit 1) or >= 0 (bit 2).
    Pairs failing that at either end are skipped before any visibility test.
    ``outside[v]``: v lies outside the closed box (then its segments are tested against the slabs).
    """
    n = nodes.shape[0]
    stamp = np.zeros(rects.shape[0], np.int64)
    cand = np.empty(4096, np.int64)
    cap = 1024
    ei = np.empty(cap, np.int64)
    ej = np.empty(cap, np.int64)
    m = 0
    mark = 0
    for i in range(n):
        ax, ay = nodes[i, 0], nodes[i, 1]
        ki = kind[i]
        for j in range(i + 1, n):
            bx, by = nodes[j, 0], nodes[j, 1]
            prod = (bx - ax) * (by - ay)
            kj = kind[j]
            if not ((ki & 1 and prod <= 0.0) or (ki & 2 and prod >= 0.0)):
                continue
            if not ((kj & 1 and prod <= 0.0) or (kj & 2 and prod >= 0.0)):
                continue
            mark += 1
            if _blocked(ax, ay, bx, by, rects, slabs, outside[i] or outside[j],
                        grid, cell_start, cell_items, stamp, mark, cand, tol):
                continue
            if m == cap:
                cap *= 2
                ni = np.empty(cap, np.int64)
                nj = np.empty(cap, np.int64)
                ni[:m] = ei[:m]
                nj[:m] = ej[:m]
                ei, ej = ni, nj
            ei[m] = i
            ej[m] = j
            m += 1
    return ei[:m], ej[:m]
