"""numba kernel of :func:`psoviz.pso.move` (imported on first use, with the compiled path cost).

Eqs. (3)-(5) and the clamps in one pass over the swarm instead of a dozen numpy temporaries, each
element computed by the numpy code's operations in its order (no fast-math: no fused multiply-add),
so the swarm's bits do not depend on which of the two ran. ``cache=True`` as in the other kernels.
"""

from __future__ import annotations

from numba import njit

from ._numba_support import JIT, maximum, minimum


@njit(**JIT)
def move(x, v, pbest, social, r1, r2, r3, tau, rho, omega, c1, c2, low, high, lower, upper, positions, velocities):
    """pso.move into ``positions`` and ``velocities`` ``(n, K, 2)``; ``tau`` < 0 without GCPSO.

    ``social``: ``(n, K, 2)``, or gbest's ``(1, K, 2)`` for all; ``low`` ... ``upper``: SwarmLimits' arrays.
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
                w = minimum(maximum(w, low[p, j, d]), high[p, j, d])
                moved = xi + w  # eq. (4)
                at = minimum(maximum(moved, lower[p, j, d]), upper[p, j, d])
                positions[p, j, d] = at
                velocities[p, j, d] = 0.0 if at != moved else w
