"""numba kernels of :func:`psoviz.pso.move` and of a whole iteration (imported on first use, with the
compiled path cost).

Eqs. (3)-(5) and the clamps in one pass over the swarm instead of a dozen numpy temporaries, each
element computed by the numpy code's operations in its order (no fast-math: no fused multiply-add),
so the swarm's bits do not depend on which of the two ran. ``cache=True`` as in the other kernels.
numba's cache is checked against the source file of the function called only: after editing one of
the kernel modules, delete the ``*.nbi``/``*.nbc`` files of the modules that call it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._numba_support import JIT, maximum, minimum
from .cost._continuous_numba import path_terms


@njit(**JIT)
def move(x, v, pbest, social, r1, r2, r3, tau, rho, omega, c1, c2, low, high, lower, upper, positions, velocities):
    """pso.move into ``positions`` and ``velocities`` ``(n, K, 2)``; ``tau`` < 0 without GCPSO.

    ``social``: ``(n, K, 2)``, or gbest's ``(1, K, 2)`` for all; ``low`` ... ``upper``: SwarmLimits'
    values ``(2,)`` (one per axis: they are the same for every waypoint). Each particle's 2K
    coordinates are one flat row.
    """
    n, e = x.shape[0], 2 * x.shape[1]
    xf, vf, pf, r1f, r2f = x.reshape((n, e)), v.reshape((n, e)), pbest.reshape((n, e)), r1.reshape((n, e)), \
        r2.reshape((n, e))
    sf, r3f = social.reshape((social.shape[0], e)), r3.reshape(r3.size)
    at_row, speed_row = positions.reshape((n, e)), velocities.reshape((n, e))
    bounds = np.empty((4, e))  # the limits along a row: x, y, x, y, ...
    for i in range(e):
        bounds[0, i], bounds[1, i], bounds[2, i], bounds[3, i] = low[i % 2], high[i % 2], lower[i % 2], upper[i % 2]
    for p in range(n):
        sp = p if sf.shape[0] > 1 else 0
        for i in range(e):
            xi, vi = xf[p, i], vf[p, i]
            if p == tau:  # eq. (5)
                w = (pf[p, i] - xi) + omega * vi + rho * (1.0 - 2.0 * r3f[i])
            else:  # eq. (3)
                w = omega * vi + (c1 * r1f[p, i]) * (pf[p, i] - xi) + (c2 * r2f[p, i]) * (sf[sp, i] - xi)
            w = minimum(maximum(w, bounds[0, i]), bounds[1, i])
            moved = xi + w  # eq. (4)
            at = minimum(maximum(moved, bounds[2, i]), bounds[3, i])
            at_row[p, i] = at
            speed_row[p, i] = 0.0 if at != moved else w


@njit(**JIT)
def personal_bests(positions, terms, free, pbest, pbest_costs, pbest_lengths, pbest_free, gbest,
                   costs, bests, best_costs, best_lengths, best_free):
    """pso.personal_bests, eqs. (1)-(2), into ``costs`` ... ``best_free``; returns the leader.

    ``terms`` (3, n): length, collision, bounds of ``positions`` (their total is summed in
    CostTerms.total's order); ``gbest``: the current leader, kept on a tie.
    """
    n, k = positions.shape[0], positions.shape[1]
    for p in range(n):
        cost = (terms[0, p] + terms[1, p]) + terms[2, p]
        costs[p] = cost
        improved = cost < pbest_costs[p]  # (1); False for NaN, as in numpy
        source = positions if improved else pbest
        for j in range(k):  # element by element: slice assignment measured 2x slower here
            bests[p, j, 0], bests[p, j, 1] = source[p, j, 0], source[p, j, 1]
        if improved:
            best_costs[p], best_lengths[p], best_free[p] = cost, terms[0, p], free[p]
        else:
            best_costs[p], best_lengths[p], best_free[p] = pbest_costs[p], pbest_lengths[p], pbest_free[p]
    leader = 0  # (2): np.argmin, the first minimum, or the first NaN if any
    lowest = best_costs[0]
    for p in range(1, n):
        if lowest != lowest:
            break
        if best_costs[p] != best_costs[p] or best_costs[p] < lowest:
            leader, lowest = p, best_costs[p]
    if best_costs[gbest] <= best_costs[leader]:
        leader = gbest
    return leader


@njit(**JIT)
def iteration(x, v, pbest, pbest_costs, pbest_lengths, pbest_free, social, draws, limits, world, walls, tau, gbest,
              rho, omega, c1, c2, block, numbers, flags):
    """One PSO iteration on PathCost in one call: :func:`move`, the path cost's kernel, then
    :func:`personal_bests`; returns the leader.

    Packed to keep the call's arguments few (numba's dispatch costs ~0.13 us an array):
    ``draws``: r1, r2 and r3 one after the other (pso._draws); ``limits`` (4, 2): the move's
    ``low`` ... ``upper``; ``world``: PathCost.compiled_world's numbers (start, goal, box,
    tolerance, penalty, offset, seams, obstacles M, seam lines across x, then the lines) and
    ``walls`` its rectangles (the first M are the obstacles); written: ``block`` (3, n, K, 2)
    positions, velocities, personal bests; ``numbers`` (6, n) length, collision, bounds, total
    costs, personal best costs and lengths; ``flags`` (2, n) collision-free, of the personal bests.
    """
    n, k = x.shape[0], x.shape[1]
    size = n * k * 2
    r1, r2 = draws[:size].reshape((n, k, 2)), draws[size:2 * size].reshape((n, k, 2))
    r3 = draws[2 * size:2 * size + 2 * k].reshape((k, 2)) if tau >= 0 else r1[0]
    positions, velocities, bests = block[0], block[1], block[2]
    move(x, v, pbest, social, r1, r2, r3, tau, rho, omega, c1, c2, limits[0], limits[1], limits[2], limits[3],
         positions, velocities)
    m, across_x, lines = int(world[12]), int(world[13]), world[14:]
    path_terms(positions, world[0:2], world[2:4], walls[:m], world[4:8], walls, lines[:across_x], lines[across_x:],
               world[11] != 0.0, world[8], world[9], world[10], numbers[:3], flags[0])
    return personal_bests(positions, numbers[:3], flags[0], pbest, pbest_costs, pbest_lengths, pbest_free, gbest,
                          numbers[3], bests, numbers[4], numbers[5], flags[1])
