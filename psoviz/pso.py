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
refines the winning path, and GCPSO's radius rho starts again from its initial value.
The global best is always the best of all particles. During the island phase, every
``restart_every`` iterations an island whose best path still collides starts again from
fresh random paths (event ``"restart: ..."``), so five particles that fell into a dead end
do not stay there while the other islands settle. Every ``refine_every`` iterations each
island's leader (after the merge, the global best) tries its best one-waypoint change onto a
nearby obstacle corner or between its neighbours (:mod:`psoviz.refinement`, event
``"refine: ..."``), so a point where two obstacles touch, the only way through of some worlds,
is reached by design rather than by chance.

Usage::

    state = initialize(settings, cost, bounds, start, goal, rng)
    limits = SwarmLimits.of(settings, bounds, state.positions.shape)  # once per run
    while (reason := stop_reason(state, settings)) is None:
        state = step(state, settings, cost, bounds, rng, limits)
    state = mark_stopped(state, reason)  # its stop_reason set, the event "stop: <reason>" added

The core knows nothing of files or viewers; each state is an immutable
snapshot an observer can keep.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field, replace
from functools import cached_property
from types import MappingProxyType, ModuleType
from typing import Mapping, NamedTuple

import numpy as np

from .cost.base import CostTerms, SwarmCost
from .events import Event, EventKind
from .geometry import segment_lengths
from .refinement import obstacle_corners, refine
from .scenario import PSOSettings

__all__ = ["SwarmLimits", "SwarmState", "initial_event", "initialize", "leader_record", "mark_stopped",
           "personal_bests", "stall_after", "step", "stop_reason"]

# Initialization, not tuned per scenario (see _random_paths):
ONE_VIA_SHARE = 0.5  # share of particles detouring through one via point; the others through two
WAYPOINT_JITTER = 0.5  # spacing jitter of waypoints along a detour, in units of the even spacing
INITIAL_SPEED = 0.1  # initial velocities are uniform within this fraction of v_max
LOCAL_VIA_SHARE = 0.5  # share of particles whose via points are drawn near the start-goal line (see _via_points)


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
    """The swarm after one iteration (iteration 0 is the initial swarm). Its arrays are read-only."""

    iteration: int
    positions: np.ndarray  # (n, K, 2) x
    velocities: np.ndarray  # (n, K, 2) v
    costs: np.ndarray  # (n,) total cost of the current positions
    terms: CostTerms  # the named terms behind ``costs``
    pbest_positions: np.ndarray  # (n, K, 2) pbest
    pbest_costs: np.ndarray  # (n,)
    pbest_lengths: np.ndarray  # (n,) path length of each personal best
    gbest_index: int  # tau: the particle whose personal best is the global best
    inertia: float  # omega used to reach this state
    rho: float  # GCPSO search radius for the next step
    successes: int  # consecutive iterations in which the global best improved
    failures: int  # consecutive iterations in which it did not
    stall: int  # iterations since the global best last improved by more than epsilon
    events: tuple[Event, ...] = ()  # what happened in this iteration
    subswarm: np.ndarray | None = None  # (n,) the island of each particle, all 0 once merged
    stop_reason: str | None = None  # set on the run's last state: "iteration limit" or "converged"
    pbest_collision_free: np.ndarray | None = None  # (n,) bool: the cost's verdict on each personal best
    refinements: int = 0  # leader paths the local refinement improved so far (psoviz.refinement)
    # Any other per-iteration numbers by name (a user loop's own metrics, see psoviz.Recording):
    # recorded as time series beside the metrics. Read-only; psoviz's planner leaves it empty.
    extras: Mapping[str, float] = field(default_factory=lambda: _NO_EXTRAS)

    def __post_init__(self) -> None:
        # Through __dict__, as object.__setattr__ would, at a third of its cost per array (the
        # freezing measured 5 us of a 100-particle step that way, ~2 us this way).
        fields = self.__dict__
        for name in _ARRAYS:
            value = fields[name]
            if value is not None and (not isinstance(value, np.ndarray) or value.flags.writeable):
                fields[name] = _frozen(value)
        if fields["extras"] is not _NO_EXTRAS:
            fields["extras"] = MappingProxyType({str(k): float(v) for k, v in fields["extras"].items()})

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
        """Whether the global best is collision-free, as its cost judged it."""
        return bool(self.pbest_collision_free[self.gbest_index])

    @property
    def is_last(self) -> bool:
        """Whether the run stops after this state (see :func:`mark_stopped`)."""
        return self.stop_reason is not None

    @cached_property
    def metrics(self) -> dict[str, float]:
        """Convergence diagnostics of this iteration, computed once however many sinks ask.

        Then the :attr:`extras`, by their own names. ``mean_speed`` is NaN when the velocities are
        unknown (NaN: a user loop that logs none), ``subswarms`` is left out without sub-swarms.
        Written with bare ufunc reductions: the same arithmetic, summed in the same order, as
        ``mean`` and ``np.linalg.norm(axis=...)``, so the same bits, at under half their call
        overhead (17 vs 36 us at 100 x 8, timeit, best of 5); every recorder pays this once per iteration.
        """
        n = self.particles
        add, sqrt = np.add.reduce, np.sqrt
        flat = self.positions.reshape(n, -1)
        deviation = flat - add(flat, axis=0) / n  # from the centroid, in the 2K-dim search space
        squares = self.velocities * self.velocities
        # (n, K) per-waypoint speed; a sum of two is a + b whichever way it is reduced
        speeds = sqrt(squares[..., 0] + squares[..., 1])
        return {
            "gbest_cost": self.gbest_cost,
            "gbest_length": self.gbest_length,
            "mean_cost": float(add(self.costs) / n),
            "median_cost": float(np.median(self.costs)),
            # Mean distance to the swarm's centroid in the 2K-dimensional search space.
            "diversity": float(add(sqrt(add(deviation * deviation, axis=1))) / n),
            "mean_speed": float(add(speeds, axis=None) / speeds.size),
            "feasible_fraction": float(np.count_nonzero(self.terms.collision_free) / n),
            "rho": float(self.rho),
            "inertia": float(self.inertia),
            **({"subswarms": float(self.subswarm.max() + 1)} if self.subswarm is not None else {}),
            **self.extras,
        }


_NO_EXTRAS: Mapping[str, float] = MappingProxyType({})


_ARRAYS = (
    "positions", "velocities", "costs", "pbest_positions", "pbest_costs", "pbest_lengths", "subswarm",
    "pbest_collision_free",
)


def _extent(bounds: np.ndarray) -> np.ndarray:
    return bounds[2:] - bounds[:2]


@dataclass(frozen=True, eq=False)
class SwarmLimits:
    """A run's constant clamps, each broadcast to the swarm's shape ``(n, K, 2)``: built once per run.

    Full-size operands rather than ``(2,)`` ones: numpy runs a ``(2,)`` operand broadcast over
    ``(n, K, 2)`` in an inner loop of two elements. Measured (np.maximum in place, numpy 2,
    best of 5 x 2,000): 6.1 us with a (2,) operand vs 0.8 us full-size at 100 particles, 433 vs
    62 us at 10,000; a step clamps four times.
    """

    velocity_low: np.ndarray  # -v_max
    velocity_high: np.ndarray  # v_max = velocity_clamp * the world's extent
    lower: np.ndarray  # the box's lower corner
    upper: np.ndarray  # its upper corner

    @cached_property
    def per_axis(self) -> np.ndarray:
        """The four limits ``(4, 2)``, one value per axis: what the compiled move takes."""
        return _frozen(np.stack([limit.reshape(-1, 2)[0] for limit in
                                 (self.velocity_low, self.velocity_high, self.lower, self.upper)]))

    @classmethod
    def of(cls, settings: PSOSettings, bounds: np.ndarray, shape: tuple[int, ...]) -> "SwarmLimits":
        box = np.asarray(bounds, dtype=float)
        v_max = settings.velocity_clamp * _extent(box)
        limits = (-v_max, v_max, box[:2], box[2:])
        return cls(*(_frozen(np.broadcast_to(limit, shape).copy()) for limit in limits))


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


def _via_points(
    n: int, start: np.ndarray, goal: np.ndarray, bounds: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """Two via points per particle ``(n, 2, 2)``: uniform in the world, or near the start-goal line.

    A share of the particles draw theirs in a square around the midpoint of start and goal whose
    half-side is log-uniform between a quarter of their distance and the world's diagonal, cut to
    the world: detours of every size, so that a start and goal close together in a big world
    (short detours) get as many candidates as a detour across the world.
    """
    lower, upper = bounds[:2], bounds[2:]
    vias = rng.uniform(lower, upper, size=(n, 2, 2))
    local = rng.random(n) < LOCAL_VIA_SHARE
    middle = (start + goal) / 2.0
    widest = float(np.hypot(*_extent(bounds)))
    narrowest = min(max(0.25 * float(np.hypot(*(goal - start))), 1e-3 * widest), widest)
    half = np.exp(rng.uniform(np.log(narrowest), np.log(widest), size=(n, 1, 1)))
    low, high = np.maximum(middle - half, lower), np.minimum(middle + half, upper)
    nearby = low + rng.random((n, 2, 2)) * (high - low)
    return np.where(local[:, None, None], nearby, vias)


def _random_paths(
    settings: PSOSettings, start: np.ndarray, goal: np.ndarray, bounds: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """Waypoints spread along start -> via points -> goal, via points from :func:`_via_points`.

    No planner is involved: each particle is a random detour, one or two via
    points, so the swarm starts spread over every way around the obstacles.
    """
    n, k = settings.particles, settings.waypoints
    vias = _via_points(n, start, goal, bounds, rng)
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


def _initial_velocities(
    shape: tuple[int, ...], settings: PSOSettings, bounds: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """Uniform within ``INITIAL_SPEED`` of v_max, per coordinate."""
    v_max = settings.velocity_clamp * _extent(bounds)
    return rng.uniform(-1.0, 1.0, size=shape) * v_max * INITIAL_SPEED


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
    velocities = _initial_velocities(positions.shape, settings, bounds, rng)
    terms = cost(positions)
    costs = terms.total
    gbest = int(np.argmin(costs))
    return SwarmState(
        iteration=0, positions=positions, velocities=velocities, costs=costs, terms=terms,
        pbest_positions=positions.copy(), pbest_costs=costs.copy(), pbest_lengths=terms.length.copy(),
        pbest_collision_free=terms.collision_free.copy(),
        gbest_index=gbest,
        inertia=settings.inertia(0), rho=settings.rho * float(_extent(bounds).max()),
        successes=0, failures=0, stall=0,
        events=(initial_event(gbest, costs[gbest]),),
        subswarm=np.arange(settings.particles) % _subswarms(settings),
    )


def step(
    state: SwarmState,
    settings: PSOSettings,
    cost: SwarmCost,
    bounds: np.ndarray,
    rng: np.random.Generator,
    limits: SwarmLimits | None = None,
) -> SwarmState:
    """One PSO iteration: move (eqs. 3-5), evaluate, the bests (1)-(2) and GCPSO's rho, the merge.

    ``limits``: the run's :class:`SwarmLimits` (``plan`` builds them once); built here if not given.
    """
    if limits is None:
        limits = SwarmLimits.of(settings, bounds, state.positions.shape)
    omega = settings.inertia(state.iteration)
    subswarms = int(state.subswarm.max()) + 1
    restarted = _stuck_islands(state, settings, subswarms)
    world = getattr(cost, "compiled_world", None)
    if world is not None and restarted is None:  # the compiled path cost: the whole iteration in one kernel call
        positions, velocities, terms, costs, bests = _compiled_iteration(
            state, settings, omega, limits, rng, subswarms, world)
    else:  # numpy's (the same bits), and a restart's: fresh paths drawn between the move and the cost
        positions, velocities = move(state, settings, omega, limits, rng, subswarms)
        if restarted is not None:
            positions, velocities = _restart(restarted, positions, velocities, settings, cost, bounds, rng)
            # Forgotten personal bests: eq. (1) takes the fresh position whatever its cost.
            state = replace(state, pbest_costs=np.where(restarted, np.inf, state.pbest_costs))
        terms = cost(positions)
        costs = terms.total
        bests = personal_bests(state, positions, terms, costs)
    bests, refine_events, refined = _refinement(state, bests, settings, cost, subswarms)
    successes, failures, events = leader_record(state, bests)
    events += refine_events
    if restarted is not None:
        islands = len(np.unique(state.subswarm[restarted]))
        events.append(Event(EventKind.RESTART,
                            f"restart: {islands} sub-swarms without a collision-free path start again from fresh paths"))
    rho, rho_events = gcpso_radius(state.rho, successes, failures, settings)
    stall = stall_after(state, float(bests.costs[bests.leader]), settings.epsilon)
    subswarm = state.subswarm
    events += rho_events
    if subswarms > 1 and state.iteration + 1 >= settings.merge_iteration:
        bests, merge_events = merge_subswarms(bests, subswarm, subswarms, settings.merge_share)
        events += merge_events
        subswarm, stall = np.zeros_like(subswarm), 0
        # The islands' perturbations have usually shrunk rho to nothing (failures halve it,
        # GCPSO's eq. 5 on one particle of 100); the merged swarm refines with the initial radius.
        rho = settings.rho * float(_extent(bounds).max())
    if stall == settings.patience:
        events.append(Event(
            EventKind.STAGNATION, f"stagnation: no improvement above {settings.epsilon:g} for {stall} iterations"))
    return SwarmState(
        iteration=state.iteration + 1, positions=positions, velocities=velocities, costs=costs,
        terms=terms, pbest_positions=bests.positions, pbest_costs=bests.costs, pbest_lengths=bests.lengths,
        pbest_collision_free=bests.collision_free,
        gbest_index=bests.leader, inertia=omega, rho=rho, successes=successes, failures=failures,
        stall=stall, events=tuple(events), subswarm=subswarm, refinements=state.refinements + refined,
    )


def _refinement(
    state: SwarmState, bests: Bests, settings: PSOSettings, cost: SwarmCost, subswarms: int,
) -> tuple[Bests, list[Event], int]:
    """``bests`` with each island leader's personal best locally refined (:mod:`psoviz.refinement`).

    Also the refinement's event and how many leaders it improved.
    Every ``refine_every`` iterations. Only lowers personal-best costs, so eq. (1) still holds;
    eq. (2) picks the global best again (a tie keeps the leader). After the merge too: a path
    through a point where obstacles touch is pulled tight only this way (any perturbation of its
    waypoint there collides); measured, islands only left such worlds 2-6 % above the optimum.
    The price: no_obstacle ends 1e-6 to 1e-4 % above it rather than 1e-10 % (benchmarks/quality.py).
    """
    every = settings.refine_every
    if not every or (state.iteration + 1) % every or settings.mode != "continuous":
        return bests, [], 0
    leaders = _leaders(bests.costs, subswarms)
    refined = refine(bests.positions[leaders], bests.costs[leaders], cost, obstacle_corners(cost))
    if not refined.improved.any():
        return bests, [], 0
    chosen = leaders[refined.improved]
    positions, costs = bests.positions.copy(), bests.costs.copy()
    lengths, free = bests.lengths.copy(), bests.collision_free.copy()
    positions[chosen] = refined.positions[refined.improved]
    costs[chosen] = refined.costs[refined.improved]
    lengths[chosen] = refined.lengths[refined.improved]
    free[chosen] = refined.collision_free[refined.improved]
    leader = int(costs.argmin())
    if costs[bests.leader] <= costs[leader]:
        leader = bests.leader
    text = (f"refine: {len(chosen)} leaders' paths improved by moving one waypoint, "
            f"best cost {float(bests.costs[bests.leader]):.6g} -> {float(costs[leader]):.6g}")
    return Bests(positions, costs, lengths, free, leader), [Event(EventKind.REFINE, text)], len(chosen)


def _stuck_islands(state: SwarmState, settings: PSOSettings, subswarms: int) -> np.ndarray | None:
    """The particles of islands restarted this step ``(n,)``, or None.

    Every ``restart_every`` iterations of the island phase, an island whose best is still not
    collision-free starts again from fresh random paths, forgetting its personal bests: the
    island holding the global best never does. A restart on the merge's own iteration (120 of the
    default 300) is kept: those particles take the global best as their personal best at once
    and fly to it from their fresh detours, a last look around before the refinement.
    """
    every = settings.restart_every
    if not every or subswarms == 1 or (state.iteration + 1) % every:
        return None
    leaders = _leaders(state.pbest_costs, subswarms)
    stuck = ~state.pbest_collision_free[leaders]
    stuck[state.subswarm[state.gbest_index]] = False
    if not stuck.any():
        return None
    return stuck[state.subswarm]


def _restart(
    restarted: np.ndarray, positions: np.ndarray, velocities: np.ndarray, settings: PSOSettings,
    cost: SwarmCost, bounds: np.ndarray, rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """``positions`` and ``velocities`` with the ``restarted`` particles drawn afresh, as :func:`initialize` draws them."""
    ends = cost.paths(positions[:1])[0, [0, -1]]  # start and goal, as the cost joins them
    fresh = _random_paths(settings, ends[0], ends[1], bounds, rng)
    speeds = _initial_velocities(positions.shape, settings, bounds, rng)
    chosen = restarted[:, None, None]
    return np.where(chosen, fresh, positions), np.where(chosen, speeds, velocities)


def move(
    state: SwarmState, settings: PSOSettings, omega: float, limits: SwarmLimits, rng: np.random.Generator,
    subswarms: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """The swarm's next positions and velocities: eqs. (3)-(5), clamped to v_max and the world.

    ``subswarms``: how many islands the swarm is split into now (``state.subswarm.max() + 1``).

    The world is a hard wall: a waypoint stops at the border and loses that velocity component.
    """
    x, v, pbest, tau = state.positions, state.velocities, state.pbest_positions, state.gbest_index
    r1, r2, r3 = _uniforms(x.shape, settings.gcpso, rng)
    if _COST_KERNELS in sys.modules:
        return _compiled_move(state, settings, omega, limits, (r1, r2, r3), subswarms)
    velocities = velocity(v, x, pbest, _social(state, subswarms), r1, r2, omega, settings.c1, settings.c2)
    if settings.gcpso:
        velocities[tau] = perturbed_velocity(v[tau], x[tau], pbest[tau], r3, omega, state.rho)
    # np.maximum/np.minimum rather than np.clip: the same values, measured 1.1 vs 3.4 us at
    # 100 particles (full-size limits, best of 5 x 5,000).
    np.maximum(velocities, limits.velocity_low, out=velocities)
    np.minimum(velocities, limits.velocity_high, out=velocities)
    moved = x + velocities  # (4)
    positions = np.maximum(moved, limits.lower)
    np.minimum(positions, limits.upper, out=positions)
    np.putmask(velocities, positions != moved, 0.0)
    return positions, velocities


# The compiled move runs when the compiled path cost does (PathCost loads it for large problems):
# then numba is loaded and the kernel's cache costs little more. The same bits as numpy's move.
_COST_KERNELS = "psoviz.cost._continuous_numba"


def _compiled_move(
    state: SwarmState, settings: PSOSettings, omega: float, limits: SwarmLimits, draws: tuple, subswarms: int,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`move` by :mod:`psoviz._pso_numba`, on the same random numbers ``draws`` (r1, r2, r3)."""
    kernels = _pso_numba or _load_pso_kernels()
    x = state.positions
    r1, r2, r3 = draws
    social = _social(state, subswarms)
    social = social[None] if social.ndim == 2 else social
    tau = state.gbest_index if settings.gcpso else -1
    positions, velocities = np.empty_like(x), np.empty_like(x)
    kernels.move(x, state.velocities, state.pbest_positions, social, r1, r2,
                 r3 if r3 is not None else np.zeros(x.shape[1:]), tau, float(state.rho), float(omega),
                 float(settings.c1), float(settings.c2), *limits.per_axis, positions, velocities)
    return positions, velocities


def _compiled_iteration(
    state: SwarmState, settings: PSOSettings, omega: float, limits: SwarmLimits, rng: np.random.Generator,
    subswarms: int, world: tuple[np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray, CostTerms, np.ndarray, Bests]:
    """:func:`move`, the cost and :func:`personal_bests` in one call of :mod:`psoviz._pso_numba`.

    ``world``: the path cost's packed kernel arguments (``PathCost.compiled_world``). The same
    random numbers, drawn the same way, and the same bits as the three steps in numpy.
    """
    kernels = _pso_numba or _load_pso_kernels()
    x = state.positions
    n = len(x)
    social = _social(state, subswarms)
    # gbest's row copied (writeable, as take's rows are): one type of arguments, one kernel to load.
    social = social[None].copy() if social.ndim == 2 else social
    block, numbers, flags = np.empty((3, *x.shape)), np.empty((6, n)), np.empty((2, n), dtype=bool)
    leader = kernels.iteration(
        x, state.velocities, state.pbest_positions, state.pbest_costs, state.pbest_lengths,
        state.pbest_collision_free, social, _draws(x.shape, settings.gcpso, rng), limits.per_axis, *world,
        state.gbest_index if settings.gcpso else -1, state.gbest_index, float(state.rho), float(omega),
        float(settings.c1), float(settings.c2), block, numbers, flags)
    # Frozen whole: the views taken from them now are read-only for good (SwarmState leaves them).
    for array in (block, numbers, flags):
        array.flags.writeable = False
    positions, velocities, bests = block
    length, collision, bounds, costs, best_costs, best_lengths = numbers
    free, best_free = flags
    terms = CostTerms(length=length, collision=collision, bounds=bounds, collision_free=free)
    return positions, velocities, terms, costs, Bests(bests, best_costs, best_lengths, best_free, leader)


_pso_numba = None  # psoviz._pso_numba once loaded: numba is imported on first use, not with this module


def _load_pso_kernels() -> ModuleType:
    """Import :mod:`psoviz._pso_numba` once (and numba with it); later calls find it in ``_pso_numba``."""
    global _pso_numba
    from . import _pso_numba as kernels

    _pso_numba = kernels
    return kernels


def _draws(shape: tuple[int, ...], gcpso: bool, rng: np.random.Generator) -> np.ndarray:
    """r1 and r2 of eq. (3), each ``shape`` ``(n, K, 2)``, then r3 ``(K, 2)`` of eq. (5) with GCPSO: one draw."""
    size = math.prod(shape)
    return rng.random(2 * size + (size // shape[0] if gcpso else 0))


def _uniforms(shape: tuple[int, ...], gcpso: bool, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """r1, r2 ``(n, K, 2)`` of eq. (3) and r3 ``(K, 2)`` of eq. (5) (None without GCPSO), in one draw.

    The numbers of one draw each, in the same order, at one call's cost.
    """
    size = math.prod(shape)
    draws = _draws(shape, gcpso, rng)
    r3 = draws[2 * size :].reshape(shape[1:]) if gcpso else None
    return draws[:size].reshape(shape), draws[size : 2 * size].reshape(shape), r3


def velocity(
    v: np.ndarray, x: np.ndarray, pbest: np.ndarray, social: np.ndarray, r1: np.ndarray, r2: np.ndarray,
    omega: float, c1: float, c2: float,
) -> np.ndarray:
    """Eq. (3): ``omega v + c1 r1 (pbest - x) + c2 r2 (social - x)``, a fresh ``(n, K, 2)`` array.

    ``social``: the best personal best of each particle's own sub-swarm (see :func:`_social`);
    with one sub-swarm that is gbest, eq. (2).
    """
    return omega * v + (c1 * r1) * (pbest - x) + (c2 * r2) * (social - x)


def _social(state: SwarmState, count: int) -> np.ndarray:
    """The personal best each particle follows: ``(n, K, 2)``, or gbest's ``(K, 2)`` for one swarm."""
    if count == 1:
        return state.pbest_positions[state.gbest_index]
    # take rather than fancy indexing: the same rows, measured 0.5 vs 1.9 us at 100 particles.
    return state.pbest_positions.take(_leaders(state.pbest_costs, count)[state.subswarm], axis=0)


def perturbed_velocity(
    v_tau: np.ndarray, x_tau: np.ndarray, gbest: np.ndarray, r3: np.ndarray, omega: float, rho: float
) -> np.ndarray:
    """Eq. (5), GCPSO: the gbest particle tau's velocity ``-x_tau + gbest + omega v_tau + rho (1 - 2 r3)``, ``(K, 2)``.

    So that tau moves to ``gbest + omega v_tau + rho (1 - 2 r3)``: a random search of radius rho around gbest.
    """
    return (gbest - x_tau) + omega * v_tau + rho * (1.0 - 2.0 * r3)


class Bests(NamedTuple):
    """Personal bests after an iteration and the particle holding the global best."""

    positions: np.ndarray  # (n, K, 2)
    costs: np.ndarray  # (n,)
    lengths: np.ndarray  # (n,)
    collision_free: np.ndarray  # (n,) bool
    leader: int  # tau


def personal_bests(state: SwarmState, positions: np.ndarray, terms: CostTerms, costs: np.ndarray) -> Bests:
    """Eqs. (1)-(2): each particle keeps the better of its pbest and its new position; gbest the best pbest.

    ``terms``: the cost terms of ``positions``; ``costs``: their total (computed once by the caller).
    """
    improved = costs < state.pbest_costs  # (1)
    pbest_costs = np.where(improved, costs, state.pbest_costs)
    tau = state.gbest_index
    leader = int(pbest_costs.argmin())  # (2)
    if pbest_costs[tau] <= pbest_costs[leader]:
        leader = tau  # a tie (e.g. pbests shared at the merge) keeps the current leader
    return Bests(
        positions=np.where(improved[:, None, None], positions, state.pbest_positions),
        costs=pbest_costs,
        lengths=np.where(improved, terms.length, state.pbest_lengths),
        collision_free=np.where(improved, terms.collision_free, state.pbest_collision_free),
        leader=leader,
    )


def initial_event(gbest: int, cost: float) -> Event:
    """The event of iteration 0: who leads the initial swarm, at what cost."""
    return Event(EventKind.INITIAL, f"initial gbest: particle {gbest}, cost {cost:.6g}")


def stall_after(state: SwarmState, new_best: float, epsilon: float) -> int:
    """The stall counter after ``state`` when the global best becomes ``new_best``: 0 on a gain above ``epsilon``."""
    return 0 if state.gbest_cost - new_best > epsilon else state.stall + 1


def leader_record(state: SwarmState, bests: Bests) -> tuple[int, int, list[Event]]:
    """GCPSO's consecutive successes and failures of the global best, and the improvement event."""
    tau, leader = state.gbest_index, bests.leader
    old_best, new_best = state.gbest_cost, float(bests.costs[leader])
    if leader != tau:
        # GCPSO restarts its counters whenever another particle takes the lead.
        text = f"gbest improved: particle {leader} leads, cost {old_best:.6g} -> {new_best:.6g}"
        return 0, 0, [Event(EventKind.IMPROVED, text)]
    if new_best < old_best:
        text = f"gbest improved: particle {tau}, cost {old_best:.6g} -> {new_best:.6g}"
        return state.successes + 1, 0, [Event(EventKind.IMPROVED, text)]
    return 0, state.failures + 1, []


def gcpso_radius(rho: float, successes: int, failures: int, settings: PSOSettings) -> tuple[float, list[Event]]:
    """GCPSO's search radius for the next step: doubled after more than s_c successes, halved after f_c failures."""
    if not settings.gcpso:
        return rho, []
    if successes > settings.success_threshold:
        rho *= 2.0
        text = f"perturbation succeeded {successes} times: rho doubled to {rho:.3g}"
        return rho, [Event(EventKind.RHO_DOUBLED, text)]
    if failures > settings.failure_threshold:
        rho *= 0.5
        return rho, [Event(EventKind.RHO_HALVED, f"perturbation failed {failures} times: rho halved to {rho:.3g}")]
    return rho, []


def merge_subswarms(bests: Bests, subswarm: np.ndarray, count: int, share: bool) -> tuple[Bests, list[Event]]:
    """The ``count`` islands become one swarm; with ``share`` the others take gbest as their pbest.

    Sharing only lowers pbest costs (gbest is the best of all), so eq. (1) still holds.
    """
    leaders = ", ".join(f"{bests.costs[i]:.6g}" for i in _leaders(bests.costs, count))
    events = [Event(EventKind.MERGE, f"merge: {count} sub-swarms join one gbest swarm (their bests {leaders})")]
    if not share:
        return bests, events
    tau = bests.leader
    losers = subswarm != subswarm[tau]
    shared = Bests(
        positions=np.where(losers[:, None, None], bests.positions[tau], bests.positions),
        costs=np.where(losers, bests.costs[tau], bests.costs),
        lengths=np.where(losers, bests.lengths[tau], bests.lengths),
        collision_free=np.where(losers, bests.collision_free[tau], bests.collision_free),
        leader=tau,
    )
    text = f"merge: {int(losers.sum())} particles take the global best as their personal best"
    events.append(Event(EventKind.MERGE, text))
    return shared, events


def mark_stopped(state: SwarmState, reason: str) -> SwarmState:
    """The run's last state: ``state`` with its ``stop_reason`` and the event ``stop: <reason>``."""
    return replace(state, stop_reason=reason, events=state.events + (Event(EventKind.STOP, f"stop: {reason}"),))


def stop_reason(state: SwarmState, settings: PSOSettings) -> str | None:
    """Why the run should stop after this state, or None to go on."""
    if state.iteration >= settings.iterations:
        return "iteration limit"
    if state.stall >= settings.patience and not state.subswarm.any():
        return "converged"
    return None
