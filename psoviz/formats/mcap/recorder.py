"""The MCAP recorder: a run's every iteration as exact float64 Protobuf messages.

Usage::

    from psoviz.formats.mcap.recorder import McapRecorder
    result = psoviz.plan(scenario, observers=[McapRecorder(Path("run.mcap"))])

Topics, message schemas and timestamps are data in :mod:`psoviz.formats.mcap.schema`
and documented in docs/recording-format.md. In short:

* psoviz's own messages (``/psoviz/run``, ``/psoviz/swarm``, ``/psoviz/gbest``,
  ``/psoviz/metrics``, ``/psoviz/summary``) use a Protobuf schema built at run
  time from :data:`~psoviz.formats.mcap.schema.PROTO_MESSAGES` and embedded in the
  file, so the ``mcap`` reader with ``mcap_protobuf``'s decoder reads it with no
  psoviz code. ``/psoviz/swarm`` is encoded by hand (packed doubles straight
  from numpy buffers, byte for byte what Protobuf writes), about 5x faster than
  filling Protobuf objects. The encoders are in :mod:`psoviz.formats.mcap.encode`.
* Foxglove messages for viewers: the waypoints as a ``foxglove.PointCloud``,
  the world and the global best's path as ``foxglove.SceneUpdate`` (drawn by
  Foxglove) and again as dotted point clouds (drawn by Rerun, which does not
  draw SceneUpdate), the swarm's paths, personal bests and velocities as
  SceneUpdate line lists, events as ``foxglove.Log``. The same channels are
  served live by :class:`psoviz.formats.live_foxglove.FoxgloveServer`.
* Log and publish time of iteration ``i`` are ``i`` seconds: never wall clock,
  so the same run writes the same bytes.
* The file is written under a unique temporary name (``NAME.XXXXXXXX.partial``,
  created exclusively) and renamed on close. A failed run
  (``close(None)``) leaves nothing; an interrupted one leaves a finished,
  readable file whose ``psoviz.run`` metadata says ``complete: false``.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO, Mapping

import numpy as np

from ...errors import InputError, RecordingError
from ...events import Event, EventKind
from ...interrupts import HeldInterrupts, signals_deferred
from ...outputs import PartialFile
from ..lifecycle import CommitGroup, RecordedIterations, write_failure
from . import schema as S
from .encode import Encoders, scene_particles

if TYPE_CHECKING:  # pragma: no cover
    from ...planner import Result, RunInfo
    from ...pso import SwarmState

__all__ = ["McapRecorder", "COMPRESSIONS", "DEFAULT_COMPRESSION", "CHUNK_SIZE"]

COMPRESSIONS = ("lz4", "zstd", "none")
DEFAULT_COMPRESSION = "lz4"  # measured against zstd: benchmarks/bench_recording.py, docs/recording-format.md
CHUNK_SIZE = 1 << 20  # bytes of uncompressed messages per chunk: what the writer holds in memory


_CODECS = {"lz4": lambda c: c.LZ4, "zstd": lambda c: c.ZSTD, "none": lambda c: c.NONE}  # mcap imported lazily


def _open_output(fd: int) -> BinaryIO:
    """The seam tests use to simulate a full disk."""
    return open(fd, "wb")


class McapRecorder:
    """Records a run to an MCAP file; an observer for :func:`psoviz.plan`.

    ``record_every`` thins the per-particle topics (``/psoviz/swarm`` and
    ``/psoviz/swarm/points``) to every Nth iteration; the first and the last
    iteration are always written. The small per-iteration topics (global best,
    metrics, events) are written for every iteration. ``group`` renames this file together with
    the run's other recordings (:class:`~psoviz.formats.lifecycle.CommitGroup`). ``metadata``: more
    Metadata records (name -> string values) written at close after ``psoviz.run``.
    Each recorded iteration carries ``/psoviz/state`` (:mod:`~psoviz.formats.mcap.state`), with the
    generator's state from ``RunInfo.generator_state`` (empty when the run gives none).
    """

    def __init__(
        self, path: str | os.PathLike[str], *, record_every: int = 1, compression: str = DEFAULT_COMPRESSION,
        group: CommitGroup | None = None, metadata: Mapping[str, Mapping[str, str]] | None = None,
    ):
        self._iterations = RecordedIterations(record_every)
        if compression not in COMPRESSIONS:
            raise InputError(f"compression: expected one of {', '.join(COMPRESSIONS)}, got {compression!r}")
        self.compression = compression
        self.path = Path(path)
        self.partial: Path | None = None  # the temporary file, once open() has created it
        self._partial: PartialFile | None = None
        self.record_every = record_every
        self._file: BinaryIO | None = None
        self._writer: Any = None
        self._enc: Encoders | None = None
        self._channels: dict[str, int] = {}
        self._closed = False
        self._last_leader: tuple[int, float] | None = None  # (gbest index, gbest cost) last drawn
        self._gbest_path: Any = None  # its route: a personal best moves only when its cost falls
        self._cost: Any = None
        self._pbest_costs: Any = None  # the personal bests' costs when their scene was last written
        self._interrupts = HeldInterrupts()
        self._group = group if group is not None else CommitGroup()
        self._metadata = {name: dict(values) for name, values in (metadata or {}).items()}
        self._generator_state: Any = None  # RunInfo.generator_state: the generator's state now
        self._generator: Any = None  # its state after the iteration last written

    # --- the observer protocol ---------------------------------------------------

    def open(self, run: RunInfo) -> None:
        enc = Encoders.load()
        from mcap.exceptions import UnsupportedCompressionError
        from mcap.writer import CompressionType, Writer

        self._partial = PartialFile(self.path)
        self._group.join(self._partial)
        self.partial = self._partial.temp
        try:
            self._file = _open_output(self._partial.release_fd())
        except OSError as exc:
            self._abort()
            raise RecordingError(f"cannot write recording {self.path}: {_reason(exc)}") from None
        self._enc = enc
        self._cost = run.cost
        self._generator_state = getattr(run, "generator_state", None)
        self._extent = max(run.scenario.width, run.scenario.height)
        self._thickness = self._extent * 0.006
        try:
            with signals_deferred():
                writer = Writer(
                    self._file,
                    chunk_size=CHUNK_SIZE,
                    compression=_CODECS[self.compression](CompressionType),
                    enable_crcs=True,  # chunk and summary CRCs; readers check them
                    enable_data_crcs=False,  # the chunks' CRCs already cover every message
                )
                writer.start(profile=S.MCAP_PROFILE, library=S.MCAP_LIBRARY)
                schema_ids: dict[str, int] = {}
                for topic, type_name in S.MCAP_TOPICS.items():
                    if type_name not in schema_ids:
                        schema_ids[type_name] = writer.register_schema(
                            name=type_name, encoding="protobuf", data=enc.schema_data(type_name)
                        )
                    self._channels[topic] = writer.register_channel(
                        topic=topic, message_encoding="protobuf", schema_id=schema_ids[type_name]
                    )
                self._writer = writer
                self._add(S.TOPIC_RUN, 0, enc.run(run, self.record_every))
                self._add(S.TOPIC_SCENE_WORLD, 0, enc.world(run))
                self._add(S.TOPIC_SCENE_WORLD_POINTS, 0, enc.world_points(run))
            self._interrupts.install()  # after the block above has put the previous handlers back
        except OSError as exc:
            self._abort()
            raise write_failure(self.path, exc) from None
        except UnsupportedCompressionError:
            self._abort()
            package = "zstandard" if self.compression == "zstd" else "lz4"
            raise RecordingError(f"MCAP {self.compression} compression needs the package {package}") from None
        except BaseException:
            self._abort()
            raise

    def write(self, state: SwarmState) -> None:
        # Every iteration, not only recorded ones: any may turn out the last (an interruption), whose
        # state is written at close, when the generator may already be partway through the next step.
        self._generator = self._generator_state() if self._generator_state is not None else None
        self._write(state, whole=self._iterations.is_whole(state))

    def _write(self, state: SwarmState, whole: bool) -> None:
        """One iteration's messages; ``whole`` adds the per-particle topics."""
        enc = self._enc
        if self._writer is None or enc is None:
            raise RecordingError(f"recording {self.path} is not open")
        i = state.iteration
        messages = []
        if whole:
            messages.append((S.TOPIC_SWARM, enc.swarm_parts(state)))
            messages.append((S.TOPIC_STATE, enc.state(state, self._generator)))
            messages.append((S.TOPIC_POINTS, enc.points_parts(state)))
            messages.extend(self._scenes(state))
        leader = (state.gbest_index, state.gbest_cost)
        changed = leader != self._last_leader
        if changed:
            self._gbest_path = self._cost.route(state.gbest_position)
        path = self._gbest_path
        messages.append((S.TOPIC_GBEST, enc.gbest(state, path)))
        messages.append((S.TOPIC_METRICS, enc.metrics(state)))
        if changed:
            messages.append((S.TOPIC_SCENE_GBEST, enc.gbest_scene(i, path, self._thickness)))
            messages.append((S.TOPIC_SCENE_GBEST_POINTS, enc.gbest_points(i, path, self._extent)))
        for event in state.events:
            messages.append((S.TOPIC_EVENTS, enc.log(i, event)))
        # Bookkeeping first: a Ctrl-C held during the commit is raised once it is written.
        self._iterations.saw(i, whole)
        self._last_leader = leader
        self._commit(i, messages)

    def _scenes(self, state: SwarmState) -> list[tuple[str, Any]]:
        """The swarm's SceneUpdates; the personal bests only when one of them improved since the last
        (they stay put for many iterations late in a run: about a third of the file otherwise)."""
        costs = state.pbest_costs[scene_particles(state.particles)]  # of the particles drawn
        moved = self._pbest_costs is None or not np.array_equal(costs, self._pbest_costs)
        self._pbest_costs = np.array(costs, copy=True)
        return self._enc.swarm_scenes(state, self._cost, self._thickness * 0.5, pbests=moved)

    def close(self, result: Result | None) -> None:
        if self._closed:
            return
        self._closed = True
        self._interrupts.uninstall()
        if self._writer is None:
            self._abort()
            return
        if result is None:
            self._abort()
            return
        try:
            with signals_deferred():  # a Ctrl-C now is delivered after the file is finished
                self._finish(result)
        except RecordingError:
            self._abort()
            raise
        except OSError as exc:
            self._abort()
            raise write_failure(self.path, exc) from None
        except BaseException:
            self._abort()
            raise
        finally:
            self._writer = None

    def _write_owed(self, final: SwarmState) -> None:
        """The run's last state, as much of it as is not written yet (a thinned or interrupted run's)."""
        enc, i = self._enc, final.iteration
        small, swarm = self._iterations.owed(final)
        if small:
            self._generator = self._generator_state() if self._generator_state is not None else None
            self._write(final, whole=True)
        elif swarm:
            self._iterations.saw_whole(i)
            self._commit(i, [(S.TOPIC_SWARM, enc.swarm_parts(final)),
                             (S.TOPIC_STATE, enc.state(final, self._generator)),
                             (S.TOPIC_POINTS, enc.points_parts(final)),
                             *self._scenes(final)])

    def _finish(self, result: Result) -> None:
        """The last state (if not written yet), the summary, the metadata; then rename."""
        enc, writer = self._enc, self._writer
        if enc is None or writer is None:
            raise RecordingError(f"recording {self.path} is not open")
        final = result.final_state
        i = final.iteration
        self._write_owed(final)
        closing = closing_event(result)
        self._add(S.TOPIC_SUMMARY, i, enc.summary(result, self._iterations.whole))
        self._add(S.TOPIC_EVENTS, i, enc.log(i, closing))
        writer.add_metadata(S.MCAP_RUN_METADATA, _run_metadata(result, self._iterations.whole))
        for name, values in self._metadata.items():  # e.g. psoviz.resume: where a resumed run came from
            writer.add_metadata(name, dict(sorted(values.items())))
        writer.finish()
        self._file.flush()
        self._file.close()
        self._file = None
        self._group.ready(self._partial)  # renamed once the run's other recordings are finished too

    def __enter__(self) -> "McapRecorder":
        return self

    def __exit__(self, *exc: object) -> None:
        if not self._closed:
            self.close(None)

    # --- internals ----------------------------------------------------------------

    def _add(self, topic: str, iteration: int, data: Any) -> None:
        """Append one message: bytes, or a list of buffers that make it up, in order."""
        t = iteration * S.MCAP_NS_PER_ITERATION
        payload = data if isinstance(data, bytes) else b"".join(data)
        self._writer.add_message(self._channels[topic], t, payload, t, iteration)

    def _commit(self, iteration: int, messages: list[tuple[str, Any]]) -> None:
        """Add one iteration's messages, with Ctrl-C held off so no record is left half-written."""
        interrupts = self._interrupts
        interrupts.holding = True
        try:
            for topic, data in messages:
                self._add(topic, iteration, data)
        except OSError as exc:
            raise write_failure(self.path, exc) from None
        finally:
            interrupts.release()

    def _abort(self) -> None:
        """Drop the partial file; leave nothing under either name."""
        self._interrupts.uninstall()
        self._writer = None
        if self._file is not None:
            with contextlib.suppress(OSError):
                self._file.close()
            self._file = None
        if self._partial is not None:
            self._group.failed(self._partial)


def closing_event(result: Result) -> Event:
    """The event a recording ends with: complete, or interrupted (and so incomplete)."""
    if result.interrupted:
        return Event(EventKind.RUN_INTERRUPTED,
                     f"run interrupted at iteration {result.iterations}: the recording is incomplete")
    return Event(EventKind.RUN_COMPLETE, f"run complete: {result.stop_reason} after {result.iterations} "
                 f"iterations, path length {result.path_length:.6g}")


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _number(x: float) -> str:
    return repr(float(x))


def _run_metadata(result: Result, swarm_messages: int) -> dict[str, str]:
    summary = result.to_dict(json_safe=False)
    data = {
        "format_version": str(S.MCAP_FORMAT_VERSION),
        "complete": "false" if result.interrupted else "true",
        "interrupted": "true" if result.interrupted else "false",
        "stop_reason": summary["stop_reason"],
        "iterations": str(summary["iterations"]),
        "swarm_messages": str(swarm_messages),
        "scenario": summary["scenario"],
        "seed": str(summary["seed"]),
        "particles": str(summary["particles"]),
        "waypoints": str(summary["waypoints"]),
        "gbest_cost": _number(summary["cost"]),
        "path_length": _number(summary["path_length"]),
        "collision_free": "true" if summary["collision_free"] else "false",
        "psoviz_version": summary["versions"]["psoviz"],
        "optimizer": summary["optimizer"]["name"],
    }
    return dict(sorted(data.items()))
