"""A user's own PSO loop as psoviz's swarm snapshots: checked arrays in, :class:`SwarmState` out.

:class:`UserSwarm` is what :class:`psoviz.Recording` feeds each ``log`` call through. It checks
the arrays (shapes, finite numbers, the same swarm size every iteration, iterations in order),
evaluates what the user left out with psoviz's path cost and tracks what PSO itself would:

* ``costs`` missing: the path cost of the positions (:func:`psoviz.cost.make_cost`). Given:
  the user's objective, while the cost terms (length, collision, bounds, collision-free) are
  always psoviz's own verdict on the positions, so feasibility is judged as for psoviz's runs.
* personal bests missing: tracked from the costs, eq. (1) (:func:`psoviz.pso.personal_bests`).
* the global best: the best personal best, the current leader kept on a tie, eq. (2); GCPSO's
  success and failure counts and the stall count follow it as in :func:`psoviz.pso.step`.
* velocities missing: NaN, "unknown": not drawn, ``mean_speed`` NaN (never zeros, which would
  say the swarm stood still).
* ``rho`` and ``inertia``: the user's when given, else NaN; ``subswarm``: None (one swarm).

A rejected call raises :class:`~psoviz.errors.InputError` and changes nothing: the next valid
call goes on from the last accepted one.
"""

from __future__ import annotations

import math
import re
from typing import Any, Mapping

import numpy as np

from . import pso
from .cost import SwarmCost
from .errors import InputError
from .events import Event
from .text import shown

__all__ = ["RESERVED_NAMES", "UserSwarm"]

# Names a user's extra number may not take: the metrics psoviz computes itself and log's own.
RESERVED_NAMES = frozenset({
    "gbest_cost", "gbest_length", "mean_cost", "median_cost", "diversity", "mean_speed", "feasible_fraction",
    "subswarms", "optimal_length", "iteration", "positions", "velocities", "costs", "pbest_positions",
    "pbest_costs",
})
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}")


def _array(name: str, value: Any, shape: tuple[int | None, ...], expected: str) -> np.ndarray:
    """``value`` as a float64 array of ``shape`` (None: any size), finite; an InputError otherwise."""
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected numbers in {expected}, got {shown(value)}") from None
    if array.ndim != len(shape) or any(want is not None and got != want for got, want in zip(array.shape, shape)):
        raise InputError(f"{name}: expected {expected}, got shape {array.shape}")
    if array.size == 0:
        raise InputError(f"{name}: expected {expected} with at least one particle and waypoint, got shape {array.shape}")
    bad = ~np.isfinite(array)
    if bad.any():
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InputError(f"{name}: expected finite numbers, got {array[where]} at index {list(where)}")
    return array


def _number(name: str, value: Any) -> float:
    """One finite number (a Python or numpy scalar, or a one-element array)."""
    if isinstance(value, (bool, np.bool_)) or isinstance(value, str):
        raise InputError(f"{name}: expected a number, got {shown(value)}")
    array = np.asarray(value) if not isinstance(value, (int, float)) else None
    if array is not None:
        if array.size != 1:
            raise InputError(f"{name}: expected one number per iteration (a time series), got an array of shape "
                             f"{array.shape}; per-particle arrays are not recorded")
        if not np.issubdtype(array.dtype, np.number) or np.issubdtype(array.dtype, np.bool_):
            raise InputError(f"{name}: expected a number, got {shown(value)}")
        value = array.reshape(()).item()
    number = float(value)
    if not math.isfinite(number):
        raise InputError(f"{name}: expected a finite number, got {number}")
    return number


def _iteration(value: Any, previous: int | None) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < 0:
        raise InputError(f"iteration: expected a whole number >= 0, got {shown(value)}")
    if previous is not None and value <= previous:
        raise InputError(f"iteration: expected a number above {previous} (the last one logged), got {int(value)}")
    return int(value)


def extras_of(values: Mapping[str, Any]) -> dict[str, float]:
    """The user's extra numbers, checked: names of letters, digits and underscores, none of psoviz's own."""
    extras = {}
    for name, value in values.items():
        if not isinstance(name, str) or not _NAME.fullmatch(name):
            raise InputError(f"{shown(name)}: expected a name of letters, digits and underscores for an extra series")
        if name in RESERVED_NAMES:
            raise InputError(f"{name}: psoviz computes this series itself; give yours another name")
        extras[name] = _number(name, value)
    return dict(sorted(extras.items()))


class UserSwarm:
    """The swarm of a user's loop, one checked :class:`~psoviz.pso.SwarmState` per iteration."""

    def __init__(self, cost: SwarmCost, epsilon: float):
        self.cost = cost
        self.epsilon = epsilon  # an improvement of the global best above this resets the stall count
        self.last: pso.SwarmState | None = None  # the last state accepted
        self.first_feasible: int | None = None  # the first iteration whose global best was collision-free

    @property
    def shape(self) -> tuple[int, int] | None:
        """(particles, waypoints) of the swarm so far, None before the first iteration."""
        return None if self.last is None else self.last.positions.shape[:2]

    def state(self, iteration: Any, positions: Any, *, velocities: Any = None, costs: Any = None,
              pbest_positions: Any = None, pbest_costs: Any = None, rho: Any = None, inertia: Any = None,
              extras: Mapping[str, Any] | None = None) -> pso.SwarmState:
        """The next state from the user's values, checked; :meth:`accept` it once it is recorded."""
        previous = self.last
        number = _iteration(iteration, previous.iteration if previous is not None else None)
        x = self._positions(positions)
        swarm = x.shape
        v = np.full(swarm, np.nan) if velocities is None else _array("velocities", velocities, swarm, _shape(swarm))
        terms = self.cost(x)
        if costs is None:
            f = terms.total
        else:
            f = _array("costs", costs, swarm[:1], f"an array of shape ({swarm[0]},), one cost per particle")
        bests = self._bests(x, terms, f, costs is not None, pbest_positions, pbest_costs)
        successes, failures, events, stall = self._record(number, bests)
        return pso.SwarmState(
            iteration=number, positions=x, velocities=v, costs=f, terms=terms,
            pbest_positions=bests.positions, pbest_costs=bests.costs, pbest_lengths=bests.lengths,
            pbest_collision_free=bests.collision_free, gbest_index=bests.leader,
            inertia=math.nan if inertia is None else _number("inertia", inertia),
            rho=math.nan if rho is None else _number("rho", rho),
            successes=successes, failures=failures, stall=stall, events=tuple(events), subswarm=None,
            extras=extras_of(extras or {}),
        )

    def accept(self, state: pso.SwarmState) -> None:
        """``state`` is recorded: the next iteration goes on from it."""
        if self.first_feasible is None and state.gbest_collision_free:
            self.first_feasible = state.iteration
        self.last = state

    def _positions(self, positions: Any) -> np.ndarray:
        if self.shape is None:
            return _array("positions", positions, (None, None, 2), "an array of shape (particles, waypoints, 2)")
        n, k = self.shape
        x = _array("positions", positions, (None, None, 2), f"an array of shape {(n, k, 2)} as in the iterations before")
        if x.shape[:2] != (n, k):
            raise InputError(f"positions: expected shape {(n, k, 2)} as in the iterations before "
                             f"({n} particles, {k} waypoints), got {x.shape}")
        return x

    def _bests(self, x: np.ndarray, terms: Any, costs: np.ndarray, own_costs: bool, pbest_positions: Any,
               pbest_costs: Any) -> pso.Bests:
        """The personal bests: the user's, or tracked from the costs (eq. 1); the leader (eq. 2)."""
        n = x.shape[0]
        if pbest_positions is None:
            if pbest_costs is not None:
                raise InputError("pbest_costs: given without pbest_positions; give both, or neither to have "
                                 "the personal bests tracked from the costs")
            if self.last is None:
                return pso.Bests(x, costs, terms.length, terms.collision_free, int(np.argmin(costs)))
            return pso.personal_bests(self.last, x, terms, costs)
        p = _array("pbest_positions", pbest_positions, x.shape, _shape(x.shape))
        p_terms = self.cost(p)
        if pbest_costs is None:
            if own_costs:
                raise InputError("pbest_costs: expected with pbest_positions when the costs are yours "
                                 "(psoviz cannot evaluate your objective)")
            pc = p_terms.total
        else:
            pc = _array("pbest_costs", pbest_costs, (n,), f"an array of shape ({n},), one cost per particle")
        leader = int(np.argmin(pc))
        if self.last is not None and pc[self.last.gbest_index] <= pc[leader]:
            leader = self.last.gbest_index  # a tie keeps the current leader, as psoviz's PSO does
        return pso.Bests(p, pc, p_terms.length, p_terms.collision_free, leader)

    def _record(self, iteration: int, bests: pso.Bests) -> tuple[int, int, list[Event], int]:
        """GCPSO's consecutive successes and failures of the global best, its events, the stall count."""
        last = self.last
        if last is None:
            return 0, 0, [pso.initial_event(bests.leader, bests.costs[bests.leader])], 0
        successes, failures, events = pso.leader_record(last, bests)
        return successes, failures, events, pso.stall_after(last, float(bests.costs[bests.leader]), self.epsilon)


def _shape(shape: tuple[int, ...]) -> str:
    return f"an array of shape {tuple(shape)}, like positions"
