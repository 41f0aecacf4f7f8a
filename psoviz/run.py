"""``run_scenario()``: the ``psoviz run`` workflow as one call: load, check, record, plan, render.

Example::

    outcome = run_scenario("scenarios/three_obstacles.yaml", overrides={"seed": 1},
                           recording=RecordingOptions(out_dir=Path("recordings"), rrd=True, mcap=False))
    print(outcome.result.path_length, outcome.recordings)
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

from .errors import InputError
from .interrupts import sigterm_as_interrupt
from .outputs import file_stem
from .text import printable
from .optimizers import resolve
from .planner import Observer, Result, plan
from .pso import SwarmState
from .reference import reachable_optimum
from .scenario import Scenario
from .scenario_yaml import load_scenario

__all__ = ["InterruptedBeforeFirstIteration", "RecordingOptions", "RunOutcome", "run_scenario"]


class InterruptedBeforeFirstIteration(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM) arrived before the first iteration: nothing was recorded."""


@dataclass(frozen=True)
class RecordingOptions:
    """Where and how a run is recorded (see :func:`psoviz.formats.build_recorders`)."""

    out_dir: Path = Path("recordings")
    rrd: bool = True  # <out_dir>/<name>.rrd
    mcap: bool = True  # <out_dir>/<name>.mcap
    spawn: bool = False  # stream to a local viewer it starts
    connect: str | None = None  # stream to a running viewer's gRPC URL
    record_every: int = 1  # the swarm at every Nth iteration (first and last always)
    # Serve the run live over the Foxglove WebSocket protocol on 127.0.0.1 (psoviz[foxglove]):
    foxglove: bool = False
    foxglove_port: int = 8765  # 0: a free port
    foxglove_rate: float = 0.0  # iterations a second at most (0: as fast as the run)
    foxglove_wait: float | None = None  # seconds to wait for a first client (None: until one comes)
    foxglove_linger: float | None = 0.0  # seconds to keep serving after the run (None: until Ctrl-C)
    foxglove_ready: Callable[[str], Any] | None = None  # called with the server's URL once it listens


@dataclass(frozen=True)
class RunOutcome:
    """A run's result and the files it wrote."""

    result: Result
    recordings: list[Path] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # what the user should know, e.g. how files were named


def _sinks(problem: Scenario, recording: RecordingOptions) -> list[Any]:
    """The run's recorders and live servers, as ``recording`` asks."""
    from .formats import build_recorders  # the recording formats' SDKs load only for a run that records

    recorders = build_recorders(
        recording.out_dir, problem.name, rrd=recording.rrd, mcap=recording.mcap, spawn=recording.spawn,
        connect=recording.connect, record_every=recording.record_every,
    )
    if recording.foxglove:  # last: it keeps serving after the files are finished
        from .formats.live_foxglove import FoxgloveServer

        recorders.append(FoxgloveServer(
            recording.foxglove_port, record_every=recording.record_every, wait=recording.foxglove_wait,
            rate=recording.foxglove_rate, linger=recording.foxglove_linger, on_ready=recording.foxglove_ready))
    return recorders


def run_scenario(
    scenario: str | Path | Scenario,
    *,
    overrides: Mapping[str, Any] | None = None,
    recording: RecordingOptions = RecordingOptions(),
    render_figures: bool = False,
    observers: Iterable[Observer | Callable[[SwarmState], Any]] = (),
    interrupt_on_sigterm: bool = False,
    sets: Sequence[str] = (),
    optimizer: Any = None,
) -> RunOutcome:
    """Plan ``scenario`` (a file or a Scenario) with PSO, record it, and render figures if asked.

    ``overrides``: PSO settings to replace (None values are ignored); ``sets``: ``KEY=VALUE``
    assignments of any field by its path (``pso.c1=1.7``, ``robot.clearance=0.1``), validated as
    the file is. ``observers`` follow the recorders. Raises :class:`~psoviz.errors.UnreachableGoalError` before recording
    when no collision-free path exists, and :class:`InterruptedBeforeFirstIteration` when
    interrupted before the first iteration; a later interruption ends the run early
    (``result.interrupted``). ``interrupt_on_sigterm``: SIGTERM interrupts the run like Ctrl-C.
    ``optimizer``: a name or an optimizer object, as :func:`psoviz.plan` takes it.
    """
    if render_figures and not recording.rrd:
        raise InputError("render_figures needs the Rerun recording (rrd=True)")
    if isinstance(scenario, Scenario):
        if sets:
            raise InputError("sets (KEY=VALUE by field path) need a scenario file; use Scenario.with_pso")
        problem = scenario
    else:
        problem = load_scenario(scenario, overrides=sets)
    problem = problem.with_pso(**dict(overrides or {}))
    driver = resolve(optimizer)  # an unknown or uninstalled optimizer is refused before anything is recorded
    optimum = reachable_optimum(problem, Path(scenario).name if not isinstance(scenario, Scenario) else None)

    notes = []
    stem = file_stem(problem.name)
    if stem != problem.name and (recording.rrd or recording.mcap or render_figures):
        notes.append(f"scenario name {printable(repr(problem.name))} is not a plain file name; "
                     f"the files are named {printable(stem)}.*")
    recorders = _sinks(problem, recording)
    written: list[int] = []  # whether an iteration reached the sinks, for what an interrupt means
    with sigterm_as_interrupt() if interrupt_on_sigterm else contextlib.nullcontext():
        try:
            result = plan(problem, observers=[*recorders, *observers, lambda s: written or written.append(1)],
                          optimum=optimum, optimizer=driver)
        except KeyboardInterrupt:
            if written:  # while the finished run's files were closed: they are complete
                raise
            raise InterruptedBeforeFirstIteration from None
    files = [r.path for r in recorders if getattr(r, "path", None) is not None]
    figures: list[Path] = []
    if render_figures and not result.interrupted:
        from .render import render

        rrd = next(f for f in files if f.suffix == ".rrd")  # render_figures without rrd was refused above
        figures = render(rrd, recording.out_dir / f"{stem}-figures")
    return RunOutcome(result=result, recordings=files, figures=figures, notes=notes)
