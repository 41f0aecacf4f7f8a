"""The Rerun recorder: a run's snapshots as a ``.rrd`` file and/or a live viewer.

Example::

    from psoviz.formats.rrd.recorder import RerunRecorder
    result = psoviz.plan(scenario, observers=[RerunRecorder(Path("run.rrd"))])

Everything is sent on an explicit :class:`rerun.RecordingStream` (never the
global one) with a ``recording_id`` derived from scenario and seed and no log
time, so the same run gives the same recording. Per-iteration data is buffered
in blocks of ``block`` iterations and sent with ``send_columns``: memory stays
bounded and there is no ``log`` call per particle or per iteration.

The file is written under a unique temporary name (``run.rrd.XXXXXXXX.partial``,
created exclusively) and renamed when the run closes; a failed run leaves nothing. Rerun's
FileSink writes into a pipe that psoviz copies into that file (:mod:`.drain`), so a full
disk is a one-line error naming the file, not Rust log lines. Entity paths are defined in
:mod:`psoviz.formats.rrd.schema` and documented in docs/recording-format.md.
"""

from __future__ import annotations

import json
import uuid
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ...errors import InputError, RecordingError
from ...events import Level
from ...outputs import PartialFile
from ...optimizers.registry import default_description
from ...rerun_binary import has_display, rerun_command
from ..failures import first_line
from ..lifecycle import CommitGroup, RecordedIterations, whole_number, write_failure
from . import schema
from .blueprint import cost_range, default_blueprint
from .drain import PipeDrain, pipe_available
from .scene import log_static

if TYPE_CHECKING:  # rerun is imported lazily: `import psoviz` stays light
    from ...planner import Result, RunInfo
    from ...pso import SwarmState

__all__ = ["RerunRecorder", "cost_height", "recording_id"]

APPLICATION_ID = "psoviz"
_MAX_PARTICLES = 65535  # class ids are uint16
DEFAULT_BLOCK = 64  # recorded swarm iterations buffered before one send_columns per entity
# The time series, the global best and the events are small: to a file they go in blocks this
# many times longer (13 send_columns per block, each ~0.1 ms); a live viewer gets them as often
# as the swarm.
SERIES_BLOCKS = 4
SWARM_BLOCK_BYTES = 32 << 20  # ... and a swarm block holds at most about this much: fewer iterations for huge swarms
_NAMESPACE = uuid.UUID("6f1c2a52-5d1e-4d8e-9a34-2f5b8c0e7a11")  # recording ids of psoviz runs


def recording_id(scenario: Any, seed: int, optimizer: dict[str, Any] | None = None) -> str:
    """A stable id for (scenario, seed, optimizer): the same run always lands in the same recording.

    psoviz's own planner keeps the id it had before runs named their optimizer.
    """
    identity: dict[str, Any] = {"scenario": scenario.to_dict(), "seed": int(seed)}
    if optimizer is not None and optimizer != default_description():
        identity["optimizer"] = optimizer
    return str(uuid.uuid5(_NAMESPACE, json.dumps(identity, sort_keys=True)))



def send_identity(rec: Any, run: RunInfo) -> None:
    """The recording's name and its ``optimizer`` property (name, settings as JSON), which the viewer lists."""
    import rerun as rr

    rec.send_recording_name(recording_name(run))
    rec.send_property(schema.OPTIMIZER_PROPERTY, rr.AnyValues(
        name=str(run.optimizer["name"]), settings=json.dumps(run.optimizer["settings"], sort_keys=True)))


def recording_name(run: RunInfo) -> str:
    """The name the viewer lists: scenario and seed, and the optimizer when it is not psoviz's."""
    name = f"{run.scenario.name} seed {run.seed}"
    return name if run.optimizer == default_description() else f"{name} ({run.optimizer['name']})"


def cost_height(costs: np.ndarray, reference_length: float, extent: float) -> np.ndarray:
    """The height of a particle in the 3D view: grows with its cost above the optimum, bounded.

    ``z = extent / 20 * log1p(100 * max(cost - L*, 0) / L*)``, clipped to ``[0, extent / 2]``.
    A path 1 % longer than the optimum floats at ``0.035 extent``; a colliding one (cost
    ~1000 above) near ``0.4 extent``; so convergence is the swarm sinking onto the floor.
    """
    reference = max(float(reference_length), 1e-12)
    excess = np.maximum(np.asarray(costs, dtype=float) - reference, 0.0) / reference
    return np.minimum(extent / 20.0 * np.log1p(100.0 * excess), extent / 2.0)


# TextLog's spelling of each event level (the levels themselves: psoviz.events.LEVELS).
_TEXT_LOG_LEVEL = {Level.DEBUG: "DEBUG", Level.INFO: "INFO", Level.WARNING: "WARN"}


@lru_cache(maxsize=None)
def _strip_type(dimensions: int) -> Any:
    """The arrow type of Rerun's LineStrip2D/3D component, asked from the SDK itself."""
    import rerun as rr

    batch = rr.components.LineStrip2DBatch if dimensions == 2 else rr.components.LineStrip3DBatch
    return batch(np.zeros((1, 2, dimensions), np.float32)).as_arrow_array().type


def _strips(points: np.ndarray) -> Any:
    """``(count, P, D)`` float32 polylines of equal length as one arrow array.

    Given numpy, the SDK computes the list offsets with a Python loop over the strips;
    built here they cost one ``arange``.
    """
    import pyarrow as pa

    count, p, d = points.shape
    strip_type = _strip_type(d)
    flat = pa.array(np.ascontiguousarray(points, dtype=np.float32).reshape(-1))
    inner = pa.FixedSizeListArray.from_arrays(flat, type=strip_type.value_type)
    return pa.ListArray.from_arrays(pa.array(np.arange(0, (count + 1) * p, p, dtype=np.int32)), inner, type=strip_type)


def _check_display() -> None:
    """Fail at once where a spawned viewer cannot open a window (it would fail after ~15 s)."""
    if not has_display():
        raise RecordingError(
            "--spawn needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set): record to a file and "
            "open it with `psoviz view FILE --web`, or stream to a viewer elsewhere with --connect URL"
        )


class _SeriesBlock:
    """Every iteration: the metrics and the global best. One instance per send (see _flush)."""

    def __init__(self, capacity: int, k: int):
        self.capacity, self.k, self.count = capacity, k, 0
        self.iterations = np.empty(capacity, dtype=np.int64)
        self.metrics = np.empty((len(schema.METRIC_NAMES), capacity))
        self.gbest = np.empty((capacity, k, 2))  # the global best's waypoints
        self.leader = np.empty(capacity, dtype=np.int64)
        self.extras: dict[str, tuple[list[int], list[float]]] = {}  # name -> (iterations, values)


class _SwarmBlock:
    """Recorded iterations: every particle, in the float32 Rerun stores, paths built as each state
    comes (one state's arrays stay in cache; a block-sized float64 copy per send cost ~0.3 us per
    particle-iteration more at 1,000 particles, benchmarks/bench_recording.py)."""

    def __init__(self, capacity: int, n: int, k: int, p: int):
        self.capacity, self.n, self.k, self.p, self.count = capacity, n, k, p, 0
        self.iterations = np.empty(capacity, dtype=np.int64)
        self.waypoints = np.empty((capacity, n, k, 2), dtype=np.float32)
        self.paths = np.empty((capacity, n, p, 2), dtype=np.float32)  # cost.paths: P points a particle
        self.pbest_paths = np.empty((capacity, n, p, 2), dtype=np.float32)
        self.velocities = np.empty((capacity, n, k, 2), dtype=np.float32)
        self.values = {name: np.empty((capacity, n)) for name in schema.PARTICLE_VALUES}
        self.values["collision_free"] = np.empty((capacity, n), dtype=bool)


class RerunRecorder:
    """An observer that records a run for Rerun: a ``.rrd`` file, a spawned viewer, a gRPC URL.

    Every iteration's metrics, global best and events are recorded. The swarm
    itself (every particle's path, waypoints, velocities, personal best, cost
    terms and 3D height) is recorded at iterations 0, N, 2N, ... for
    ``record_every=N``, and always at the last one: the state carrying the
    ``stop_reason``, or ``result.final_state`` of an interrupted run.

    ``path`` is written under a unique temporary name beside it
    (:attr:`partial_path`) and renamed when the run closes; a
    failed run (``close(None)``) deletes it. ``spawn`` starts a local viewer,
    ``connect`` streams to a viewer's gRPC URL (``rerun+http://host:9876/proxy``).
    ``group`` renames the file together with the run's other recordings
    (:class:`~psoviz.formats.lifecycle.CommitGroup`).

    ``recording``: a :class:`rerun.RecordingStream` of the caller's to log into instead of one
    of psoviz's own, e.g. one a ``rerun.notebook.Viewer`` shows, so a run streams live into a
    notebook (:mod:`psoviz.notebook`). Its sinks are the caller's: psoviz adds none (``path``,
    ``spawn`` and ``connect`` must be unset), sends the default blueprint as the stream's
    default and leaves the stream connected at close.
    """

    def __init__(
        self,
        path: str | Path | None,
        *,
        spawn: bool = False,
        connect: str | None = None,
        record_every: int = 1,
        block: int = DEFAULT_BLOCK,
        group: CommitGroup | None = None,
        recording: Any = None,
    ):
        if recording is not None and (path is not None or spawn or connect):
            raise InputError("RerunRecorder: a given recording stream has its own sinks; leave path, spawn and connect unset")
        if path is None and not spawn and not connect and recording is None:
            raise InputError("RerunRecorder needs a file path, spawn=True, a connect URL or a recording stream")
        self._iterations = RecordedIterations(record_every)
        whole_number("block", block)
        self.path = Path(path) if path is not None else None
        self.spawn = spawn
        self.connect = connect
        self.record_every = record_every
        self.block_size = block
        self.given = recording  # the caller's stream, or None: psoviz makes its own
        # Someone watches a live stream: the small series then go out as often as the swarm.
        self.series_block_size = block if spawn or connect or recording is not None else block * SERIES_BLOCKS
        self._rec: Any = None
        self._run: RunInfo | None = None
        self._series: _SeriesBlock | None = None
        self._swarm: _SwarmBlock | None = None
        self._events: list[tuple[int, str, str]] = []
        self._feasible_costs: list[float] = []  # collision-free global-best costs: the cost plot's range
        self._extra_names: list[str] = []  # the extras' series seen so far, in order: the blueprint shows them
        self._closed = False
        self._partial: PartialFile | None = None
        self._drain: PipeDrain | None = None
        self._group = group if group is not None else CommitGroup()

    @property
    def partial_path(self) -> Path | None:
        """Where the file is written until the run closes (None before open)."""
        return self._partial.temp if self._partial is not None else None

    @property
    def iterations_recorded(self) -> int:
        """Swarm snapshots recorded so far."""
        return self._iterations.whole

    # --- lifecycle ---------------------------------------------------------------

    def open(self, run: RunInfo) -> None:
        import rerun as rr

        if self._rec is not None or self._closed:
            raise RecordingError("RerunRecorder.open called twice; use one recorder per run")
        self._run = run
        scenario = run.scenario
        if scenario.pso.particles > _MAX_PARTICLES:
            raise RecordingError(
                f"cannot record {scenario.pso.particles} particles for Rerun: at most {_MAX_PARTICLES} "
                "(particles are told apart by 16-bit class ids)"
            )
        if self.given is not None:
            self._open_given(run)
            return
        sinks: list[Any] = []
        if self.path is not None:
            sinks.append(rr.FileSink(str(self._create_partial())))
        rec = rr.RecordingStream(
            APPLICATION_ID, recording_id=recording_id(scenario, run.seed, run.optimizer), send_properties=False
        )
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        try:
            if self.spawn:
                _check_display()
                # The binary rerun-sdk installed: a venv that is not activated has no `rerun` on PATH.
                rr.spawn(connect=False, executable_path=rerun_command()[0], recording=rec)
                sinks.append(rr.GrpcSink())
            if self.connect:
                sinks.append(rr.GrpcSink(self.connect))
            rec.set_sinks(*sinks, default_blueprint=default_blueprint(scenario, run.optimum.length))
            self._rec = rec
            send_identity(rec, run)
            log_static(rec, run)
            self._log_status(schema.STATUS_INCOMPLETE, None)
            rec.flush()  # static data goes through the batcher: on disk now, in case the process dies
        except Exception as exc:
            self._rec = None
            rec.disconnect()
            self._finish_drain()
            self._discard()
            if isinstance(exc, RecordingError):
                raise
            # The SDK's messages run to several lines of install advice: the first one says it.
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise RecordingError(f"cannot start the Rerun recording: {reason}") from exc

    def _open_given(self, run: RunInfo) -> None:
        """Log into the caller's stream: no sinks of psoviz's, the default blueprint as its default."""
        rec = self.given
        rec.send_blueprint(default_blueprint(run.scenario, run.optimum.length), make_active=False, make_default=True)
        self._rec = rec
        send_identity(rec, run)
        log_static(rec, run)
        self._log_status(schema.STATUS_INCOMPLETE, None)
        rec.flush()

    def write(self, state: SwarmState) -> None:
        if self._rec is None or self._closed:
            raise RecordingError("RerunRecorder.write called before open or after close")
        self._check_drain()
        self._events.extend((state.iteration, str(event), _TEXT_LOG_LEVEL[event.level]) for event in state.events)
        self._append_series(state)
        if state.gbest_collision_free:
            self._feasible_costs.append(state.gbest_cost)
        if self._iterations.is_whole(state):
            self._append_swarm(state)

    def flush(self) -> None:
        """Send the buffered iterations now (a live viewer catches up; the file is written out)."""
        if self._rec is not None:
            self._flush()
            self._rec.flush()
            if self._drain is not None:
                self._drain.sync()
            self._check_drain()

    def close(self, result: Result | None) -> None:
        """Finish the file (``result``) or delete it (``None``: the run failed). Idempotent."""
        if self._closed:
            return
        self._closed = True
        if self._rec is None:  # never opened, or open failed and cleaned up
            return
        try:
            if result is not None:
                self._write_final(result)
        except BaseException:
            self._end_stream()
            self._discard()
            raise
        failure = self._end_stream()
        if self._partial is None:  # a viewer only: no file of the run's group to keep or remove
            if failure is not None and result is not None:
                raise failure
            return
        if result is None or failure is not None:
            self._discard()
            if failure is not None and result is not None:
                raise failure
            return
        self._group.ready(self._partial)  # renamed once the run's other recordings are finished too

    def _write_final(self, result: Result) -> None:
        """What close still owes: the final state (if not written yet), the buffers, the status."""
        final = result.final_state
        series, swarm = self._iterations.owed(final)
        if series:
            self._append_series(final)
        if swarm:
            self._append_swarm(final)
        self._flush()
        status = schema.STATUS_INTERRUPTED if result.interrupted else schema.STATUS_COMPLETE
        self._log_status(status, result)
        self._send_fitted_blueprint(result)

    @property
    def _file_only(self) -> bool:
        return not (self.spawn or self.connect or self.given is not None)

    def _send_fitted_blueprint(self, result: Result) -> None:
        """The default blueprint again, its cost plot fitted to the run (unknown when it started).

        Made active only for a file alone (as a default only, a viewer opening the file picked
        either one, measured); with a live viewer it is the new default, and a layout the user
        has changed stays."""
        run = self._opened_run
        costs = [*self._feasible_costs, result.final_state.gbest_cost] if result.final_state.gbest_collision_free \
            else self._feasible_costs
        fitted = cost_range(costs, run.optimum.length)
        if fitted is not None or self._extra_names:
            blueprint = default_blueprint(run.scenario, run.optimum.length, fitted, extras=self._extra_names)
            self._rec.send_blueprint(blueprint, make_active=self._file_only, make_default=True)

    def _end_stream(self) -> RecordingError | None:
        """Flush and disconnect (Rerun writes the stream's end and footer); the file's error, if any."""
        rec, self._rec = self._rec, None
        failure = None
        try:
            rec.flush()
        except Exception as exc:  # noqa: BLE001 - a FileSink without the pipe: Rerun's own write error
            failure = RecordingError(f"cannot write recording {self.path}: {first_line(exc)}")
        if rec is not self.given:  # the caller's stream stays theirs, connected (e.g. to a notebook viewer)
            rec.disconnect()
        error = self._finish_drain()
        return write_failure(self.path, error) if error is not None else failure

    def __enter__(self) -> "RerunRecorder":
        return self

    def __exit__(self, *exc_info: Any) -> None:
        self.close(None)  # a no-op after plan() closed it; otherwise the run failed

    @property
    def _opened_run(self) -> RunInfo:
        if self._run is None:
            raise RecordingError("RerunRecorder used before open")
        return self._run

    # --- files -------------------------------------------------------------------

    def _create_partial(self) -> Path:
        """Create the temporary file now, so an unwritable place fails here with its name.

        Rerun's FileSink takes a path, truncates the file there and follows a symlink (measured,
        rerun-sdk 0.41): it is given the write end of a pipe psoviz copies into the file mkstemp
        has just created exclusively (:mod:`.drain`); without ``/proc/self/fd``, that file by
        its temporary name, never a name chosen in advance.
        """
        if self.path is None:
            raise RecordingError("RerunRecorder has no file to write")
        self._partial = PartialFile(self.path)
        self._group.join(self._partial)
        if pipe_available():
            self._drain = PipeDrain(self._partial.fd)
            return self._drain.writer_path
        return self._partial.writer_path

    def _check_drain(self) -> None:
        """Stop the run at the first failed write to the file (a full disk), in one line."""
        if self._drain is not None and self._drain.error is not None:
            raise write_failure(self.path, self._drain.error)

    def _finish_drain(self) -> OSError | None:
        drain, self._drain = self._drain, None
        return drain.finish() if drain is not None else None

    def _discard(self) -> None:
        self._group.failed(self._partial)

    # --- run status --------------------------------------------------------------

    def _log_status(self, status: str, result: Result | None) -> None:
        import rerun as rr

        run = self._opened_run
        s = run.scenario
        fields: dict[str, Any] = {
            "status": status,
            "scenario": s.name,
            "seed": int(run.seed),
            "particles": int(s.pso.particles),
            "waypoints": int(s.pso.waypoints),
            "record_every": int(self.record_every),
            "psoviz_version": run.versions.get("psoviz", ""),
            "optimizer": str(run.optimizer["name"]),
            "optimizer_settings": json.dumps(run.optimizer["settings"], sort_keys=True),
        }
        if run.optimum.reachable:
            fields["optimal_length"] = float(run.optimum.length)
        lines = [f"# {s.name}, seed {run.seed}: {status}",
                 f"- optimizer: {fields['optimizer']} {fields['optimizer_settings']}"]
        if result is None:
            lines.append("The run is in progress, or its process ended before closing the recording.")
        else:
            summary = result.to_dict(json_safe=False)
            fields.update(
                stop_reason=summary["stop_reason"],
                iterations=int(summary["iterations"]),
                iterations_recorded=int(self._iterations.whole),
                gbest_cost=float(summary["cost"]),
                gbest_length=float(summary["path_length"]),
                collision_free=bool(summary["collision_free"]),
            )
            lines += [
                f"- stop reason: {summary['stop_reason']} after {summary['iterations']} iterations "
                f"({self._iterations.whole} recorded)",
                f"- gbest cost {summary['cost']:.10g}, path length {summary['path_length']:.10g} "
                f"(optimum {summary['optimal_length']:.10g}, {summary['optimum_method']})",
                f"- collision-free: {'yes' if summary['collision_free'] else 'no'}",
            ]
            metrics = result.final_state.metrics
            lines.append("- final metrics: " + ", ".join(f"{k} {v:.6g}" for k, v in metrics.items()))
        self._rec.log(
            schema.RUN_STATUS,
            rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN),
            rr.AnyValues(**fields),
            static=True,
        )

    # --- per iteration -------------------------------------------------------------

    def _append_series(self, state: SwarmState) -> None:
        if self._series is None:
            self._series = _SeriesBlock(self.series_block_size, state.positions.shape[1])
        b, i = self._series, self._series.count
        b.iterations[i] = state.iteration
        metrics = state.metrics
        b.metrics[:, i] = [metrics.get(name, np.nan) for name in schema.METRIC_NAMES]
        b.gbest[i] = state.gbest_position
        b.leader[i] = state.gbest_index
        for name, value in state.extras.items():
            iterations, values = b.extras.setdefault(name, ([], []))
            iterations.append(state.iteration)
            values.append(value)
        b.count += 1
        self._iterations.saw(state.iteration, whole=False)
        if b.count == b.capacity:
            self._flush_series()

    def _append_swarm(self, state: SwarmState) -> None:
        cost = self._opened_run.cost
        paths = cost.paths(state.positions)
        if self._swarm is None:
            # a snapshot in the block: float32 waypoints, velocities and two (n, P, 2) paths, 6 (n,) values
            per_state = state.positions.size * 8 + paths.size * 8 + state.particles * 48
            capacity = min(self.block_size, max(1, SWARM_BLOCK_BYTES // per_state))
            self._swarm = _SwarmBlock(capacity, *state.positions.shape[:2], paths.shape[1])
        b, i = self._swarm, self._swarm.count
        if state.positions.shape != b.waypoints.shape[1:]:
            raise RecordingError(
                f"the swarm changed shape at iteration {state.iteration}: "
                f"{state.positions.shape} positions, {b.waypoints.shape[1:]} before"
            )
        b.iterations[i] = state.iteration
        b.waypoints[i] = state.positions
        b.paths[i] = paths
        b.pbest_paths[i] = cost.paths(state.pbest_positions)
        b.velocities[i] = state.velocities
        v = b.values
        v["cost"][i] = state.costs
        v["length"][i] = state.terms.length
        v["collision"][i] = state.terms.collision
        v["bounds"][i] = state.terms.bounds
        v["pbest_cost"][i] = state.pbest_costs
        v["collision_free"][i] = state.terms.collision_free
        b.count += 1
        self._iterations.saw_whole(state.iteration)
        if b.count == b.capacity:
            self._flush_swarm()

    def _reference_length(self) -> float:
        run = self._opened_run
        if run.optimum.reachable:
            return run.optimum.length
        return float(np.linalg.norm(np.subtract(run.scenario.goal, run.scenario.start)))

    def _flush(self) -> None:
        self._flush_swarm()
        self._flush_series()

    # Rerun keeps zero-copy views of the arrays it is given until it has encoded them, in
    # another thread: a block is never written again once sent, the next one is a new block.

    def _flush_series(self) -> None:
        import pyarrow as pa
        import rerun as rr

        rec, b = self._rec, self._series
        if b is not None and b.count:
            m = b.count
            run = self._opened_run
            time = [rr.TimeColumn(schema.TIMELINE, sequence=b.iterations[:m])]
            for row, name in enumerate(schema.METRIC_NAMES):
                rec.send_columns(schema.metric_path(name), time, rr.Scalars.columns(scalars=b.metrics[row, :m]))
            if run.optimum.reachable:
                rec.send_columns(schema.OPTIMAL_LENGTH_SERIES, time,
                                 rr.Scalars.columns(scalars=np.full(m, run.optimum.length)))
            gbest = run.cost.paths(b.gbest[:m])  # (m, P, 2)
            rec.send_columns(schema.GBEST_PATH, time, [
                *rr.LineStrips2D.columns(strips=_strips(gbest)),
                *rr.AnyValues.columns(particle=pa.array(b.leader[:m])),
            ])
            on_floor = np.zeros(gbest.shape[:2] + (3,), np.float32)
            on_floor[..., :2] = gbest
            rec.send_columns(schema.SCENE_GBEST, time, rr.LineStrips3D.columns(strips=_strips(on_floor)))
            self._flush_extras(b)
            self._series = _SeriesBlock(b.capacity, b.k)
        self._flush_events()

    def _flush_extras(self, block: _SeriesBlock) -> None:
        """The extras' time series (a user loop's own numbers), each styled once when first seen."""
        import rerun as rr

        for name, (iterations, values) in block.extras.items():
            path = schema.extra_path(name)
            if name not in self._extra_names:
                self._extra_names.append(name)
                self._rec.log(path, rr.SeriesLines(names=name.replace("_", " ")), static=True)
            time = [rr.TimeColumn(schema.TIMELINE, sequence=np.array(iterations, dtype=np.int64))]
            self._rec.send_columns(path, time, rr.Scalars.columns(scalars=np.array(values, dtype=float)))

    def _flush_swarm(self) -> None:
        import pyarrow as pa
        import rerun as rr

        rec, b = self._rec, self._swarm
        if b is None or not b.count:
            return
        m, n, k = b.count, b.n, b.k
        run = self._opened_run
        time = [rr.TimeColumn(schema.TIMELINE, sequence=b.iterations[:m])]
        per_particle, per_waypoint = np.full(m, n), np.full(m, n * k)
        paths = b.paths[:m].reshape(m * n, b.p, 2)
        values = {name: pa.array(b.values[name][:m].reshape(-1)) for name in schema.PARTICLE_VALUES}
        rec.send_columns(schema.SWARM_PATHS, time, [
            *rr.LineStrips2D.columns(strips=_strips(paths)).partition(per_particle),
            # pyarrow arrays: given numpy, AnyValues wraps every value in a Python list (slow)
            *rr.AnyValues.columns(**values).partition(per_particle),
        ])
        waypoints = b.waypoints[:m].reshape(-1, 2)
        rec.send_columns(schema.SWARM_WAYPOINTS, time,
                         rr.Points2D.columns(positions=waypoints).partition(per_waypoint))
        self._send_velocities(b, waypoints)
        rec.send_columns(schema.SWARM_PBEST, time, rr.LineStrips2D.columns(
            strips=_strips(b.pbest_paths[:m].reshape(m * n, b.p, 2))).partition(per_particle))
        scenario = run.scenario
        heights = cost_height(b.values["cost"][:m], self._reference_length(), max(scenario.width, scenario.height))
        lifted = np.empty(paths.shape[:2] + (3,), dtype=np.float32)
        lifted[..., :2] = paths
        lifted[..., 2] = heights.reshape(-1, 1)
        rec.send_columns(schema.SCENE_SWARM, time,
                         rr.LineStrips3D.columns(strips=_strips(lifted)).partition(per_particle))
        self._swarm = _SwarmBlock(b.capacity, n, k, b.p)

    def _send_velocities(self, b: _SwarmBlock, waypoints: np.ndarray) -> None:
        """The velocity arrows of the block's iterations whose velocities are known.

        A user loop that logs no velocities has NaN ones (psoviz.Recording): no arrows then, rather
        than zero-length ones that would say the swarm stood still.
        """
        import rerun as rr

        m, per_iteration = b.count, b.n * b.k
        known = np.isfinite(b.velocities[:m]).reshape(m, -1).all(axis=1)
        if not known.any():
            return
        rows = np.repeat(known, per_iteration)
        time = [rr.TimeColumn(schema.TIMELINE, sequence=b.iterations[:m][known])]
        self._rec.send_columns(schema.SWARM_VELOCITIES, time, rr.Arrows2D.columns(
            origins=waypoints[rows], vectors=b.velocities[:m].reshape(-1, 2)[rows],
        ).partition(np.full(int(known.sum()), per_iteration)))

    def _flush_events(self) -> None:
        import rerun as rr

        if not self._events:
            return
        iterations, texts, levels = zip(*self._events)
        self._rec.send_columns(
            schema.EVENTS,
            [rr.TimeColumn(schema.TIMELINE, sequence=np.array(iterations, dtype=np.int64))],
            rr.TextLog.columns(text=list(texts), level=list(levels)),
        )
        self._events = []
