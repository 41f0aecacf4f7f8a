"""A recorded run played back to observers: the MCAP's states, as the planner handed them out.

Example::

    result = replay("run.mcap", [RerunRecorder(Path("again.rrd"))])

What a recorder receives is the state the file holds, exactly (:func:`.state.restore_state`
of ``/psoviz/swarm``, ``/psoviz/gbest`` and ``/psoviz/state``: sub-swarms, verdicts, events
and all). A file from before ``/psoviz/state`` is rebuilt from the other two: the verdicts are
the path cost's own on the recorded positions, the events come back from their text, and every
particle is in island 0. Only the iterations recorded with the whole swarm are played (all of
them by default; with ``--record-every N`` every N-th and the last). Used by ``psoviz diff
--view`` to put two recordings, a parent and its fork, into one comparison recording.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

import numpy as np

from ...cost import CostTerms, make_cost
from ...errors import PsovizError, RecordingError
from ...events import Event, EventKind
from ...planner import Observer, Result, RunInfo
from ...pso import SwarmState
from ...reference import Optimum
from ...scenario import Obstacle, PSOSettings, Scenario
from . import schema as S
from .reader import McapRecording
from .state import restore_state

__all__ = ["recorded_scenario", "replay", "run_info"]

_TOPICS = (S.TOPIC_SWARM, S.TOPIC_GBEST, S.TOPIC_STATE, S.TOPIC_EVENTS)
_FOUND_AS = {S.TOPIC_SWARM: "swarm", S.TOPIC_GBEST: "gbest", S.TOPIC_STATE: "state"}


def run_info(recording: McapRecording) -> RunInfo:
    """The :class:`~psoviz.planner.RunInfo` a recorded run opened with: its scenario, seed, optimum."""
    run = recording.run()
    scenario = recorded_scenario(run["scenario"], str(recording.path))
    length = float(run.get("optimum_length", float("inf")))
    path = np.asarray(run.get("optimum_path", np.empty((0, 2))), dtype=float).reshape(-1, 2)
    optimum = Optimum(length=length, path=path, method=str(run.get("optimum_method", "")))
    versions = {"psoviz": str(run.get("psoviz_version", "")), "numpy": str(run.get("numpy_version", "")),
                "python": str(run.get("python_version", ""))}
    return RunInfo(scenario=scenario, seed=int(run.get("seed", scenario.pso.seed)), optimum=optimum,
                   cost=make_cost(scenario), versions=versions)


def recorded_scenario(data: dict[str, Any], source: str) -> Scenario:
    """The Scenario a recording's ``Scenario.to_dict()`` JSON stands for, checked as a file's is."""
    try:
        scenario = Scenario(
            name=data["name"], width=float(data["width"]), height=float(data["height"]),
            start=tuple(map(float, data["start"])), goal=tuple(map(float, data["goal"])),
            obstacles=tuple(Obstacle(tuple(map(float, o["center"])), tuple(map(float, o["size"])))
                            for o in data["obstacles"]),
            clearance=float(data["clearance"]), pso=PSOSettings(**data["pso"]),
            description=data.get("description", ""), source=source,
        )
        scenario.check_geometry()
    except (KeyError, TypeError, ValueError, PsovizError) as exc:
        raise RecordingError(f"{source}: the recorded scenario cannot be read back "
                             f"({type(exc).__name__}: {str(exc)[:100]})") from None
    return scenario


class _Function:
    """A plain function of a state as an observer, as ``plan`` takes one."""

    def __init__(self, function: Callable[[SwarmState], Any]):
        self.function = function

    def open(self, run: RunInfo) -> None:
        pass

    def write(self, state: SwarmState) -> None:
        self.function(state)

    def close(self, result: Result | None) -> None:
        pass


def replay(path: str | Path, observers: Iterable[Observer | Callable[[SwarmState], Any]]) -> Result:
    """Play the recorded run at ``path`` to ``observers`` (open, write per recorded iteration, close).

    ``observers``: as :func:`psoviz.plan` takes them, recorders or plain functions of a state.

    Raises :class:`~psoviz.errors.RecordingError` for a file that is not a complete psoviz
    recording of a run (no swarm, no summary).
    """
    sinks = [o if isinstance(o, Observer) else _Function(o) for o in observers]
    with McapRecording(path) as recording:
        info = run_info(recording)
        opened: list[Observer] = []
        try:
            for sink in sinks:
                sink.open(info)
                opened.append(sink)
            summary = recording.final_summary()
            last = None
            for state in _states(recording, info):
                if last is not None:
                    for sink in sinks:
                        sink.write(last)
                last = state
            if last is None or summary is None:
                raise RecordingError(f"{recording.path}: no recorded swarm and summary to play back "
                                     "(an interrupted or damaged recording?)")
            last = _stopped(last, summary)
            for sink in sinks:
                sink.write(last)
            result = _result(info, last, summary)
        except BaseException:
            for sink in opened:
                sink.close(None)
            raise
    for sink in sinks:
        sink.close(result)
    return result


def _states(recording: McapRecording, info: RunInfo) -> Iterator[SwarmState]:
    """The state of every iteration recorded with its swarm, in order."""
    current: int | None = None
    found: dict[str, Any] = {}
    for record in recording.records(_TOPICS):
        if record.iteration != current:
            if "swarm" in found:
                yield _state(info, found)
            current, found = record.iteration, {"events": []}
        if record.topic == S.TOPIC_EVENTS:
            event = _event(str(record.data.get("message", "")))
            if event is not None:
                found["events"].append(event)
        else:
            found[_FOUND_AS[record.topic]] = record.data
    if "swarm" in found:
        yield _state(info, found)


# A recorder's closing line is not the planner's: the recorders played to write their own.
_CLOSING = (EventKind.RUN_COMPLETE, EventKind.RUN_INTERRUPTED)


def _event(text: str) -> Event | None:
    """An event back from its text: every psoviz event starts with its kind's words."""
    kind = next((k for k in EventKind if text.startswith(k.value)), None)
    return Event(kind, text) if kind is not None and kind not in _CLOSING else None


def _state(info: RunInfo, found: dict[str, Any]) -> SwarmState:
    swarm, gbest = found["swarm"], found.get("gbest")
    iteration = int(swarm["iteration"])
    if gbest is None:
        raise RecordingError(f"iteration {iteration}: a swarm without its /psoviz/gbest message")
    if "state" in found:
        return restore_state(swarm, gbest, found["state"], str(info.scenario.source or "recording"))[0]
    positions = np.asarray(swarm["positions"], dtype=float)
    pbest = np.asarray(swarm["pbest_positions"], dtype=float)
    terms = swarm["terms"]
    # The verdicts are not recorded: the path cost's own on the recorded positions (a pure function).
    current = CostTerms(length=np.asarray(terms["length"]), collision=np.asarray(terms["collision"]),
                        bounds=np.asarray(terms["bounds"]), collision_free=info.cost(positions).collision_free)
    n = positions.shape[0]
    return SwarmState(
        iteration=iteration, positions=positions, velocities=np.asarray(swarm["velocities"], dtype=float),
        costs=np.asarray(swarm["costs"], dtype=float), terms=current, pbest_positions=pbest,
        pbest_costs=np.asarray(swarm["pbest_costs"], dtype=float),
        pbest_lengths=np.asarray(swarm["pbest_lengths"], dtype=float), gbest_index=int(gbest["index"]),
        inertia=float(gbest["inertia"]), rho=float(gbest["rho"]), successes=int(gbest["successes"]),
        failures=int(gbest["failures"]), stall=int(gbest["stall"]),
        events=tuple(found["events"]),
        subswarm=np.zeros(n, dtype=np.int64), pbest_collision_free=info.cost(pbest).collision_free,
    )


def _stopped(state: SwarmState, summary: dict[str, Any]) -> SwarmState:
    from dataclasses import replace

    return replace(state, stop_reason=str(summary.get("stop_reason", "")) or None)


def _result(info: RunInfo, final: SwarmState, summary: dict[str, Any]) -> Result:
    first = int(summary.get("first_feasible_iteration", -1))
    return Result(
        scenario=info.scenario, seed=info.seed,
        path=np.asarray(summary.get("path", np.empty((0, 2))), dtype=float).reshape(-1, 2),
        path_length=float(summary.get("path_length", np.nan)), cost=float(summary.get("cost", np.nan)),
        collision_free=bool(summary.get("collision_free", False)),
        collision_length=float(summary.get("collision_length", np.nan)),
        out_of_bounds_length=float(summary.get("out_of_bounds_length", np.nan)),
        smoothness=float(summary.get("smoothness", np.nan)), clearance=float(summary.get("clearance", np.nan)),
        optimum=info.optimum, iterations=int(summary.get("iteration", final.iteration)),
        stop_reason=str(summary.get("stop_reason", "")), seconds=0.0, final_state=final,
        first_feasible_iteration=first if first >= 0 else None,
    )
