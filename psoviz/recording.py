"""``psoviz.Recording``: record any PSO loop, yours or a library's, as psoviz records its own runs.

Example::

    scenario = psoviz.load_scenario("scenarios/three_obstacles.yaml")
    with psoviz.Recording(scenario, "runs/mine") as rec:          # runs/mine.rrd and runs/mine.mcap
        for it in range(iterations):
            ...                                                   # your own update of x, v
            rec.log(iteration=it, positions=x, velocities=v, inertia=w, my_metric=m)
    print(rec.result.path_length, rec.result.gap_percent)

The same recorders as ``psoviz run`` (:func:`psoviz.formats.build_recorders`), fed the same
snapshots (:class:`~psoviz.pso.SwarmState`, built from your arrays by
:class:`~psoviz.user_states.UserSwarm`), judged at the end as psoviz judges its own runs
(:func:`psoviz.planner.judge`). So ``psoviz info``, ``diff``, ``view`` and ``render`` read the
files as any other. Details and the rules for what you leave out: docs/own-loop.md.

Each state is handed to the recorders when the next one is logged (or at close): the last
one then carries the run's stop reason, as the planner's last state does.

Errors: a bad ``log`` call raises :class:`~psoviz.errors.InputError` naming the argument and
records nothing of that call; the recording stays usable, so a caller that catches it can log
the iteration again. An exception that leaves the ``with`` block (that one too, if uncaught,
or Ctrl-C) ends the recording as an interrupted run: the files are finished, readable, and
marked incomplete. A recorder that cannot write (a full disk) ends it at once, its files removed.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Mapping

from .cost import make_cost
from .errors import InputError, PsovizError, RecordingError
from .interrupts import signals_deferred
from .outputs import file_stem
from .planner import Result, RunInfo, judge, versions
from .pso import SwarmState, mark_stopped
from .reference import optimum_for
from .scenario import Scenario
from .scenario_yaml import load_scenario
from .text import printable, shown
from .user_states import UserSwarm

__all__ = ["DEFAULT_STOP_REASON", "OWN_LOOP", "Recording"]

OWN_LOOP = "own-loop"  # the optimizer a recorded loop is named by default: not one psoviz can run

DEFAULT_STOP_REASON = "loop ended"  # the stop reason of a recording closed without one
_SUFFIXES = (".rrd", ".mcap")


class Recording:
    """Records a PSO loop of your own to ``<path>.rrd`` and/or ``<path>.mcap``: use it as a context manager.

    ``scenario``: the world (a :class:`~psoviz.scenario.Scenario` or a scenario file); start and
    goal come from it, its particle and waypoint counts from the first :meth:`log`. ``seed``:
    recorded as the run's seed (default: the scenario's), so identical runs make identical files.
    ``record_every``: the whole swarm every Nth iteration (first and last always), as ``psoviz run``.
    ``optimizer``, ``optimizer_settings``: the name and parameters (JSON data) the recordings give
    your loop, where psoviz's own runs name theirs (``psoviz info``, ``psoviz diff`` compare them).
    """

    def __init__(self, scenario: Scenario | str | Path, path: str | Path, *, rrd: bool = True,
                 mcap: bool = True, seed: int | None = None, record_every: int = 1,
                 optimizer: str = OWN_LOOP, optimizer_settings: Mapping[str, Any] | None = None):
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        if seed is not None:
            self.scenario = self.scenario.with_pso(seed=seed)
        self.path = _recording_path(path)
        self.optimizer = _optimizer_description(optimizer, optimizer_settings)
        if not (rrd or mcap):
            raise InputError("Recording: rrd and mcap are both off: nothing to record")
        from .formats import build_recorders  # the formats' SDKs load only when something records

        self._sinks: list[Any] = build_recorders(self.path.parent, self.path.name, rrd=rrd, mcap=mcap,
                                                 record_every=record_every)
        self.files = [sink.path for sink in self._sinks]
        self._run: RunInfo | None = None
        self._swarm: UserSwarm | None = None
        self._pending: SwarmState | None = None  # the last state logged, not yet handed to the recorders
        self._began = time.perf_counter()
        self.closed = False
        self.result: Result | None = None  # the run's outcome, once closed with an iteration logged

    def __enter__(self) -> "Recording":
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: Any) -> None:
        if self.closed:
            return
        if kind is None:
            self.close()
        else:
            self._close_interrupted()

    def log(self, iteration: int, positions: Any, velocities: Any = None, costs: Any = None,
            pbest_positions: Any = None, pbest_costs: Any = None, *, rho: Any = None, inertia: Any = None,
            **extras: Any) -> None:
        """Record one iteration of the swarm.

        ``positions`` ``(n, K, 2)``: the K intermediate waypoints of each of the n particles' paths.
        ``velocities`` ``(n, K, 2)``, ``costs`` ``(n,)``, ``pbest_positions`` ``(n, K, 2)`` and
        ``pbest_costs`` ``(n,)`` are optional (docs/own-loop.md says what stands in for each);
        ``rho`` and ``inertia`` fill psoviz's own series of those names; any other keyword is
        one number per iteration, recorded as a time series of its name. Numpy arrays or lists.
        """
        if self.closed:
            raise InputError(f"Recording {self.path}: log called after the recording was closed")
        if self._swarm is None:
            self._swarm = UserSwarm(make_cost(self.scenario), self.scenario.pso.epsilon)
        state = self._swarm.state(iteration, positions, velocities=velocities, costs=costs,
                                  pbest_positions=pbest_positions, pbest_costs=pbest_costs, rho=rho,
                                  inertia=inertia, extras=extras)
        try:
            if self._run is None:
                self._open(state)
            if self._pending is not None:
                self._write(self._pending)
        except BaseException:
            self._fail()
            raise
        self._pending = state
        self._swarm.accept(state)

    def close(self, stop_reason: str = DEFAULT_STOP_REASON) -> Result:
        """Finish the files: the last state with ``stop_reason``, the summary. Returns the result.

        Raises :class:`~psoviz.errors.InputError` when no iteration was logged (no file is left).
        """
        if self.closed:
            if self.result is None:
                raise InputError(f"Recording {self.path}: closed without a recorded iteration")
            return self.result
        if self._pending is None:
            self._fail()
            raise InputError(f"Recording {self.path}: no iteration was logged; nothing was written")
        reason = " ".join(str(stop_reason).split())[:200] or DEFAULT_STOP_REASON
        final = mark_stopped(self._pending, reason)
        try:
            self._write(final)
        except BaseException:
            self._fail()
            raise
        return self._finish(final, reason)

    # --- internals ------------------------------------------------------------------

    def _open(self, first: SwarmState) -> None:
        """Open the recorders for the swarm's size, known from the first iteration."""
        n, k = first.positions.shape[:2]
        scenario = self.scenario.with_pso(particles=n, waypoints=k)
        # The cost of the resolved scenario, for the recorders' paths: the same as the swarm's.
        self._run = RunInfo(scenario=scenario, seed=scenario.pso.seed, optimum=optimum_for(scenario),
                            cost=self._swarm.cost, versions=versions(), optimizer=self.optimizer)
        for sink in self._sinks:
            _call(sink, "open", self._run)

    def _write(self, state: SwarmState) -> None:
        for sink in self._sinks:
            _call(sink, "write", state)

    def _finish(self, final: SwarmState, reason: str) -> Result:
        run = self._run
        result = judge(run.scenario, run.cost, run.optimum, final, reason, time.perf_counter() - self._began,
                       self._swarm.first_feasible)
        self.closed = True
        errors: list[str] = []
        with signals_deferred():  # a Ctrl-C now waits until every file is finished
            for sink in self._sinks:
                try:
                    sink.close(result)
                except Exception as exc:  # noqa: BLE001 - every recorder is closed; the first error is reported
                    errors.append(str(exc) if isinstance(exc, PsovizError) else f"{type(sink).__name__}: {exc}")
        if errors:
            raise RecordingError(errors[0])
        self.result = result
        return result

    def _close_interrupted(self) -> None:
        """The ``with`` block raised: finish the files as an interrupted run's, marked incomplete."""
        if self._pending is None or self._run is None:
            self._fail()
            return
        try:
            self._finish(self._pending, "interrupted")
        except RecordingError:
            pass  # the block's own exception is the one to report; the files are gone

    def _fail(self) -> None:
        """Remove every file: nothing was recorded, or a recorder failed."""
        self.closed = True
        for sink in self._sinks:
            try:
                sink.close(None)
            except Exception:  # noqa: BLE001 - already failing; the first error is the one to report
                pass


def _recording_path(path: str | Path) -> Path:
    """``path`` checked: a name without a suffix, which both files are named after."""
    path = Path(path)
    if path.suffix.lower() in _SUFFIXES:
        raise InputError(f"path: expected the recording's name without a suffix ({path.with_suffix('')} "
                         f"writes {path.with_suffix('')}.rrd and .mcap), got {printable(str(path))}")
    if not path.name or file_stem(path.name) != path.name:
        raise InputError(f"path: expected a plain file name after the directory, got {printable(str(path))}")
    return path


def _call(sink: Any, stage: str, argument: Any) -> None:
    """A recorder's stage; its own failure in psoviz's words (a RecordingError)."""
    try:
        getattr(sink, stage)(argument)
    except (KeyboardInterrupt, PsovizError):
        raise
    except Exception as exc:
        raise RecordingError(f"{type(sink).__name__}.{stage} failed: {exc}") from exc


def _optimizer_description(name: Any, settings: Mapping[str, Any] | None) -> dict[str, Any]:
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"Recording: optimizer: expected a non-empty name, got {shown(name)}")
    settings = dict(settings or {})
    try:
        json.dumps(settings, sort_keys=True)
    except (TypeError, ValueError):
        raise InputError(f"Recording: optimizer_settings: expected JSON data, got {shown(settings)}") from None
    return {"name": name, "settings": settings}
