"""A comparison recording: several runs in one ``.rrd``, each below its own entity root.

Example::

    with ComparisonRecorder(Path("cmp.rrd"), scene_run) as comparison:
        for name in ("psoviz", "paper"):
            psoviz.plan(scenario, observers=[comparison.contender(name)], optimum=scene_run.optimum)
        comparison.mark_fork(120, "pso.c2=2.0")   # optional: a vertical line in the cost plot

Each contender is recorded by the ordinary :class:`~.recorder.RerunRecorder`, logging into the
comparison's stream through a :class:`SubtreeStream`: the whole run (map, swarm, global best,
metrics, events, status) lands below ``contenders/<name>/``, entity for entity as in a run's
own recording. The shared scene (the map, the exact optimum, the scenario document) is logged
once at the usual roots, so ``psoviz info``-style readers and the render find the world. At
close the comparison blueprint (:mod:`.comparison_blueprint`) is sent and the file renamed
into place; a failure leaves nothing (the same exclusive temporary file as a run's).
"""

from __future__ import annotations

import json
import re
import uuid
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ...errors import InputError, RecordingError
from ...outputs import PartialFile
from ..failures import first_line
from ..lifecycle import write_failure
from . import schema
from .comparison_blueprint import comparison_blueprint
from .drain import PipeDrain, pipe_available
from .recorder import APPLICATION_ID, RerunRecorder
from .scene import log_static

if TYPE_CHECKING:
    from ...planner import Result, RunInfo
    from ...pso import SwarmState

__all__ = ["ComparisonRecorder", "ContenderRecorder", "SubtreeStream", "contender_name"]

_NAMESPACE = uuid.UUID("0b7e3c8a-4f0e-4c49-9a61-5d2f0f6c1e27")  # recording ids of comparisons
_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]")


def contender_name(label: str) -> str:
    """A contender's entity name: letters, digits, ``_ . -`` kept, anything else ``_``."""
    name = _UNSAFE.sub("_", str(label)).strip(".") or "run"
    return name[:64]


class SubtreeStream:
    """A :class:`rerun.RecordingStream` seen from an entity root.

    What a recorder logs at ``world/gbest`` lands at ``<root>/world/gbest``. The blueprint and
    the recording's name belong to the comparison: a contender's are dropped. It offers what
    :class:`~.recorder.RerunRecorder` and :func:`~.scene.log_static` call on a stream, and
    nothing else: anything new fails loudly rather than logging outside the subtree.
    """

    def __init__(self, stream: Any, root: str):
        self.stream = stream
        self.root = root.strip("/")

    def log(self, path: str, *parts: Any, **options: Any) -> None:
        self.stream.log(f"{self.root}/{path}", *parts, **options)

    def send_columns(self, path: str, *parts: Any, **options: Any) -> None:
        self.stream.send_columns(f"{self.root}/{path}", *parts, **options)

    def send_blueprint(self, *parts: Any, **options: Any) -> None:
        pass

    def send_recording_name(self, name: str) -> None:
        pass

    def send_property(self, name: str, values: Any) -> None:
        """A recording property of the run (e.g. its optimizer): static data at ``<root>/properties/<name>``."""
        self.stream.log(f"{self.root}/properties/{name}", values, static=True)

    def flush(self, *parts: Any, **options: Any) -> None:
        self.stream.flush(*parts, **options)


class ContenderRecorder:
    """An observer: one run of a comparison, recorded below ``contenders/<name>/``."""

    def __init__(self, comparison: "ComparisonRecorder", name: str, record_every: int):
        self.name = name
        self.root = schema.contender_root(name)
        self._comparison = comparison
        self._recorder = RerunRecorder(None, recording=SubtreeStream(comparison.stream, self.root),
                                       record_every=record_every)
        self.feasible_costs: list[float] = []  # collision-free global-best costs: the plot's range
        self.gbest_costs: dict[int, float] = {}  # every iteration's global-best cost
        self.result: Result | None = None

    def open(self, run: RunInfo) -> None:
        self._recorder.open(run)

    def write(self, state: SwarmState) -> None:
        self._recorder.write(state)
        self.gbest_costs[state.iteration] = state.gbest_cost
        if state.gbest_collision_free:
            self.feasible_costs.append(state.gbest_cost)

    def close(self, result: Result | None) -> None:
        self._recorder.close(result)
        self.result = result
        if result is not None:
            final = result.final_state
            self.gbest_costs[final.iteration] = final.gbest_cost
            if final.gbest_collision_free:
                self.feasible_costs.append(final.gbest_cost)


class ComparisonRecorder:
    """One ``.rrd`` holding several runs side by side; a context manager.

    ``scene``: the run whose world is drawn once at the usual roots (every contender plans the
    same world). ``contender(name)`` gives each run's observer; ``mark_fork`` marks the
    iteration where two runs part. Leaving the ``with`` block normally writes the blueprint and
    renames the file into place; leaving it with an exception removes it.
    """

    def __init__(self, path: str | Path, scene: RunInfo, *, title: str | None = None):
        self.path = Path(path)
        self.scene = scene
        self.title = title if title is not None else f"{scene.scenario.name}: comparison"
        self.contenders: list[ContenderRecorder] = []
        self.fork: tuple[int, str] | None = None
        self.stream: Any = None
        self._partial: PartialFile | None = None
        self._drain: PipeDrain | None = None

    def __enter__(self) -> "ComparisonRecorder":
        self.open()
        return self

    def __exit__(self, kind: Any, *rest: Any) -> None:
        self.close(ok=kind is None)

    def open(self) -> None:
        import rerun as rr

        self._partial = PartialFile(self.path)
        target = self._partial.writer_path
        if pipe_available():
            self._drain = PipeDrain(self._partial.fd)
            target = self._drain.writer_path
        rid = uuid.uuid5(_NAMESPACE, json.dumps({"scenario": self.scene.scenario.to_dict(), "title": self.title},
                                                sort_keys=True))
        stream = rr.RecordingStream(APPLICATION_ID, recording_id=str(rid), send_properties=False)
        stream.set_log_time_enabled(False)
        stream.set_log_tick_enabled(False)
        try:
            stream.set_sinks(rr.FileSink(str(target)))
            stream.send_recording_name(self.title)
            log_static(stream, self.scene)
        except Exception as exc:
            stream.disconnect()
            self._abandon()
            raise RecordingError(f"cannot start the comparison recording {self.path}: {first_line(exc)}") from exc
        self.stream = stream

    def contender(self, label: str, *, record_every: int = 1) -> ContenderRecorder:
        """The observer for one run, below ``contenders/<contender_name(label)>/``."""
        if self.stream is None:
            raise RecordingError("ComparisonRecorder.contender called before open")
        name = contender_name(label)
        if any(c.name == name for c in self.contenders):
            raise InputError(f"contender {label!r} given twice: each run of a comparison needs its own name")
        contender = ContenderRecorder(self, name, record_every)
        self.contenders.append(contender)
        return contender

    def mark_fork(self, iteration: int, text: str = "") -> None:
        """Mark the iteration where the runs part: a vertical line in the cost plot, a log line."""
        self.fork = (int(iteration), text)

    def close(self, ok: bool = True) -> None:
        """Finish the file (``ok``) or remove it. Idempotent."""
        stream, self.stream = self.stream, None
        if stream is None:
            return
        error: Exception | None = None
        try:
            if ok:
                self._log_summary(stream)
        except Exception as exc:  # noqa: BLE001 - reported below, after the stream is closed
            error = exc
        try:
            stream.flush()
        except Exception as exc:  # noqa: BLE001
            error = error or exc
        stream.disconnect()
        drain, self._drain = self._drain, None
        failure = drain.finish() if drain is not None else None
        if not ok or error is not None or failure is not None:
            self._abandon()
            if failure is not None and ok:
                raise write_failure(self.path, failure)
            if error is not None and ok:
                raise RecordingError(f"cannot write the comparison recording {self.path}: {first_line(error)}")
            return
        partial, self._partial = self._partial, None
        partial.commit()

    def _abandon(self) -> None:
        drain, self._drain = self._drain, None
        if drain is not None:
            drain.finish()
        partial, self._partial = self._partial, None
        if partial is not None:
            partial.discard()

    def cost_range(self) -> tuple[float, float] | None:
        """The cost plot's y range, where the runs can be told apart.

        From the optimum (or the lowest cost) up to the highest final cost plus half its
        distance from the bottom, and at least up to the median of the runs' highest
        collision-free costs: a run that starts far above the others (pyswarms at 3.5 x the
        optimum) enters the plot from the top instead of flattening every other curve;
        runs that start close together (a parent and its fork) are shown whole. Then 5 %
        of the span on either side. None if no run had a collision-free global best.
        """
        runs = [c.feasible_costs for c in self.contenders if c.feasible_costs]
        if not runs:
            return None
        optimum = self.scene.optimum
        low = min(min(costs) for costs in runs)
        if optimum.reachable:
            low = min(low, float(optimum.length))
        top = max(costs[-1] for costs in runs)
        high = max(top + 0.5 * (top - low), float(np.median([max(costs) for costs in runs])))
        pad = max(0.05 * (high - low), 1e-3 * max(abs(low), 1e-9))
        return low - pad, high + pad

    def _log_summary(self, stream: Any) -> None:
        """The fork line, the summary document, the events and the blueprint (sent last)."""
        import rerun as rr

        names = [c.name for c in self.contenders]
        fitted = self.cost_range()
        fields: dict[str, Any] = {"contenders": ",".join(names)}
        if fitted is not None:
            fields.update(cost_low=fitted[0], cost_high=fitted[1])
        lines = [f"# {self.title}", ""]
        events: list[tuple[int, str]] = []
        for c in self.contenders:
            lines.append(f"- **{c.name}**: {_outcome(c.result)}")
            if c.result is not None:
                events.append((c.result.iterations, f"{c.name}: {_outcome(c.result)}"))
        if self.fork is not None:
            at, text = self.fork
            fields["fork_iteration"] = at
            label = f"fork at iteration {at}" + (f" ({text})" if text else "")
            lines += ["", label]
            events.append((at, label))
            self._log_fork_line(stream, at, f"fork at iteration {at}", fitted)
        stream.log(schema.COMPARISON_SUMMARY, rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN),
                   rr.AnyValues(**fields), static=True)
        if events:
            events.sort(key=lambda e: e[0])
            stream.send_columns(schema.COMPARISON_EVENTS,
                                [rr.TimeColumn(schema.TIMELINE, sequence=np.array([e[0] for e in events], np.int64))],
                                rr.TextLog.columns(text=[e[1] for e in events], level=["INFO"] * len(events)))
        scenario = self.scene.scenario
        stream.send_blueprint(comparison_blueprint(names, scenario.width, scenario.height, fitted,
                                                   fork=self.fork is not None),
                              make_active=True, make_default=True)

    def _log_fork_line(self, stream: Any, at: int, label: str, fitted: tuple[float, float] | None) -> None:
        """Two values at the fork's iteration, the bottom and the top of the cost plot: a vertical line."""
        import rerun as rr

        if fitted is None:
            values = [c for contender in self.contenders for c in contender.gbest_costs.values()]
            fitted = (min(values), max(values)) if values else (0.0, 1.0)
        # Not averaged: the plot would merge the two values at one iteration into one dot.
        stream.log(schema.COMPARISON_FORK, rr.SeriesLines(names=label, colors=FORK_RGBA, widths=2.0,
                                                          aggregation_policy="Off"), static=True)
        stream.send_columns(schema.COMPARISON_FORK, [rr.TimeColumn(schema.TIMELINE, sequence=np.array([at, at]))],
                            rr.Scalars.columns(scalars=np.array(fitted, dtype=float)))


FORK_RGBA = (220, 30, 30, 255)


def _outcome(result: Result | None) -> str:
    if result is None:
        return "no result"
    free = "collision-free" if result.collision_free else "colliding"
    gap = result.gap_percent
    gap_text = f"gap {gap:.3f} %" if np.isfinite(gap) else "gap n/a"
    return f"length {result.path_length:.4f}, {gap_text}, {free}, {result.iterations} iterations ({result.stop_reason})"
