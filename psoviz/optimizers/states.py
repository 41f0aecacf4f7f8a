"""Swarm states for optimizers that are not psoviz's: from positions and velocities to a SwarmState.

A :class:`~psoviz.pso.SwarmState` carries psoviz's GCPSO and sub-swarm fields. An optimizer
without them gets honest values: ``rho`` NaN (there is no search radius), ``subswarm`` all 0
(one swarm), ``inertia`` its own (NaN when it has none). ``successes``, ``failures`` and
``stall`` keep their meaning for any optimizer: consecutive iterations in which the global
best improved or did not, and iterations since it improved by more than ``epsilon``.
The personal bests follow eq. (1) (a particle keeps a new position only when it is strictly
better), the global best is the best personal best (the first particle on a tie).
"""

from __future__ import annotations

import math

import numpy as np

from ..cost.base import CostTerms
from ..errors import InputError
from ..events import Event, EventKind
from ..pso import SwarmState, initial_event, stall_after
from .base import Problem

__all__ = ["first_state", "next_state"]


def first_state(
    problem: Problem, positions: np.ndarray, velocities: np.ndarray, inertia: float = float("nan"),
    terms: CostTerms | None = None,
) -> SwarmState:
    """Iteration 0: ``positions`` and ``velocities`` ``(n, K, 2)``, evaluated unless ``terms`` are given."""
    positions, velocities = _checked(problem, positions, velocities)
    terms = terms if terms is not None else problem.cost(positions)
    costs = terms.total
    gbest = int(np.argmin(costs))
    return SwarmState(
        iteration=0, positions=positions, velocities=velocities, costs=costs, terms=terms,
        pbest_positions=positions.copy(), pbest_costs=costs.copy(), pbest_lengths=terms.length.copy(),
        pbest_collision_free=terms.collision_free.copy(), gbest_index=gbest,
        inertia=float(inertia), rho=float("nan"), successes=0, failures=0, stall=0,
        events=(initial_event(gbest, costs[gbest]),),
        subswarm=np.zeros(len(costs), dtype=np.int64),
    )


def next_state(
    problem: Problem, previous: SwarmState, positions: np.ndarray, velocities: np.ndarray,
    inertia: float = float("nan"), terms: CostTerms | None = None,
) -> SwarmState:
    """The state after ``previous``: the swarm moved to ``positions`` with ``velocities``, evaluated."""
    positions, velocities = _checked(problem, positions, velocities)
    terms = terms if terms is not None else problem.cost(positions)
    costs = terms.total
    improved = costs < previous.pbest_costs  # eq. (1)
    pbest_costs = np.where(improved, costs, previous.pbest_costs)
    leader = int(np.argmin(pbest_costs))
    old, new = previous.gbest_cost, float(pbest_costs[leader])
    events: tuple[Event, ...] = ()
    if new < old:
        successes, failures = previous.successes + 1, 0
        events = (Event(EventKind.IMPROVED, f"gbest improved: particle {leader} leads, cost {old:.6g} -> {new:.6g}"),)
    else:
        successes, failures = 0, previous.failures + 1
    stall = stall_after(previous, new, problem.settings.epsilon)
    return SwarmState(
        iteration=previous.iteration + 1, positions=positions, velocities=velocities, costs=costs, terms=terms,
        pbest_positions=np.where(improved[:, None, None], positions, previous.pbest_positions),
        pbest_costs=pbest_costs,
        pbest_lengths=np.where(improved, terms.length, previous.pbest_lengths),
        pbest_collision_free=np.where(improved, terms.collision_free, previous.pbest_collision_free),
        gbest_index=leader, inertia=float(inertia), rho=float("nan"),
        successes=successes, failures=failures, stall=stall, events=events, subswarm=previous.subswarm,
    )


def _checked(problem: Problem, positions: np.ndarray, velocities: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both as float arrays of the problem's shape; an optimizer's mistake is said in one line, not recorded."""
    arrays = []
    for name, values in (("positions", positions), ("velocities", velocities)):
        array = np.array(values, dtype=float)
        if array.size != math.prod(problem.shape):
            raise InputError(f"{name}: expected (particles, waypoints, 2) = {problem.shape}, got shape {array.shape}")
        array = array.reshape(problem.shape)
        if not np.isfinite(array).all():
            raise InputError(f"{name}: expected finite numbers, got {np.count_nonzero(~np.isfinite(array))} NaN or inf")
        arrays.append(array)
    return arrays[0], arrays[1]
