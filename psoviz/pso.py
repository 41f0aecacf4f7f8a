"""The PSO core: swarm state as arrays, one pure ``step``. numpy only.

Equations are numbered as in the paper (Atiku et al., WCE 2018):

* (1) personal best update, (2) global best, (3) velocity, (4) position;
* (5) the perturbed global-best particle, which is van den Bergh's
  guaranteed-convergence PSO (GCPSO): the particle ``tau`` holding the global
  best moves to ``gbest + omega v + rho (1 - 2 r)``, and ``rho`` doubles after
  ``s_c`` consecutive successes and halves after ``f_c`` consecutive failures.

For the first ``merge_fraction`` of the iterations the swarm is split into
``subswarms`` islands (``SwarmState.subswarm``): the social term of (3) pulls
each particle to its own island's best, so islands settle in different ways
around the obstacles. Then they merge into the paper's single gbest swarm
(event ``"merge: ..."``); with ``merge_share`` the particles of the other
islands adopt the global best as their personal best, so the whole swarm
refines the winning path. The global best is always the best of all particles.

Usage::

    state = initialize(settings, cost, bounds, start, goal, rng)
    while stop_reason(state, settings) is None:
        state = step(state, settings, cost, bounds, rng)

The core knows nothing of files or viewers; each state is an immutable
snapshot an observer can keep.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property, lru_cache

import numpy as np

from .cost import CostTerms, SwarmCost
from .geometry import segment_lengths
from .scenario import PSOSettings

__all__ = ["SwarmState", "initialize", "mark_stopped", "step", "stop_reason"]

# Initialization, not tuned per scenario (see _random_paths):
ONE_VIA_SHARE = 0.5  # share of particles detouring through one via point; the others through two
WAYPOINT_JITTER = 0.5  # spacing jitter of waypoints along a detour, in units of the even spacing
INITIAL_SPEED = 0.1  # initial velocities are uniform within this fraction of v_max
_STOP_EVENT = "stop: "  # the event of a run's last state: "stop: <reason>"


def _frozen(array: np.ndarray) -> np.ndarray:
    """``array`` read-only for good: a view of it, frozen too, so nobody can unlock it again.

    One already read-only (frozen here before, carried from state to state) is kept as it is.
    """
    array = np.asarray(array)
    if not array.flags.writeable:
        return array
    array.flags.writeable = False
    return array.view()


@dataclass(frozen=True, eq=False)
class SwarmState:
    """The swarm after one iteration (iteration 0 is the initial swarm)."""

    iteration: int
    positions: np.ndarray  # (n, K, 2)
    velocities: np.ndarray  # (n, K, 2)
    costs: np.ndarray  # (n,) total cost of the current positions
    terms: CostTerms  # the named terms behind ``costs``
    pbest_positions: np.ndarray  # (n, K, 2)
    pbest_costs: np.ndarray  # (n,)
    pbest_lengths: np.ndarray  # (n,) path length of each personal best
    gbest_index: int  # the particle whose personal best is the global best (tau)
    inertia: float  # omega used to reach this state
    rho: float  # GCPSO search radius for the next step
    successes: int  # consecutive iterations in which the global best improved
    failures: int  # consecutive iterations in which it did not
    stall: int  # iterations since the global best last improved by more than epsilon
    events: tuple[str, ...] = ()  # what happened in this iteration, in words
    subswarm: np.ndarray | None = None  # (n,) the island of each particle, all 0 once merged

    @property
    def particles(self) -> int:
        return self.positions.shape[0]

    @property
    def gbest_position(self) -> np.ndarray:
        return self.pbest_positions[self.gbest_index]

    @property
    def gbest_cost(self) -> float:
        return float(self.pbest_costs[self.gbest_index])

    @property
    def gbest_length(self) -> float:
        return float(self.pbest_lengths[self.gbest_index])

    @property
    def gbest_collision_free(self) -> bool:
        """cost = length + collision + bounds: equal exactly when both penalties are 0."""
        return self.gbest_cost == self.gbest_length

    @property
    def is_last(self) -> bool:
        """Whether the run stops after this state (see :func:`mark_stopped`)."""
        return any(event.startswith(_STOP_EVENT) for event in self.events)

    @cached_property
    def metrics(self) -> dict[str, float]:
        """Convergence diagnostics of this iteration, computed once however many sinks ask.

        Written with bare ufunc reductions: the same arithmetic, summed in the same order, as
        ``mean`` and ``np.linalg.norm(axis=...)``, so the same bits (a recorder test compares
        them), at well under half their call overhead; every recorder pays this once per
        iteration.
        """
        n = self.particles
        add, sqrt = np.add.reduce, np.sqrt
        flat = self.positions.reshape(n, -1)
        deviation = flat - add(flat, axis=0) / n  # from the centroid, in the 2K-dim search space
        squares = self.velocities * self.velocities
        # (n, K) per-waypoint speed; a sum of two is a + b whichever way it is reduced
        speeds = sqrt(squares[..., 0] + squares[..., 1])
        costs = self.costs
        feasible = np.count_nonzero(self.terms.collision_free)
        return {
            "gbest_cost": self.gbest_cost,
            "gbest_length": self.gbest_length,
            "mean_cost": float(add(costs) / n),
            "median_cost": float(np.median(costs)),
            # Mean distance to the swarm's centroid in the 2K-dimensional search space.
            "diversity": float(add(sqrt(add(deviation * deviation, axis=1))) / n),
            "mean_speed": float(add(speeds, axis=None) / speeds.size),
            "feasible_fraction": float(feasible / n),
            "rho": float(self.rho),
            "inertia": float(self.inertia),
            "subswarms": float(self.subswarm.max() + 1),
        }


_ARRAYS = ("positions", "velocities", "costs", "pbest_positions", "pbest_costs", "pbest_lengths", "subswarm")


def _make_state(**fields) -> SwarmState:
    """A state of fresh arrays (or ones already frozen), made read-only here for good."""
    for key in _ARRAYS:
        fields[key] = _frozen(fields[key])
    # What the frozen dataclass's __init__ does, without its object.__setattr__ per field (2 us,
    # 4% of a 100-particle step). Every field is given, so no default is skipped.
    state = object.__new__(SwarmState)
    state.__dict__.update(fields)
    return state


def _extent(bounds: np.ndarray) -> np.ndarray:
    return bounds[2:] - bounds[:2]


@lru_cache(maxsize=2)  # ~5 MB an entry at 10,000 particles: the run in progress and one more
def _limits(clamp: float, bounds: bytes, shape: tuple[int, ...]) -> tuple[np.ndarray, ...]:
    """``(-v_max, v_max, lower, upper)`` broadcast to a swarm's shape, read-only: built once per run.

    Full-size operands rather than ``(2,)`` ones: numpy runs a ``(2,)`` operand broadcast over
    ``(n, K, 2)`` in an inner loop of two elements, which makes each clamp several times slower.
    ``bounds`` is the float64 box's bytes: as floats, a box at -0.0 would hit one cached at 0.0
    and the clamped waypoints' zeros would change sign with what ran before in the process.
    """
    box = np.frombuffer(bounds, dtype=float)
    v_max = clamp * _extent(box)
    return tuple(_frozen(np.broadcast_to(limit, shape).copy()) for limit in (-v_max, v_max, box[:2], box[2:]))


def _subswarms(settings: PSOSettings) -> int:
    """How many sub-swarms the run starts with (one when there is no island phase)."""
    if settings.merge_iteration <= 0:
        return 1
    return max(1, min(settings.subswarms, settings.particles))


def _leaders(pbest_costs: np.ndarray, count: int) -> np.ndarray:
    """Index of the best personal best of each sub-swarm: ``(count,)``, the first particle on a tie.

    Particle i is in sub-swarm ``i mod count`` (see :func:`initialize`): laid out in rows of
    ``count`` (the last one padded with +inf), the sub-swarms are the columns.
    """
    rows = -(-len(pbest_costs) // count)
    padding = rows * count - len(pbest_costs)
    if padding:
        pbest_costs = np.concatenate([pbest_costs, np.full(padding, np.inf)])
    return pbest_costs.reshape(rows, count).argmin(axis=0) * count + np.arange(count)


def _random_paths(settings: PSOSettings, start: np.ndarray, goal: np.ndarray, bounds: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Waypoints spread along start -> via points -> goal, via points uniform in the world.

    No planner is involved: each particle is a random detour, one or two via
    points, so the swarm starts spread over every way around the obstacles.
    """
    n, k = settings.particles, settings.waypoints
    vias = rng.uniform(bounds[:2], bounds[2:], size=(n, 2, 2))
    one_via = rng.random(n) < ONE_VIA_SHARE
    vias[one_via, 1] = vias[one_via, 0]
    corners = np.concatenate(
        [np.broadcast_to(start, (n, 1, 2)), vias, np.broadcast_to(goal, (n, 1, 2))], axis=1
    )  # (n, 4, 2)
    legs = segment_lengths(corners)  # (n, 3)
    cumulative = np.concatenate([np.zeros((n, 1)), np.cumsum(legs, axis=1)], axis=1)  # (n, 4)
    jitter = rng.uniform(-WAYPOINT_JITTER, WAYPOINT_JITTER, size=(n, k)) / (k + 1)
    fractions = np.sort(np.clip((np.arange(1, k + 1) / (k + 1)) + jitter, 0.0, 1.0), axis=1)
    arc = fractions * cumulative[:, -1:]
    leg = np.clip((arc[:, :, None] >= cumulative[:, None, 1:-1]).sum(-1), 0, 2)  # (n, k)
    rows = np.arange(n)[:, None]
    leg_start, leg_end = corners[rows, leg], corners[rows, leg + 1]
    leg_length = np.maximum(legs[rows, leg], 1e-300)
    t = np.clip((arc - cumulative[rows, leg]) / leg_length, 0.0, 1.0)
    return leg_start + t[..., None] * (leg_end - leg_start)


def initialize(
    settings: PSOSettings,
    cost: SwarmCost,
    bounds: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    rng: np.random.Generator,
    seed_positions: np.ndarray | None = None,
) -> SwarmState:
    """The initial swarm (iteration 0), evaluated. ``seed_positions`` (m, K, 2) replace the first m particles."""
    positions = _random_paths(settings, np.asarray(start, float), np.asarray(goal, float), bounds, rng)
    if seed_positions is not None:
        positions[: len(seed_positions)] = seed_positions
    v_max = settings.velocity_clamp * _extent(bounds)
    velocities = rng.uniform(-1.0, 1.0, size=positions.shape) * v_max * INITIAL_SPEED
    terms = cost(positions)
    costs = terms.total
    gbest = int(np.argmin(costs))
    return _make_state(
        iteration=0, positions=positions, velocities=velocities, costs=costs, terms=terms,
        pbest_positions=positions.copy(), pbest_costs=costs.copy(), pbest_lengths=terms.length.copy(),
        gbest_index=gbest,
        inertia=settings.inertia(0), rho=settings.rho * float(_extent(bounds).max()),
        successes=0, failures=0, stall=0, events=(f"initial gbest: particle {gbest}, cost {costs[gbest]:.6g}",),
        subswarm=np.arange(settings.particles) % _subswarms(settings),
    )


def step(
    state: SwarmState,
    settings: PSOSettings,
    cost: SwarmCost,
    bounds: np.ndarray,
    rng: np.random.Generator,
) -> SwarmState:
    """One PSO iteration: eqs. (3)-(5), then (1)-(2) and the GCPSO radius update."""
    omega = settings.inertia(state.iteration)
    x, v, pbest = state.positions, state.velocities, state.pbest_positions
    tau = state.gbest_index
    subswarm = state.subswarm
    count = int(subswarm.max()) + 1
    # One draw for r1, r2 and r3: the numbers of one draw each, in the same order, at one call's cost.
    size = x.size
    draws = rng.random(2 * size + (size // len(x) if settings.gcpso else 0))
    r1, r2 = draws[:size].reshape(x.shape), draws[size : 2 * size].reshape(x.shape)
    # (3) as omega v + (c1 r1)(pbest - x) + (c2 r2)(social - x), summed left to right, in place
    # in fresh arrays: the same arithmetic with fewer allocations (and page faults, for large swarms).
    gap = pbest - x
    velocities = omega * v
    if settings.gcpso:
        # (5) gbest - x[tau] + omega v[tau] + rho (1 - 2 r3), taking the first two from (3)'s terms.
        r3 = draws[2 * size :].reshape(x.shape[1:])
        perturbed = gap[tau] + velocities[tau] + state.rho * (1.0 - 2.0 * r3)
    r1 *= settings.c1
    r1 *= gap
    velocities += r1
    # Each particle follows the best of its own sub-swarm; with one sub-swarm that is gbest (2).
    if count > 1:
        followed = _leaders(state.pbest_costs, count)[subswarm]
        social = pbest.take(followed, axis=0, out=gap, mode="clip")  # "clip": no buffer; all are valid
    else:
        social = pbest[tau]
    np.subtract(social, x, out=gap)
    r2 *= settings.c2
    r2 *= gap
    velocities += r2
    if settings.gcpso:
        velocities[tau] = perturbed
    low, high, lower, upper = _limits(settings.velocity_clamp, np.asarray(bounds, dtype=float).tobytes(), x.shape)
    # np.minimum/np.maximum rather than np.clip: the same values, a fifth of the call overhead.
    np.maximum(velocities, low, out=velocities)
    np.minimum(velocities, high, out=velocities)
    moved = np.add(x, velocities, out=r1)  # (4), in r1's buffer
    # The world is a hard wall: a waypoint stops at the border and loses that velocity component.
    # The positions take the gaps' buffer.
    positions = np.maximum(moved, lower, out=gap)
    np.minimum(positions, upper, out=positions)
    np.putmask(velocities, positions != moved, 0.0)

    terms = cost(positions)
    costs = terms.total
    improved = costs < state.pbest_costs  # (1)
    pbest_positions = np.where(improved[:, None, None], positions, state.pbest_positions)
    pbest_costs = np.where(improved, costs, state.pbest_costs)
    pbest_lengths = np.where(improved, terms.length, state.pbest_lengths)
    new_tau = int(pbest_costs.argmin())  # (2)
    if pbest_costs[tau] <= pbest_costs[new_tau]:
        new_tau = tau  # a tie (e.g. pbests shared at the merge) keeps the current leader
    old_best, new_best = state.gbest_cost, float(pbest_costs[new_tau])

    events: list[str] = []
    success = new_best < old_best
    if new_tau != tau:
        # GCPSO restarts its counters whenever another particle takes the lead.
        successes, failures = 0, 0
        events.append(f"gbest improved: particle {new_tau} leads, cost {old_best:.6g} -> {new_best:.6g}")
    elif success:
        successes, failures = state.successes + 1, 0
        events.append(f"gbest improved: particle {tau}, cost {old_best:.6g} -> {new_best:.6g}")
    else:
        successes, failures = 0, state.failures + 1
    rho = state.rho
    if settings.gcpso:
        if successes > settings.success_threshold:
            rho *= 2.0
            events.append(f"perturbation succeeded {successes} times: rho doubled to {rho:.3g}")
        elif failures > settings.failure_threshold:
            rho *= 0.5
            events.append(f"perturbation failed {failures} times: rho halved to {rho:.3g}")
    stall = 0 if old_best - new_best > settings.epsilon else state.stall + 1
    if count > 1 and state.iteration + 1 >= settings.merge_iteration:
        bests = ", ".join(f"{pbest_costs[i]:.6g}" for i in _leaders(pbest_costs, count))
        events.append(f"merge: {count} sub-swarms join one gbest swarm (their bests {bests})")
        if settings.merge_share:
            # The other sub-swarms take the global best as their personal best: pbest costs only fall.
            losers = subswarm != subswarm[new_tau]
            pbest_positions = np.where(losers[:, None, None], pbest_positions[new_tau], pbest_positions)
            pbest_costs = np.where(losers, pbest_costs[new_tau], pbest_costs)
            pbest_lengths = np.where(losers, pbest_lengths[new_tau], pbest_lengths)
            events.append(f"merge: {int(losers.sum())} particles take the global best as their personal best")
        subswarm = np.zeros_like(subswarm)
        stall = 0
    if stall == settings.patience:
        events.append(f"stagnation: no improvement above {settings.epsilon:g} for {stall} iterations")
    return _make_state(
        iteration=state.iteration + 1, positions=positions, velocities=velocities, costs=costs,
        terms=terms, pbest_positions=pbest_positions, pbest_costs=pbest_costs,
        pbest_lengths=pbest_lengths, gbest_index=new_tau,
        inertia=omega, rho=rho, successes=successes, failures=failures, stall=stall,
        events=tuple(events), subswarm=subswarm,
    )


def mark_stopped(state: SwarmState, reason: str) -> SwarmState:
    """The run's last state: ``state`` with the event ``stop: <reason>`` (see ``is_last``)."""
    return replace(state, events=state.events + (f"{_STOP_EVENT}{reason}",))


def stop_reason(state: SwarmState, settings: PSOSettings) -> str | None:
    """Why the run should stop after this state, or None to go on."""
    if state.iteration >= settings.iterations:
        return "iteration limit"
    if state.stall >= settings.patience and not state.subswarm.any():
        return "converged"
    return None
