"""numba kernels of :func:`psoviz.pso.move` and of a whole iteration (imported on first use, with the
compiled path cost).

Eqs. (3)-(5) and the clamps in one pass over the swarm instead of a dozen numpy temporaries, each
element computed by the numpy code's operations in its order (no fast-math: no fused multiply-add),
so the swarm's bits do not depend on which of the two ran. ``cache=True`` as in the other kernels.
numba's cache is checked against the source file of the function called only: after editing one of
the kernel modules, delete the ``*.nbi``/``*.nbc`` files of the modules that call it.
"""

from __future__ import annotations

from numba import njit

from ._numba_support import JIT, maximum, minimum
from .cost._continuous_numba import path_terms


@njit(**JIT)
def move(x, v, pbest, social, r1, r2, r3, tau, rho, omega, c1, c2, low, high, lower, upper, positions, velocities):
    """pso.move into ``positions`` and ``velocities`` ``(n, K, 2)``; ``tau`` < 0 without GCPSO.

    ``social``: ``(n, K, 2)``, or gbest's ``(1, K, 2)`` for all; ``low`` ... ``upper``: SwarmLimits'
    values ``(2,)`` (one per axis: they are the same for every waypoint).
    """
    n, k = x.shape[0], x.shape[1]
    for p in range(n):
        sp = p if social.shape[0] > 1 else 0
        for j in range(k):
            for d in range(2):
                xi, vi = x[p, j, d], v[p, j, d]
                if p == tau:  # eq. (5)
                    w = (pbest[p, j, d] - xi) + omega * vi + rho * (1.0 - 2.0 * r3[j, d])
                else:  # eq. (3)
                    w = (omega * vi + (c1 * r1[p, j, d]) * (pbest[p, j, d] - xi)
                         + (c2 * r2[p, j, d]) * (social[sp, j, d] - xi))
                w = minimum(maximum(w, low[d]), high[d])
                moved = xi + w  # eq. (4)
                at = minimum(maximum(moved, lower[d]), upper[d])
                positions[p, j, d] = at
                velocities[p, j, d] = 0.0 if at != moved else w


@njit(**JIT)
def personal_bests(positions, terms, free, pbest, pbest_costs, pbest_lengths, pbest_free, gbest,
                   costs, bests, best_costs, best_lengths, best_free):
    """pso.personal_bests, eqs. (1)-(2), into ``costs`` ... ``best_free``; returns the leader.

    ``terms`` (3, n): length, collision, bounds of ``positions`` (their total is summed in
    CostTerms.total's order); ``gbest``: the current leader, kept on a tie.
    """
    n = positions.shape[0]
    for p in range(n):
        cost = (terms[0, p] + terms[1, p]) + terms[2, p]
        costs[p] = cost
        improved = cost < pbest_costs[p]  # (1); False for NaN, as in numpy
        if improved:
            bests[p] = positions[p]
            best_costs[p], best_lengths[p], best_free[p] = cost, terms[0, p], free[p]
        else:
            bests[p] = pbest[p]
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
def iteration(x, v, pbest, pbest_costs, pbest_lengths, pbest_free, social, r1, r2, r3, tau, gbest, rho, omega,
              c1, c2, low, high, lower, upper, start, goal, rects, box, walls, lines_x, lines_y, seams, tolerance,
              penalty, offset, positions, velocities, terms, free, costs, bests, best_costs, best_lengths, best_free):
    """One PSO iteration on PathCost in one call: :func:`move`, the path cost's kernel, then
    :func:`personal_bests`; returns the leader. The arguments are theirs, in their order."""
    move(x, v, pbest, social, r1, r2, r3, tau, rho, omega, c1, c2, low, high, lower, upper, positions, velocities)
    path_terms(positions, start, goal, rects, box, walls, lines_x, lines_y, seams, tolerance, penalty, offset,
               terms, free)
    return personal_bests(positions, terms, free, pbest, pbest_costs, pbest_lengths, pbest_free, gbest,
                          costs, bests, best_costs, best_lengths, best_free)
