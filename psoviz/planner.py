"""``plan()``: run PSO on a scenario, feed every iteration to observers, judge the result.

Observers are the only way out of the loop: recorders, a progress bar or a
user's function all receive the same immutable :class:`~psoviz.pso.SwarmState`
snapshots. A run is a pure function of (scenario, seed, psoviz version).
"""

from __future__ import annotations

import platform
import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Iterable, Protocol, runtime_checkable

import numpy as np

from . import pso
from ._version import __version__
from .cost import SwarmCost, make_cost
from .errors import InputError, PsovizError, RecordingError
from .interrupts import HeldInterrupts, signals_deferred
from .optimizers import default_description, describe, resolve
from .optimizers.base import Optimizer, Problem, iteration_limit
from .geometry import CONTACT_TOLERANCE, path_clearance, path_collision_length, path_smoothness, polyline_length
from .reference import Optimum, optimum_for
from .scenario import Scenario
from .text import shown

__all__ = ["StopRun", "Observer", "RunInfo", "Result", "judge", "plan", "versions"]


def versions() -> dict[str, str]:
    """The versions that, with scenario and seed, determine a run."""
    return {"psoviz": __version__, "numpy": np.__version__, "python": platform.python_version()}


class StopRun(Exception):
    """Raised by an observer to end the run after the current iteration, cleanly.

    Every observer still receives that iteration; the result's ``stop_reason`` is
    ``"stopped: <message>"`` and recordings are closed complete, not interrupted.
    """

    @property
    def reason(self) -> str:
        message = " ".join(str(self).split())[:200]
        return f"stopped: {message}" if message else "stopped by an observer"


@dataclass(frozen=True)
class RunInfo:
    """What observers learn when a run opens."""

    scenario: Scenario  # resolved: CLI overrides and the seed applied
    seed: int
    optimum: Optimum
    cost: SwarmCost  # turns particle positions into the paths they stand for
    versions: dict[str, str]
    # {"name": ..., "settings": {...}}: which optimizer ran (psoviz.optimizers.describe)
    optimizer: dict[str, Any] = field(default_factory=default_description)
    # numpy's ``bit_generator.state`` of the run's generator now: called in ``write``, the state
    # after that snapshot, what a recorder keeps to resume the run from it (psoviz.resume).
    generator_state: Callable[[], dict[str, Any]] | None = None


@dataclass(frozen=True)
class Result:
    """The outcome of a run."""

    scenario: Scenario
    seed: int
    path: np.ndarray  # (P, 2) the global best's path, start to goal
    path_length: float
    cost: float  # the global best's total cost
    collision_free: bool  # verified exactly on ``path``
    collision_length: float  # length of ``path`` inside obstacles
    out_of_bounds_length: float
    smoothness: float  # OMPL's definition; 0 is a straight line
    clearance: float  # minimum distance to obstacles and border (OMPL's clearance)
    optimum: Optimum
    iterations: int  # iterations run (0 is the initial swarm)
    stop_reason: str  # "iteration limit", "converged", "interrupted" or "stopped: <why>" (StopRun)
    seconds: float  # wall time: reported, never recorded
    final_state: pso.SwarmState
    first_feasible_iteration: int | None  # when the global best first became collision-free
    optimizer: dict[str, Any] = field(default_factory=default_description)

    @property
    def interrupted(self) -> bool:
        return self.stop_reason == "interrupted"

    @property
    def optimal_length(self) -> float:
        return self.optimum.length

    @property
    def gap_percent(self) -> float:
        if not self.optimum.reachable or not self.collision_free:
            return float("nan")
        gap = (self.path_length / self.optimum.length - 1.0) * 100.0
        # Equal lengths summed in another order can differ in the last bits; that is no gap.
        return 0.0 if -1e-9 < gap < 0.0 else gap

    def to_dict(self, json_safe: bool = True) -> dict[str, Any]:
        """The run's summary as plain data: what the CLI, the recordings and sweeps report.

        ``json_safe``: NaN and inf become None and seconds are rounded, for JSON; else every
        number is the float computed (the recordings keep NaN gaps and exact seconds).
        """

        def number(x: float) -> float | None:
            return float(x) if np.isfinite(x) or not json_safe else None

        s = self.scenario
        return {
            "scenario": s.name,
            "seed": self.seed,
            "mode": s.pso.mode,
            "particles": s.pso.particles,
            "waypoints": s.pso.waypoints,
            "iterations": self.iterations,
            "stop_reason": self.stop_reason,
            "path_length": number(self.path_length),
            "optimal_length": number(self.optimum.length),
            "optimum_method": self.optimum.method,
            "gap_percent": number(self.gap_percent),
            "collision_free": self.collision_free,
            "cost": number(self.cost),
            "collision_length": number(self.collision_length),
            "out_of_bounds_length": number(self.out_of_bounds_length),
            "smoothness": number(self.smoothness),
            "clearance": number(self.clearance),
            "first_feasible_iteration": self.first_feasible_iteration,
            "optimizer": {"name": self.optimizer["name"], "settings": dict(self.optimizer["settings"])},
            "path": self.path.tolist(),
            "optimal_path": self.optimum.path.tolist(),
            "seconds": round(self.seconds, 4) if json_safe else self.seconds,
            "versions": versions(),
        }


@runtime_checkable
class Observer(Protocol):
    """A sink for a run's snapshots. ``close`` must be safe to call twice."""

    def open(self, run: RunInfo) -> None: ...

    def write(self, state: pso.SwarmState) -> None: ...

    def close(self, result: Result | None) -> None:
        """``result`` is None when the run failed; ``result.interrupted`` when it was stopped."""


class _Callback:
    """Adapts a plain function of a snapshot into an observer."""

    def __init__(self, function: Callable[[pso.SwarmState], Any]):
        self.function = function

    def open(self, run: RunInfo) -> None:
        pass

    def write(self, state: pso.SwarmState) -> None:
        self.function(state)

    def close(self, result: Result | None) -> None:
        pass


def _as_observer(item: Observer | Callable[[pso.SwarmState], Any]) -> Observer:
    if isinstance(item, Observer):
        return item
    if callable(item):
        return _Callback(item)
    raise TypeError(f"observer {item!r} is neither an Observer nor a callable")


def plan(
    scenario: Scenario,
    seed: int | None = None,
    observers: Iterable[Observer | Callable[[pso.SwarmState], Any]] = (),
    optimum: Optimum | None = None,
    optimizer: str | Optimizer | None = None,
    resume_from: Iterable[tuple[pso.SwarmState, dict[str, Any]]] | None = None,
) -> Result:
    """Plan a path with PSO; every iteration goes to each observer in order.

    ``seed`` overrides the scenario's ``pso.seed``. ``optimizer``: a name of
    :func:`psoviz.optimizers.names` (default ``"psoviz"``) or an object implementing
    :class:`psoviz.optimizers.Optimizer`; every one minimizes the same path cost.
    ``resume_from``: a recorded run's states 0..N, each with numpy's ``bit_generator.state`` after
    it (:func:`psoviz.resume`), go to the observers as they are; the optimizer continues from the
    last with that generator state. Ctrl-C (KeyboardInterrupt)
    ends the run early: observers are closed with the partial result, whose
    ``stop_reason`` is ``"interrupted"``. An observer that raises stops the run
    with :class:`~psoviz.errors.RecordingError`.
    """
    if seed is not None:
        scenario = scenario.with_pso(seed=seed)
    settings = scenario.pso
    cost = make_cost(scenario)
    optimum = optimum if optimum is not None else optimum_for(scenario)
    bounds = scenario.free_box()
    rng = np.random.default_rng(settings.seed)
    driver = resolve(optimizer)
    sinks = [_as_observer(o) for o in observers]
    info = RunInfo(scenario=scenario, seed=settings.seed, optimum=optimum, cost=cost, versions=versions(),
                   optimizer=describe(driver), generator_state=lambda: rng.bit_generator.state)

    began = time.perf_counter()
    opened: list[Observer] = []
    try:
        for sink in sinks:
            _call(sink, "open", info)
            opened.append(sink)
        problem = Problem(scenario=scenario, cost=cost, bounds=bounds, seed_positions=_expert_seeds(scenario, cost, optimum))
        if resume_from is None:
            start = [(_checked_state(driver.initialize(problem, rng), None, problem, driver), None)]
        else:
            start = resume_from
        state, reason, first_feasible = _iterate(start, driver, problem, rng, sinks)
    except BaseException:
        for sink in opened:
            _close_quietly(sink, None)
        raise
    result = judge(scenario, cost, optimum, state, reason, time.perf_counter() - began, first_feasible)
    result = replace(result, optimizer=info.optimizer)
    errors: list[str] = []
    # A Ctrl-C or SIGTERM while the files are finished waits until every one is (then raises).
    # A sink that keeps serving until Ctrl-C (a live server) closes after them, interruptible.
    serving = [sink for sink in opened if getattr(sink, "serves_until_interrupted", False)]
    with signals_deferred():
        _close_all([sink for sink in opened if sink not in serving], result, errors)
    _close_all(serving, result, errors)
    if errors:
        raise RecordingError(errors[0])
    return result


def _expert_seeds(scenario: Scenario, cost: SwarmCost, optimum: Optimum) -> np.ndarray | None:
    """The exact optimum as the one particle to start from, when the scenario asks (``init: expert``)."""
    if scenario.pso.init == "expert" and optimum.reachable:
        return cost.encode(optimum.path, scenario.pso.waypoints)[None]
    return None


def _iterate(
    start: Iterable[tuple[pso.SwarmState, dict[str, Any] | None]],
    driver: Optimizer,
    problem: Problem,
    rng: np.random.Generator,
    sinks: list[Observer],
) -> tuple[pso.SwarmState, str, int | None]:
    """Step from the last of the ``start`` states until a stop criterion or Ctrl-C, handing every state to the sinks.

    ``start``: the initial state, or a resumed run's states 0..N; each with the generator's state
    after it (None: as ``rng`` is). Only the last is checked for a stop: the others went on.
    Returns the last state, why the run stopped ("interrupted" for Ctrl-C) and the first
    iteration whose global best was collision-free.
    """
    stop_reason = getattr(driver, "stop_reason", None) or iteration_limit
    upcoming = iter(start)
    state, generator_state = next(upcoming)
    held = HeldInterrupts()  # Ctrl-C waits until every observer has the whole iteration
    first_feasible: int | None = None
    held.install()
    try:
        while True:
            if generator_state is not None:
                rng.bit_generator.state = generator_state
            if first_feasible is None and state.gbest_collision_free:
                first_feasible = state.iteration
            following = next(upcoming, None)
            reason = stop_reason(problem, state) if following is None else None
            if reason is not None:
                state = pso.mark_stopped(state, reason)
            held.holding = True
            try:
                stop = _write_all(sinks, state)
            finally:
                held.release()  # a held Ctrl-C raises KeyboardInterrupt here, between iterations
            if reason is not None:
                return state, reason, first_feasible
            if stop is not None:  # every sink has this iteration: it is the last
                return pso.mark_stopped(state, stop.reason), stop.reason, first_feasible
            state, generator_state = following or (
                _checked_state(driver.step(problem, state, rng), state, problem, driver), None)
    except KeyboardInterrupt:
        return state, "interrupted", first_feasible
    finally:
        held.uninstall()


def _checked_state(state: Any, previous: pso.SwarmState | None, problem: Problem, driver: Optimizer) -> pso.SwarmState:
    """``state`` if it is the swarm one iteration after ``previous``; else an InputError naming the optimizer."""
    expected = 0 if previous is None else previous.iteration + 1
    call = f"optimizer {driver.name!r} {'initialize' if previous is None else 'step'}()"
    if not isinstance(state, pso.SwarmState):
        raise InputError(f"{call}: expected a psoviz.SwarmState, got {shown(state)}")
    if state.iteration != expected:
        raise InputError(f"{call}: expected iteration {expected}, got {state.iteration}")
    if state.positions.shape != problem.shape or state.velocities.shape != problem.shape:
        raise InputError(f"{call}: expected positions and velocities of shape {problem.shape}, "
                         f"got {state.positions.shape} and {state.velocities.shape}")
    return state


def _write_all(sinks: list[Observer], state: pso.SwarmState) -> StopRun | None:
    """Hand ``state`` to every sink; an observer's :class:`StopRun`, if one asked to stop."""
    stop: StopRun | None = None
    for sink in sinks:
        try:
            _call(sink, "write", state)
        except StopRun as request:
            stop = stop or request
    return stop


def _describe(sink: Observer, stage: str, exc: BaseException) -> str:
    if isinstance(exc, PsovizError):
        return str(exc)
    return f"{type(sink).__name__}.{stage} failed: {exc}"


def _call(sink: Observer, stage: str, argument: Any) -> None:
    try:
        getattr(sink, stage)(argument)
    except (KeyboardInterrupt, PsovizError, StopRun):
        raise
    except Exception as exc:  # a recorder's fault stops the run with its own words
        raise RecordingError(_describe(sink, stage, exc)) from exc


def _close_all(sinks: list[Observer], result: Result, errors: list[str]) -> None:
    for sink in sinks:
        try:
            sink.close(result)
        except Exception as exc:  # noqa: BLE001 - every sink gets closed, the first error is reported
            errors.append(_describe(sink, "close", exc))


def _close_quietly(sink: Observer, result: Result | None) -> None:
    try:
        sink.close(result)
    except Exception:  # noqa: BLE001 - already failing; the first error is the one to report
        pass


def judge(
    scenario: Scenario,
    cost: SwarmCost,
    optimum: Optimum,
    state: pso.SwarmState,
    reason: str,
    seconds: float,
    first_feasible: int | None,
) -> Result:
    """The run's outcome from its last ``state``: the global best's path, verified exactly.

    ``reason``: why the run stopped; ``seconds``: its wall time (reported, never recorded);
    ``first_feasible``: the first iteration whose global best was collision-free, if any.
    """
    path = cost.route(state.gbest_position)
    rects = scenario.obstacle_bounds(inflated=True)
    inside, outside = path_collision_length(path, rects, scenario.free_box())

    world = np.array([0.0, 0.0, scenario.width, scenario.height])
    return Result(
        scenario=scenario,
        seed=scenario.pso.seed,
        path=path,
        path_length=float(polyline_length(path)),
        cost=state.gbest_cost,
        # Exactly verified, and free by the cost's own rules too (cells mode forbids cutting
        # a blocked cell's corner, which the continuous check alone would allow).
        collision_free=inside <= CONTACT_TOLERANCE and outside <= CONTACT_TOLERANCE
        and state.gbest_collision_free,
        collision_length=inside,
        out_of_bounds_length=outside,
        smoothness=path_smoothness(path),
        clearance=path_clearance(path, scenario.obstacle_bounds(inflated=False), world),
        optimum=optimum,
        iterations=state.iteration,
        stop_reason=reason,
        seconds=seconds,
        final_state=state,
        first_feasible_iteration=first_feasible,
    )
