"""``psoviz resume``: continue a recorded run from any iteration, bit for bit, or fork it with other settings.

Example::

    result = psoviz.resume("recordings/three_obstacles.mcap", at=40)            # the same run again
    fork = psoviz.resume("recordings/three_obstacles.mcap", at=40, c2=2.0)      # what if c2 had been 2?
    outcome = resume_run("recordings/three_obstacles.mcap", 40, changes={"c2": 2.0})  # and record it

The scenario and settings come from the recording's ``/psoviz/run`` message (no YAML). Every
recorded iteration up to ``at`` is restored from the file (:mod:`psoviz.formats.mcap.state`);
one between recorded iterations (``--record-every``) is stepped from the one before with the
recording's own settings and generator state, so those iterations are replayed as they ran.
From ``at`` on, PSO steps with the changed settings. Unchanged, the new recording holds the
parent's messages byte for byte (``psoviz diff`` exits 0); only its ``psoviz.resume`` metadata is added. (The module is not named ``resume``: ``import psoviz.resume`` would
put the module where ``psoviz.resume``, the function, is.)
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict, dataclass, fields, replace
from itertools import groupby
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Mapping, Sequence

import numpy as np

from . import pso
from .cost import make_cost
from .errors import InputError, PsovizError, RecordingError
from .events import EventKind
from .optimizers import describe, resolve
from .optimizers.base import Optimizer, Problem, iteration_limit
from .planner import Observer, Result, plan, versions
from .run import RunOutcome
from .scenario import PSOSettings, Scenario
from .scenario_yaml import apply_overrides
from .text import shown

__all__ = ["FIXED_SETTINGS", "MID_RUN_SETTINGS", "Parent", "fork_stem", "parse_sets", "resume", "resume_run"]

# PSO settings (their keys in a file) a resumed run may change from the iteration it resumes at.
# rho is the GCPSO radius the run starts with: changed, the radius restarts there at rho x the
# world's extent. iterations also moves the inertia schedule (linear to the new limit).
MID_RUN_SETTINGS = ("iterations", "inertia", "c1", "c2", "gcpso", "rho", "success_threshold", "failure_threshold",
                    "velocity_clamp", "epsilon", "patience", "merge_fraction", "merge_share", "restart_every",
                    "refine_every")
# The others, and why they cannot change mid-run (tests/test_resume.py checks that every setting is in one).
FIXED_SETTINGS: dict[str, str] = {
    "particles": "the swarm's size is the recorded state's",
    "waypoints": "the particles' dimension is the recorded state's",
    "mode": "the cost model judged every recorded cost and personal best",
    "penalty": "it weighed the costs the recorded personal bests were chosen by",
    "infeasible_offset": "it weighed the costs the recorded personal bests were chosen by",
    "seed": "the seed made the initial swarm; the generator's state is restored from the recording",
    "init": "it only shapes the initial swarm, which is recorded",
    "subswarms": "particles are assigned to islands at iteration 0 (the recorded state's subswarm); "
                 "merge_fraction moves the merge",
}


@dataclass(frozen=True)
class Parent:
    """A recording to resume: its scenario and what of it can be resumed."""

    path: Path
    scenario: Scenario
    record_every: int
    last_iteration: int  # the last iteration recorded (an interrupted run's included)
    complete: bool
    recorded_versions: dict[str, str]
    optimizer: str = "psoviz"  # the recorded optimizer's name, one psoviz.optimizers resolves
    # A fork's earlier settings, oldest first: (the last iteration they made, the PSO settings as in
    # a file). The iterations after the last entry were made with ``scenario``'s own.
    history: tuple[tuple[int, PSOSettings], ...] = ()

    @classmethod
    def open(cls, path: str | os.PathLike[str]) -> "Parent":
        """Read and check a psoviz MCAP recording for resuming; a one-line RecordingError otherwise."""
        from .formats.mcap import schema as S
        from .formats.mcap.reader import open_mcap, run_optimizer
        from .formats.mcap.replay import recorded_scenario

        path = Path(path)
        if path.suffix.lower() != ".mcap":
            raise InputError(f"{path}: psoviz resume reads a run's .mcap recording (the .rrd holds float32 "
                             f"views, not the exact state)")
        with open_mcap(path) as recording:
            run = recording.run()
            if S.TOPIC_STATE not in recording.channels:
                raise RecordingError(
                    f"{path}: the recording has no {S.TOPIC_STATE} channel (the optimizer's state), so it cannot "
                    f"be resumed: it was written by an older psoviz; record the run again")
            final = recording.final_summary()
            if final is None:
                raise RecordingError(f"{path}: the recording has no {S.TOPIC_SUMMARY} message: it was not finished")
            complete = recording.metadata().get("complete") == "true" and bool(final.get("complete"))
            history = _history(recording.metadata(S.MCAP_RESUME_METADATA).get("history", "[]"), path)
        optimizer = run_optimizer(run)
        _check_optimizer(path, optimizer["optimizer"], optimizer["optimizer_settings"])
        return cls(path, recorded_scenario(run.get("scenario") or {}, path.name), int(run.get("record_every") or 1),
                   int(final["iteration"]), complete,
                   {k: str(run.get(f"{k}_version", "")) for k in ("psoviz", "numpy", "python")},
                   optimizer["optimizer"], history)

    def history_until(self, at: int, changes: Mapping[str, Any]) -> list[tuple[int, dict[str, Any]]]:
        """The history of a run resumed here at ``at`` with ``changes``: the settings that made its
        iterations up to ``at`` (this recording's), then this one's later history, changed."""
        kept = [(last, asdict(settings)) for last, settings in self.history if last < at]
        later = [(last, asdict(replace(settings, **changes))) for last, settings in self.history if last >= at]
        return [*kept, (at, asdict(self.settings_before(at))), *later]

    def settings_before(self, iteration: int) -> PSOSettings:
        """The settings the step that made ``iteration`` ran with (a fork's parent's, before its fork)."""
        for last, settings in self.history:
            if iteration <= last:
                return settings
        return self.scenario.pso

    def driver(self) -> Optimizer:
        """The optimizer that made the recording, which continues it."""
        return resolve(self.optimizer)

    def check_iteration(self, at: int) -> None:
        if isinstance(at, bool) or not isinstance(at, int) or not 0 <= at <= self.last_iteration:
            status = "" if self.complete else " (an interrupted recording: up to its last iteration)"
            raise InputError(f"{self.path}: --at: iteration {at!r} is not in the recording, which holds "
                             f"iterations 0 to {self.last_iteration}{status}")

    def restored_from(self, at: int) -> int:
        """The recorded iteration the state at ``at`` comes from (``at`` itself unless thinned)."""
        return at if at == self.last_iteration else at - at % self.record_every

    def fork(self, at: int, changes: Mapping[str, Any]) -> tuple[Scenario, dict[str, Any]]:
        """The scenario to continue with, and the settings it changes (field -> value), checked."""
        for key in changes:
            if key in FIXED_SETTINGS:
                raise InputError(f"{self.path}: pso.{key} cannot change mid-run: {FIXED_SETTINGS[key]}")
        scenario = self.scenario.with_pso(**changes)  # unknown keys, wrong values: the file's lines
        if scenario.pso.iterations < at:
            raise InputError(f"{self.path}: pso.iterations: expected at least {at}, the iteration resumed at, "
                             f"got {scenario.pso.iterations}")
        changed = {f.name: getattr(scenario.pso, f.name) for f in fields(PSOSettings)
                   if getattr(scenario.pso, f.name) != getattr(self.scenario.pso, f.name)}
        return scenario, changed


def _history(text: str, path: Path) -> tuple[tuple[int, PSOSettings], ...]:
    """The ``history`` of a ``psoviz.resume`` record: ``[[last iteration, PSO settings], ...]``."""
    try:
        return tuple((int(last), PSOSettings(**settings)) for last, settings in json.loads(text))
    except (TypeError, ValueError, PsovizError) as exc:
        raise RecordingError(f"{path}: damaged psoviz.resume metadata: history ({exc})") from None


def _check_optimizer(path: Path, name: str, settings: Any) -> None:
    """Refuse a recording whose optimizer psoviz cannot make again exactly as it ran."""
    try:
        known = describe(resolve(name))
    except InputError:
        raise RecordingError(
            f"{path}: recorded by optimizer {shown(name)}, which psoviz cannot continue: a run resumes with "
            f"an optimizer psoviz knows (psoviz.optimizers.names(), or one registered with "
            f"psoviz.optimizers.register)") from None
    if known["settings"] != settings:
        raise RecordingError(f"{path}: recorded by optimizer {name!r} with settings {shown(settings)}, but "
                             f"{name!r} here has {shown(known['settings'])}: it would not continue the same run")


def parse_sets(assignments: Sequence[str], source: str) -> dict[str, Any]:
    """``pso.KEY=VALUE`` assignments as PSO changes (``{"c2": 2.0}``); anything but ``pso.*`` is refused."""
    data = apply_overrides({}, assignments, source)  # KEY=VALUE and YAML values checked as `run --set` does
    for assignment in assignments:
        key = assignment.partition("=")[0].strip()
        if not key.startswith("pso.") or "[" in key or key.count(".") != 1:
            raise InputError(f"{source}: --set {shown(key)}: resume changes PSO settings only (pso.KEY=VALUE); "
                             f"the world, start, goal and robot made the recorded costs")
    return dict(data.get("pso", {}))


def fork_stem(stem: str, at: int, changed: Mapping[str, Any]) -> str:
    """``<stem>-at<N>``, and ``-<hash>`` of the changed settings when there are any."""
    if not changed:
        return f"{stem}-at{at}"
    digest = hashlib.sha256(json.dumps(dict(changed), sort_keys=True).encode()).hexdigest()[:8]
    return f"{stem}-at{at}-{digest}"


def recorded_states(parent: Parent, at: int, rho: float | None = None) -> Iterator[tuple[pso.SwarmState, dict]]:
    """The parent's states 0..``at``, each with the generator's state after it, as :func:`plan` resumes them.

    Recorded iterations are restored from the file; the ones between are stepped from the one
    before with the settings that made them (a fork's parent's before its fork, see
    :meth:`Parent.settings_before`). The last state is unmarked (no stop reason): the resumed
    run decides again whether it stops there. ``rho``: the GCPSO radius to give that last state.
    """
    from .formats.mcap import schema as S
    from .formats.mcap.reader import open_mcap
    from .formats.mcap.state import restore_state

    replay = _AsRecorded(parent, {})  # as the recording ran: the settings that made each iteration
    bounds = parent.scenario.free_box()
    problem = Problem(scenario=parent.scenario, cost=make_cost(parent.scenario), bounds=bounds)
    rng, state = np.random.default_rng(), None
    with open_mcap(parent.path) as recording:
        records = recording.records([S.TOPIC_SWARM, S.TOPIC_GBEST, S.TOPIC_STATE])
        for iteration, group in groupby(records, key=lambda record: record.iteration):
            if iteration > at:
                break
            found = {record.topic: record.data for record in group}
            if S.TOPIC_SWARM in found:
                if S.TOPIC_STATE not in found or S.TOPIC_GBEST not in found:
                    raise RecordingError(f"{parent.path}: iteration {iteration} has a swarm but not its whole state")
                state, generator = restore_state(found[S.TOPIC_SWARM], found[S.TOPIC_GBEST], found[S.TOPIC_STATE],
                                                 parent.path.name)
                if generator is None:
                    raise RecordingError(f"{parent.path}: iteration {iteration}: no generator state was recorded")
                rng.bit_generator.state = generator
            elif state is None:
                raise RecordingError(f"{parent.path}: the recording does not start with a recorded swarm")
            else:
                state = replay.step(problem, state, rng)
            if iteration == at:
                state = _unmarked(state, rho, bounds)
            yield state, rng.bit_generator.state
    if state is None or state.iteration != at:
        raise RecordingError(f"{parent.path}: the recording ends before iteration {at}")


def _unmarked(state: pso.SwarmState, rho: float | None, bounds: np.ndarray) -> pso.SwarmState:
    """``state`` before :func:`psoviz.pso.mark_stopped`, with the GCPSO radius ``rho`` (x the world's extent) if given."""
    if state.stop_reason is not None:
        state = replace(state, stop_reason=None, events=tuple(e for e in state.events if e.kind != EventKind.STOP))
    if rho is not None:
        state = replace(state, rho=rho * float((bounds[2:] - bounds[:2]).max()))
    return state


def resume(
    path: str | os.PathLike[str], at: int, *, observers: Iterable[Observer | Callable[[pso.SwarmState], Any]] = (),
    **changes: Any,
) -> Result:
    """Continue the run recorded in ``path`` (a psoviz .mcap) from iteration ``at``; ``changes``: PSO settings
    spelled as in a file (``c2=2.0``, ``inertia={"start": 0.9, "end": 0.3}``) that fork it from there.

    Records nothing by itself (give recorders as ``observers``, or use :func:`resume_run`).
    Refused with :class:`~psoviz.errors.InputError` or :class:`~psoviz.errors.RecordingError`:
    an iteration the file does not hold, a file without the state, a setting that cannot change mid-run.
    """
    parent = Parent.open(path)
    parent.check_iteration(at)
    scenario, changed = parent.fork(at, changes)
    return _continue(parent, at, scenario, changed, observers)


def _continue(parent: Parent, at: int, scenario: Scenario, changed: Mapping[str, Any],
              observers: Iterable[Any]) -> Result:
    rho = scenario.pso.rho if "rho" in changed else None
    return plan(scenario, observers=observers, optimizer=_AsRecorded(parent, changed),
                resume_from=recorded_states(parent, at, rho))


class _AsRecorded:
    """The recording's optimizer, each step with the settings that made that iteration in the
    recording (a fork's parent's before its fork), ``changes`` on top: resumed before a fork's
    own fork point, the run goes on as the fork ran."""

    def __init__(self, parent: Parent, changes: Mapping[str, Any]):
        self.driver, self.parent, self.changes = parent.driver(), parent, dict(changes)
        self.name = self.driver.name
        self._settings: dict[PSOSettings, PSOSettings] = {}  # recorded -> with the changes, built (and checked) once
        self._problems: dict[PSOSettings, Problem] = {}

    def settings(self) -> dict[str, Any]:
        return self.driver.settings()

    def initialize(self, problem: Problem, rng: np.random.Generator) -> pso.SwarmState:
        raise RecordingError("a resumed run starts from its recorded states")  # plan is given them

    def settings_before(self, iteration: int) -> PSOSettings:
        recorded = self.parent.settings_before(iteration)
        if recorded not in self._settings:
            self._settings[recorded] = replace(recorded, **self.changes) if self.changes else recorded
        return self._settings[recorded]

    def step(self, problem: Problem, state: pso.SwarmState, rng: np.random.Generator) -> pso.SwarmState:
        settings = self.settings_before(state.iteration + 1)
        if settings not in self._problems:
            # A Problem of its own: its caches are per settings.
            self._problems[settings] = Problem(scenario=replace(problem.scenario, pso=settings), cost=problem.cost,
                                               bounds=problem.bounds)
        stepped = self.driver.step(self._problems[settings], state, rng)
        following = self.settings_before(stepped.iteration + 1)
        return _unmarked(stepped, following.rho, problem.bounds) if following.rho != settings.rho else stepped

    def stop_reason(self, problem: Problem, state: pso.SwarmState) -> str | None:
        return getattr(self.driver, "stop_reason", iteration_limit)(problem, state)


def resume_run(
    path: str | os.PathLike[str], at: int, *, changes: Mapping[str, Any] | None = None, out_dir: Path | None = None,
    rrd: bool = True, mcap: bool = True, observers: Iterable[Any] = (),
) -> RunOutcome:
    """``psoviz resume``: :func:`resume`, recorded to ``<out_dir>/<stem>-at<N>[-<hash>].rrd/.mcap``.

    ``out_dir`` defaults to the parent's directory; the .mcap's ``psoviz.resume`` metadata
    names the parent, the iteration and the changes (docs/recording-format.md).
    """
    from .formats import build_recorders
    from .formats.mcap import schema as S

    parent = Parent.open(path)
    parent.check_iteration(at)
    scenario, changed = parent.fork(at, dict(changes or {}))
    out_dir = parent.path.parent if out_dir is None else Path(out_dir)
    stem = fork_stem(parent.path.stem, at, changed)
    if (out_dir / f"{stem}{parent.path.suffix}").resolve() == parent.path.resolve():
        raise InputError(f"{parent.path}: the resumed run would overwrite its parent")
    metadata = {S.MCAP_RESUME_METADATA: _lineage(parent, at, changed, out_dir)}
    recorders = build_recorders(out_dir, stem, rrd=rrd, mcap=mcap, record_every=parent.record_every,
                                mcap_metadata=metadata)
    result = _continue(parent, at, scenario, changed, [*recorders, *observers])
    notes = [f"resumed {parent.path.name} at iteration {at} from the state recorded at {parent.restored_from(at)}"
             + (f" (iterations {parent.restored_from(at) + 1} to {at} replayed)" if parent.restored_from(at) < at else "")]
    here = versions()
    if any(parent.recorded_versions.get(k) != here[k] for k in ("psoviz", "numpy")):
        notes.append(f"recorded with psoviz {parent.recorded_versions.get('psoviz')}, numpy "
                     f"{parent.recorded_versions.get('numpy')}; this is psoviz {here['psoviz']}, numpy "
                     f"{here['numpy']}: the continuation may differ from the original run")
    files = [r.path for r in recorders if getattr(r, "path", None) is not None]
    return RunOutcome(result=result, recordings=files, notes=notes)


def _lineage(parent: Parent, at: int, changed: Mapping[str, Any], out_dir: Path) -> dict[str, str]:
    """The ``psoviz.resume`` metadata: where the run came from (the parent relative to the new file)."""
    return {
        "parent": os.path.relpath(parent.path, out_dir),
        "parent_file": parent.path.name,
        "parent_scenario": parent.scenario.name,
        "parent_seed": str(parent.scenario.pso.seed),
        "iteration": str(at),
        "restored_from": str(parent.restored_from(at)),
        "changes": json.dumps(dict(changed), sort_keys=True),
        "forked": "true" if changed else "false",
        "history": json.dumps([list(entry) for entry in parent.history_until(at, changed)], sort_keys=True),
    }
