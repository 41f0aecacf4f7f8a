"""The swarm's local refinement: leaders' paths bent at nearby obstacle corners or pulled taut.

A shortest path among rectangles bends only at obstacle corners, and may pass through a corner
(psoviz/geometry.py), even one where two obstacles touch. A continuous swarm reaches such a point
only by chance; this local search proposes it. For each leader path (K waypoints) the candidates
are: each waypoint moved onto one of its ``NEAREST_CORNERS`` nearest obstacle corners, and each
waypoint moved to the midpoint of its neighbours (pulled taut). All are judged by the run's own
path cost in one call; a leader keeps its best candidate only if that costs less than its path.
No random numbers, no exact optimum: only the world's obstacles and the cost the swarm uses.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .cost.base import CostTerms, SwarmCost

__all__ = ["NEAREST_CORNERS", "Refined", "obstacle_corners", "refine"]

NEAREST_CORNERS = 4  # corners tried per waypoint: enough for the corner a bend wraps, few paths to judge


class Refined(NamedTuple):
    """The leaders' paths after one refinement: take the ``improved`` rows, the others are the input's.

    ``lengths`` and ``collision_free`` are those of each leader's best candidate: read them on improved rows only.
    """

    positions: np.ndarray  # (m, K, 2)
    costs: np.ndarray  # (m,)
    lengths: np.ndarray  # (m,)
    collision_free: np.ndarray  # (m,) bool
    improved: np.ndarray  # (m,) bool


def obstacle_corners(cost: SwarmCost) -> np.ndarray:
    """The corners ``(4 R, 2)`` of the cost's obstacles (as the cost inflates them); none without ``rects``."""
    rects = np.asarray(getattr(cost, "rects", np.empty((0, 4))), dtype=float).reshape(-1, 4)
    x0, y0, x1, y1 = rects.T
    return np.stack([np.stack(pair, axis=-1) for pair in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))],
                    axis=1).reshape(-1, 2)


def _candidates(leaders: np.ndarray, ends: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Every one-waypoint change of each leader: ``(m, C, K, 2)``, C = K (corners + 1)."""
    m, k = leaders.shape[:2]
    full = np.concatenate([np.broadcast_to(ends[0], (m, 1, 2)), leaders, np.broadcast_to(ends[1], (m, 1, 2))], axis=1)
    moves = [(full[:, :-2] + full[:, 2:]) / 2.0]  # (m, K, 2): each waypoint between its neighbours
    if len(corners):
        distance = np.linalg.norm(leaders[:, :, None, :] - corners[None, None], axis=-1)  # (m, K, corners)
        near = min(NEAREST_CORNERS, len(corners))
        nearest = np.argsort(distance, axis=-1, kind="stable")[..., :near]  # (m, K, near)
        moves += [corners[nearest[..., j]] for j in range(near)]
    moves = np.stack(moves, axis=1)  # (m, M, K, 2): move M of waypoint k
    count = moves.shape[1]
    candidates = np.repeat(leaders[:, None, None], count, axis=1).repeat(k, axis=2)  # (m, M, K, K, 2)
    index = np.arange(k)
    candidates[:, :, index, index] = moves
    return candidates.reshape(m, count * k, k, 2)


def refine(leaders: np.ndarray, costs: np.ndarray, cost: SwarmCost, corners: np.ndarray) -> Refined:
    """Each leader path ``(m, K, 2)`` (costing ``costs``) replaced by its best one-waypoint change if cheaper."""
    m, k = leaders.shape[:2]
    ends = cost.paths(leaders[:1])[0, [0, -1]]
    candidates = _candidates(leaders, ends, corners)
    terms: CostTerms = cost(candidates.reshape(-1, k, 2))
    total = terms.total.reshape(m, -1)
    best = total.argmin(axis=1)
    rows = np.arange(m)
    picked = best + rows * total.shape[1]
    improved = total[rows, best] < costs
    keep = improved[:, None, None]
    return Refined(
        positions=np.where(keep, candidates[rows, best], leaders),
        costs=np.where(improved, total[rows, best], costs),
        lengths=terms.length[picked],
        collision_free=terms.collision_free[picked],
        improved=improved,
    )
