"""MCAP message encoders: psoviz's Protobuf schema and the bytes of every message.

:class:`Encoders` builds psoviz's message classes from
:data:`~psoviz.formats.mcap.schema.PROTO_MESSAGES` and the Foxglove messages for
viewers; the hot messages (``/psoviz/swarm``, the waypoint clouds, the global
best's SceneUpdate) are encoded by hand, byte for byte what Protobuf writes.
:class:`~psoviz.formats.mcap.recorder.McapRecorder` writes what they return.
mcap, protobuf and the Foxglove schemas are imported on first use.
"""

from __future__ import annotations

import functools
import json
import struct
from typing import TYPE_CHECKING, Any

import numpy as np

from ...errors import RecordingError
from ...events import Event
from . import schema as S

if TYPE_CHECKING:  # pragma: no cover
    from ...planner import Result, RunInfo
    from ...pso import SwarmState

__all__ = ["Encoders", "psoviz_file_descriptor", "scene_particles"]

_PROTO_TYPES = {"double": 1, "uint64": 4, "int32": 5, "bool": 8, "string": 9, "uint32": 13}
_LABEL_OPTIONAL, _LABEL_REPEATED, _TYPE_MESSAGE = 1, 3, 11
# Waypoint colours, the RGBA bytes read as one little-endian uint32: the particle's current
# path is collision-free, collides, or it holds the global best.
_FREE_RGBA = np.frombuffer(bytes([90, 190, 255, 255]), "<u4")[0]
_COLLIDING_RGBA = np.frombuffer(bytes([214, 39, 40, 255]), "<u4")[0]
_GBEST_RGBA = np.frombuffer(bytes([255, 200, 0, 255]), "<u4")[0]
_BORDER_RGBA = np.frombuffer(bytes([150, 150, 150, 255]), "<u4")[0]
_OBSTACLE_RGBA = np.frombuffer(bytes([190, 80, 60, 255]), "<u4")[0]
_OPTIMUM_RGBA = np.frombuffer(bytes([60, 200, 90, 255]), "<u4")[0]
_START_RGBA = np.frombuffer(bytes([255, 255, 255, 255]), "<u4")[0]
_GOAL_RGBA = np.frombuffer(bytes([255, 255, 255, 255]), "<u4")[0]
_GBEST_LINE_RGBA = (1.0, 0.85, 0.1, 1.0)  # the global best's LINE_STRIP in the SceneUpdate
# The swarm's SceneUpdate lines (Foxglove): as the waypoint colours, paler for personal bests.
_FREE_LINE_RGBA = (0.35, 0.75, 1.0, 0.6)
_COLLIDING_LINE_RGBA = (0.84, 0.15, 0.16, 0.6)
_PBEST_LINE_RGBA = (0.7, 0.7, 0.7, 0.35)
_VELOCITY_LINE_RGBA = (0.6, 1.0, 0.6, 0.8)


@functools.lru_cache(maxsize=4096)  # keys, lengths and iteration numbers repeat
def _varint(value: int) -> bytes:
    out = bytearray()
    while True:
        low = value & 0x7F
        value >>= 7
        if value:
            out.append(low | 0x80)
        else:
            out.append(low)
            return bytes(out)


def _key(field: int, wire_type: int) -> bytes:
    return _varint(field << 3 | wire_type)


_ZERO_DOUBLE = bytes(8)


def _double(field: int, value: float) -> bytes:
    """A proto3 ``double``: absent when its bits are all zero (0.0; -0.0 is written), as Protobuf does."""
    data = struct.pack("<d", value)
    return b"" if data == _ZERO_DOUBLE else _key(field, 1) + data


def _packed_doubles(field: int, array: np.ndarray) -> tuple[bytes, memoryview]:
    """A packed ``repeated double``: key, byte length, then the array's own buffer (no copy)."""
    data = memoryview(np.ascontiguousarray(array, dtype="<f8")).cast("B")
    return (_key(field, 2) + _varint(data.nbytes), data) if data.nbytes else (b"", data)


def _uint(field: int, value: int) -> bytes:
    return _key(field, 0) + _varint(int(value)) if value else b""


def _length_delimited(field: int, data: bytes) -> bytes:
    return _key(field, 2) + _varint(len(data)) + data


def _string(field: int, text: str) -> bytes:
    """A proto3 ``string``: absent when empty, as Protobuf does."""
    return _length_delimited(field, text.encode("utf-8")) if text else b""


def _packed_varints(field: int, values: np.ndarray) -> bytes:
    """A packed ``repeated bool`` or ``uint32``: each value's varint, built in numpy passes (7 bits a byte)."""
    v = np.asarray(values).astype(np.uint64).ravel()
    if not v.size:
        return b""
    if int(v.max()) < 0x80:  # bools, small indices: one byte a value
        data = v.astype(np.uint8).tobytes()
    else:
        sizes = np.ones(v.size, np.int64)
        for k in range(1, 10):
            sizes += v >= np.uint64(1) << np.uint64(7 * k)
        out = np.empty(int(sizes.sum()), np.uint8)
        first = np.cumsum(sizes) - sizes
        for k in range(int(sizes.max())):
            has = sizes > k
            low = ((v[has] >> np.uint64(7 * k)) & np.uint64(0x7F)).astype(np.uint8)
            out[first[has] + k] = low | np.where(sizes[has] > k + 1, 0x80, 0).astype(np.uint8)
        data = out.tobytes()
    return _key(field, 2) + _varint(len(data)) + data


class Encoders:
    """Message classes and builders; created once per process on first use (lazy heavy imports)."""

    _loaded: "Encoders | None" = None

    @classmethod
    def load(cls) -> "Encoders":
        if cls._loaded is None:
            cls._loaded = cls()
        return cls._loaded

    def __init__(self) -> None:
        try:
            import mcap.writer  # noqa: F401
            from foxglove_schemas_protobuf.Log_pb2 import Log
            from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
            from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
            from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
            from google.protobuf.timestamp_pb2 import Timestamp
        except ImportError as exc:
            raise RecordingError(
                f"MCAP recording needs the packages mcap, protobuf and foxglove-schemas-protobuf "
                f"({exc.name} is missing)"
            ) from None
        from foxglove_schemas_protobuf import (
            Color_pb2, CubePrimitive_pb2, LinePrimitive_pb2, PackedElementField_pb2, Point3_pb2,
            SceneEntity_pb2, SpherePrimitive_pb2,
        )

        self.fg = {
            "Color": Color_pb2.Color, "CubePrimitive": CubePrimitive_pb2.CubePrimitive,
            "LinePrimitive": LinePrimitive_pb2.LinePrimitive, "Point3": Point3_pb2.Point3,
            "SceneEntity": SceneEntity_pb2.SceneEntity, "SpherePrimitive": SpherePrimitive_pb2.SpherePrimitive,
            "PackedElementField": PackedElementField_pb2.PackedElementField,
            "Log": Log, "PointCloud": PointCloud, "SceneUpdate": SceneUpdate, "Timestamp": Timestamp,
        }
        proto = psoviz_file_descriptor(descriptor_pb2)
        pool = descriptor_pool.DescriptorPool()
        pool.Add(proto)
        self.ps = {
            name: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"{S.PROTO_PACKAGE}.{name}"))
            for name in S.PROTO_MESSAGES
        }
        psoviz_set = descriptor_pb2.FileDescriptorSet()
        psoviz_set.file.append(proto)
        self._schemas = {f"{S.PROTO_PACKAGE}.{name}": psoviz_set.SerializeToString() for name in S.PROTO_MESSAGES}
        for cls in (Log, PointCloud, SceneUpdate):
            self._schemas[cls.DESCRIPTOR.full_name] = _file_descriptor_set(cls, descriptor_pb2).SerializeToString()
        self._metric_names = [f[0] for f in S.PROTO_MESSAGES["Metrics"] if f[0] not in ("iteration", "other")]
        # Waypoints for viewers: float32 (what viewers draw; the exact float64 positions are in
        # /psoviz/swarm), z = 0 (Rerun needs a z field), colour as four UINT8 fields (the layout both
        # Foxglove and Rerun turn into point colours), and the cost and particle index to colour by.
        float32, uint32, uint8 = 7, 5, 1  # foxglove.PackedElementField.NumericType
        fields = [
            ("x", 0, float32), ("y", 4, float32), ("z", 8, float32), ("cost", 12, float32),
            ("particle", 16, uint32), ("red", 20, uint8), ("green", 21, uint8), ("blue", 22, uint8), ("alpha", 23, uint8),
        ]
        constant = PointCloud(frame_id=S.SCENE_FRAME, point_stride=24)
        # pose.position present though zero: proto3 drops an unset submessage, and Rerun's MCAP
        # converter then writes rows its own verifier rejects ("Expected non-nullable data").
        constant.pose.position.SetInParent()
        constant.pose.orientation.w = 1.0
        constant.fields.extend(self.fg["PackedElementField"](name=n, offset=o, type=t) for n, o, t in fields)
        self._cloud_constant = constant.SerializeToString()
        # The parts of the gbest SceneUpdate that never change (see gbest_scene).
        self._gbest_line_pose = _length_delimited(2, _length_delimited(2, _double(4, 1.0)))  # orientation w = 1
        rgba = b"".join(_double(field, c) for field, c in enumerate(_GBEST_LINE_RGBA, 1))  # Color r, g, b, a
        self._gbest_line_color = _length_delimited(6, rgba)
        self._gbest_entity_ids = _length_delimited(2, S.SCENE_FRAME.encode()) + _length_delimited(3, b"gbest/path")

    def schema_data(self, type_name: str) -> bytes:
        return self._schemas[type_name]

    # psoviz messages

    def run(self, run: RunInfo, record_every: int) -> bytes:
        s = run.scenario
        from ...cost import CostTerms

        message = self.ps["Run"](
            format_version=S.MCAP_FORMAT_VERSION,
            scenario_name=s.name,
            scenario_json=json.dumps(s.to_dict(), sort_keys=True),
            seed=run.seed,
            psoviz_version=run.versions.get("psoviz", ""),
            numpy_version=run.versions.get("numpy", ""),
            python_version=run.versions.get("python", ""),
            mode=s.pso.mode,
            particles=s.pso.particles,
            waypoints=s.pso.waypoints,
            iteration_limit=s.pso.iterations,
            record_every=record_every,
            width=s.width,
            height=s.height,
            start=list(s.start),
            goal=list(s.goal),
            clearance=s.clearance,
            obstacles=s.obstacle_bounds(inflated=False).ravel().tolist(),
            optimum_path=np.asarray(run.optimum.path, float).ravel().tolist(),
            optimum_length=float(run.optimum.length),
            optimum_method=str(run.optimum.method),
            cost_terms=list(CostTerms.names()),
            optimizer=str(run.optimizer["name"]),
            optimizer_settings_json=json.dumps(run.optimizer["settings"], sort_keys=True),
        )
        return message.SerializeToString()

    def swarm(self, state: SwarmState) -> bytes:
        """psoviz.Swarm, encoded by hand: the same bytes Protobuf writes, without copying into objects."""
        return b"".join(self.swarm_parts(state))

    def swarm_parts(self, state: SwarmState) -> list[Any]:
        """:meth:`swarm` as the buffers to write one after the other (the arrays are not copied)."""
        n, k = state.positions.shape[:2]
        parts: list[Any] = [_uint(1, state.iteration) + _uint(2, n) + _uint(3, k)]
        for field, array in ((4, state.positions), (5, state.velocities), (6, state.costs)):
            parts.extend(_packed_doubles(field, array))
        for name, values in state.terms.as_dict().items():
            term = b"".join((_length_delimited(1, name.encode("utf-8")), *_packed_doubles(2, values)))
            parts.append(_length_delimited(7, term))
        for field, array in ((8, state.pbest_positions), (9, state.pbest_costs), (10, state.pbest_lengths)):
            parts.extend(_packed_doubles(field, array))
        return parts

    def state(self, state: SwarmState, generator: dict[str, Any] | None) -> bytes:
        """psoviz.State (see :mod:`~psoviz.formats.mcap.state`), encoded by hand: the bytes Protobuf writes.

        ``generator``: numpy's ``bit_generator.state`` after ``state`` (None: unknown, written as "").
        By hand, as the swarm: filling the message's lists cost 160 us at 1,000 particles.
        """
        events = b"".join(
            _length_delimited(6, _string(1, getattr(getattr(event, "kind", None), "name", "")) + _string(2, str(event)))
            for event in state.events)
        return b"".join((
            _uint(1, state.iteration),
            _string(2, json.dumps(generator, sort_keys=True) if generator is not None else ""),
            _packed_varints(3, state.terms.collision_free),
            _packed_varints(4, state.pbest_collision_free),
            _packed_varints(5, state.subswarm if state.subswarm is not None else ()),  # none: no islands
            events,
            _string(7, state.stop_reason or ""),
        ))

    def gbest(self, state: SwarmState, path: np.ndarray) -> bytes:
        tau = state.gbest_index
        return self.ps["GlobalBest"](
            iteration=state.iteration, index=tau,
            position=state.gbest_position.ravel().tolist(),
            cost=state.gbest_cost, length=state.gbest_length, rho=float(state.rho),
            path=np.asarray(path, float).ravel().tolist(),
            collision_free=state.gbest_collision_free,
            inertia=float(state.inertia), successes=state.successes, failures=state.failures, stall=state.stall,
            refinements=state.refinements,
        ).SerializeToString()

    def metrics(self, state: SwarmState) -> bytes:
        values = state.metrics
        message = self.ps["Metrics"](iteration=state.iteration, **{k: float(values[k]) for k in self._metric_names if k in values})
        for name in sorted(set(values) - set(self._metric_names)):
            message.other.add(name=name, value=float(values[name]))
        return message.SerializeToString()

    def summary(self, result: Result, swarm_messages: int) -> bytes:
        summary = result.to_dict(json_safe=False)
        first = summary["first_feasible_iteration"]
        return self.ps["Summary"](
            iteration=result.final_state.iteration,
            complete=not result.interrupted,
            stop_reason=summary["stop_reason"],
            path=np.asarray(summary["path"], float).ravel().tolist(),
            **{name: float(summary[name]) for name in (
                "cost", "path_length", "collision_length", "out_of_bounds_length", "smoothness", "clearance",
                "optimal_length", "gap_percent")},
            collision_free=bool(summary["collision_free"]),
            first_feasible_iteration=-1 if first is None else int(first),
            swarm_messages=swarm_messages,
        ).SerializeToString()

    # Foxglove messages

    def _time(self, message: Any, iteration: int) -> None:
        seconds, nanos = divmod(iteration * S.MCAP_NS_PER_ITERATION, 1_000_000_000)
        message.timestamp.seconds = seconds
        message.timestamp.nanos = nanos

    def log(self, iteration: int, event: Event) -> bytes:
        Log = self.fg["Log"]
        # Foxglove's Log levels are spelled as psoviz's (DEBUG, INFO, WARNING).
        message = Log(level=getattr(Log, event.level.name), message=str(event), name="psoviz")
        self._time(message, iteration)
        return message.SerializeToString()

    def points(self, state: SwarmState) -> bytes:
        return b"".join(self.points_parts(state))

    def points_parts(self, state: SwarmState) -> list[Any]:
        """The waypoints as a foxglove.PointCloud, as buffers to write one after the other."""
        n, k = state.positions.shape[:2]
        words = np.empty((n, k, 6), dtype="<u4")  # one 24-byte point per waypoint, broadcast per particle
        floats = words.view("<f4")
        floats[..., :2] = state.positions
        floats[..., 2] = 0.0
        floats[..., 3] = state.costs[:, None]
        words[..., 4] = np.arange(n, dtype="<u4")[:, None]
        colours = np.where(state.terms.collision_free, _FREE_RGBA, _COLLIDING_RGBA)
        colours[state.gbest_index] = _GBEST_RGBA
        words[..., 5] = colours[:, None]
        return self._cloud_parts(state.iteration, words)

    def _cloud_message(self, iteration: int, words: np.ndarray) -> bytes:
        return b"".join(self._cloud_parts(iteration, words))

    def _cloud_parts(self, iteration: int, words: np.ndarray) -> list[Any]:
        """A foxglove.PointCloud from rows of six 4-byte words laid out as the point fields.

        Encoded as Protobuf orders the fields: the timestamp (1), the fields that never change
        (2-5, serialized once), then ``data`` (6) straight from the array's buffer (``words``
        belongs to the message: nobody else writes it).
        """
        seconds, nanos = divmod(iteration * S.MCAP_NS_PER_ITERATION, 1_000_000_000)
        stamp = _length_delimited(1, _uint(1, seconds) + _uint(2, nanos))  # google.protobuf.Timestamp
        head = stamp + self._cloud_constant
        data = memoryview(np.ascontiguousarray(words)).cast("B")
        return [head, _key(6, 2) + _varint(data.nbytes), data] if data.nbytes else [head]

    def _dots_message(self, iteration: int, lines: list[tuple[np.ndarray, Any]], step: float) -> bytes:
        """Polylines drawn as dots ``step`` apart, one colour each, as a foxglove.PointCloud."""
        dots = [(_dotted(corners, step), rgba) for corners, rgba in lines]
        words = np.zeros((sum(len(d) for d, _ in dots), 6), dtype="<u4")
        floats = words.view("<f4")
        floats[:, :2] = np.concatenate([d for d, _ in dots])
        floats[:, 3] = np.nan  # no cost; particle 0
        words[:, 5] = np.concatenate([np.full(len(d), rgba, dtype="<u4") for d, rgba in dots])
        return self._cloud_message(iteration, words)

    def world_points(self, run: RunInfo) -> bytes:
        """The world for viewers that do not draw SceneUpdate (Rerun): border, obstacle outlines
        and the optimal path as dotted lines, start and goal as small crosses. Once, at t=0."""
        s = run.scenario
        step = max(s.width, s.height) / 250
        lines = [(_box(0.0, 0.0, s.width, s.height), _BORDER_RGBA)]
        lines += [(_box(*rect), _OBSTACLE_RGBA) for rect in s.obstacle_bounds(inflated=False)]
        if run.optimum.reachable:
            lines.append((np.asarray(run.optimum.path, float), _OPTIMUM_RGBA))
        arm = step * 4
        for (x, y), rgba in ((s.start, _START_RGBA), (s.goal, _GOAL_RGBA)):
            lines += [(np.array([[x - arm, y], [x + arm, y]]), rgba), (np.array([[x, y - arm], [x, y + arm]]), rgba)]
        return self._dots_message(0, lines, step)

    def gbest_points(self, iteration: int, path: np.ndarray, extent: float) -> bytes:
        """The global best's path as dots (for Rerun), whenever it changes."""
        return self._dots_message(iteration, [(np.asarray(path, float), _GBEST_RGBA)], extent / 120)

    def _entity(self, entity_id: str, iteration: int) -> Any:
        entity = self.fg["SceneEntity"](frame_id=S.SCENE_FRAME, id=entity_id)
        self._time(entity, iteration)
        return entity

    def _line(self, points: np.ndarray, rgba: tuple[float, float, float, float], thickness: float, loop: bool = False) -> Any:
        fg = self.fg
        line = fg["LinePrimitive"](type=fg["LinePrimitive"].LINE_LOOP if loop else fg["LinePrimitive"].LINE_STRIP, thickness=thickness, color=fg["Color"](r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]))
        line.pose.orientation.w = 1.0
        line.points.extend(fg["Point3"](x=float(x), y=float(y), z=0.0) for x, y in np.asarray(points, float))
        return line

    def world(self, run: RunInfo) -> bytes:
        """The static scene: border, obstacles (and their inflation), start, goal, optimal path."""
        fg, s = self.fg, run.scenario
        extent = max(s.width, s.height)
        thin = extent * 0.004
        update = fg["SceneUpdate"]()
        border = self._entity("world/border", 0)
        border.lines.append(self._line(np.array([[0, 0], [s.width, 0], [s.width, s.height], [0, s.height]], float), (0.6, 0.6, 0.6, 1.0), thin, loop=True))
        update.entities.append(border)
        slab = extent * 0.02
        for entity_id, rects, rgba in (
            ("world/obstacles", s.obstacle_bounds(inflated=False), (0.75, 0.2, 0.2, 0.8)),
            ("world/clearance", s.obstacle_bounds(inflated=True) if s.clearance else np.zeros((0, 4)), (0.9, 0.5, 0.5, 0.25)),
        ):
            if not len(rects):
                continue
            entity = self._entity(entity_id, 0)
            for xmin, ymin, xmax, ymax in rects:
                cube = fg["CubePrimitive"](color=fg["Color"](r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]))
                cube.pose.position.x, cube.pose.position.y, cube.pose.position.z = (xmin + xmax) / 2, (ymin + ymax) / 2, -slab / 2
                cube.pose.orientation.w = 1.0
                cube.size.x, cube.size.y, cube.size.z = xmax - xmin, ymax - ymin, slab
                entity.cubes.append(cube)
            update.entities.append(entity)
        for entity_id, point, rgba in (("world/start", s.start, (0.2, 0.7, 0.2, 1.0)), ("world/goal", s.goal, (0.9, 0.6, 0.1, 1.0))):
            entity = self._entity(entity_id, 0)
            sphere = fg["SpherePrimitive"](color=fg["Color"](r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]))
            sphere.pose.position.x, sphere.pose.position.y = point
            sphere.pose.orientation.w = 1.0
            sphere.size.x = sphere.size.y = sphere.size.z = extent * 0.03
            entity.spheres.append(sphere)
            update.entities.append(entity)
        if run.optimum.reachable:
            entity = self._entity("world/optimum", 0)
            entity.lines.append(self._line(run.optimum.path, (0.24, 0.78, 0.35, 0.9), thin * 1.5))
            update.entities.append(entity)
        return update.SerializeToString()

    def gbest_scene(self, iteration: int, path: np.ndarray, thickness: float) -> bytes:
        """foxglove.SceneUpdate with the entity ``gbest/path``, encoded by hand (written whenever
        the global best changes): the bytes Protobuf writes for :meth:`_line` in :meth:`_entity`."""
        seconds, nanos = divmod(iteration * S.MCAP_NS_PER_ITERATION, 1_000_000_000)
        points = b"".join(
            _length_delimited(5, _double(1, x) + _double(2, y)) for x, y in np.asarray(path, float).tolist()
        )
        line = self._gbest_line_pose + _double(3, thickness) + points + self._gbest_line_color  # LINE_STRIP (0): no type
        entity = (
            _length_delimited(1, _uint(1, seconds) + _uint(2, nanos))  # google.protobuf.Timestamp
            + self._gbest_entity_ids + _length_delimited(11, line)
        )
        return _length_delimited(2, entity)


    def polylines_scene(self, iteration: int, entity_id: str, groups: list[tuple[np.ndarray, tuple[float, ...]]],
                        thickness: float) -> bytes:
        """A foxglove.SceneUpdate of one entity whose lines are ``groups`` of polylines ``(m, P, 2)``, one
        colour per group, each group one LINE_LIST over shared vertices (``indices``), encoded by hand.

        One LinePrimitive per group rather than one per particle: a message is ~20 bytes per
        vertex and 8 per segment, and building 100 x 300 Protobuf objects per iteration in
        Python would cost seconds (docs/recording-format.md has the measurements).
        """
        seconds, nanos = divmod(iteration * S.MCAP_NS_PER_ITERATION, 1_000_000_000)
        lines = []
        for polylines, rgba in groups:
            if not len(polylines):
                continue
            m, p = polylines.shape[:2]
            rgba_bytes = b"".join(_double(field, c) for field, c in enumerate(rgba, 1))
            head = _uint(1, 2) + self._gbest_line_pose + _double(3, thickness)  # type LINE_LIST (2)
            lines.append(_length_delimited(11, head + _points3(polylines.reshape(m * p, 2))
                                           + _length_delimited(6, rgba_bytes) + _segment_indices(m, p)))
        entity = (
            _length_delimited(1, _uint(1, seconds) + _uint(2, nanos))
            + _length_delimited(2, S.SCENE_FRAME.encode()) + _length_delimited(3, entity_id.encode())
            + b"".join(lines)
        )
        return _length_delimited(2, entity)

    def swarm_scenes(self, state: SwarmState, cost: Any, thickness: float, pbests: bool = True) -> list[tuple[str, bytes]]:
        """The swarm for Foxglove's 3D panel: current paths (free / colliding), velocities and, when
        ``pbests``, the personal bests' paths (the recorder asks only when one of them moved), of the
        particles :func:`scene_particles` picks."""
        drawn = scene_particles(state.particles)
        i, free = state.iteration, np.asarray(state.terms.collision_free, bool)[drawn]
        positions = state.positions[drawn]
        paths = cost.paths(positions)
        scenes = [
            (S.TOPIC_SCENE_PATHS, self.polylines_scene(
                i, "swarm/paths", [(paths[free], _FREE_LINE_RGBA), (paths[~free], _COLLIDING_LINE_RGBA)], thickness)),
        ]
        # Unknown velocities (NaN: a user loop that logs none, psoviz.Recording) are not drawn.
        velocities = state.velocities[drawn]
        if np.isfinite(velocities).all():
            tips = np.stack([positions, positions + velocities], axis=2).reshape(-1, 2, 2)
            scenes.append((S.TOPIC_SCENE_VELOCITIES, self.polylines_scene(
                i, "swarm/velocities", [(tips, _VELOCITY_LINE_RGBA)], thickness * 0.7)))
        if pbests:
            groups = [(cost.paths(state.pbest_positions[drawn]), _PBEST_LINE_RGBA)]
            scenes.append((S.TOPIC_SCENE_PBESTS, self.polylines_scene(i, "swarm/pbests", groups, thickness)))
        return scenes


def scene_particles(particles: int) -> slice:
    """The particles the swarm SceneUpdates draw: every s-th, s = ceil(n / SCENE_MAX_PARTICLES).

    A cost cap (docs/recording-format.md): 1,000 drawn paths are a tangle in a 3D panel
    and were ~60 % of the file's bytes and time. The exact swarm stays whole on /psoviz/swarm.
    """
    return slice(None, None, max(1, -(-particles // S.SCENE_MAX_PARTICLES)))


_POINT3 = np.dtype([("key", "u1"), ("size", "u1"), ("kx", "u1"), ("x", "<f8"), ("ky", "u1"), ("y", "<f8")])


def _points3(xy: np.ndarray) -> bytes:
    """``repeated foxglove.Point3 points = 5`` for rows ``(x, y)``: 20 bytes each, built in one numpy pass.

    x and y are written even when zero (legal proto3, decoded the same), z is left out (0).
    """
    out = np.empty(len(xy), _POINT3)
    out["key"], out["size"], out["kx"], out["ky"] = 0x2A, 18, 0x09, 0x11  # field 5 length 18; x = 1, y = 2 doubles
    out["x"], out["y"] = xy[:, 0], xy[:, 1]
    return out.tobytes()


@functools.lru_cache(maxsize=256)  # the same few shapes every iteration (at most SCENE_MAX_PARTICLES paths)
def _segment_indices(polylines: int, points: int) -> bytes:
    """``repeated fixed32 indices = 8`` (packed): each polyline's consecutive vertex pairs, for a LINE_LIST."""
    if points <= 2:  # a LINE_LIST draws vertex pairs (0, 1), (2, 3), ... by itself
        return b""
    starts = (np.arange(polylines)[:, None] * points + np.arange(points - 1)[None, :]).ravel()
    pairs = np.stack([starts, starts + 1], axis=1).astype("<u4").tobytes()
    return _key(8, 2) + _varint(len(pairs)) + pairs


def _box(xmin: float, ymin: float, xmax: float, ymax: float) -> np.ndarray:
    return np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax], [xmin, ymin]], float)


def _dotted(corners: np.ndarray, step: float) -> np.ndarray:
    """Points evenly spread along a polyline, about ``step`` apart, both ends included."""
    legs = np.hypot(*np.diff(corners, axis=0).T)
    along = np.concatenate([[0.0], np.cumsum(legs)])
    at = np.linspace(0.0, along[-1], max(int(np.ceil(along[-1] / step)), 1) + 1)
    return np.stack([np.interp(at, along, corners[:, 0]), np.interp(at, along, corners[:, 1])], axis=1)


def psoviz_file_descriptor(descriptor_pb2: Any) -> Any:
    """The FileDescriptorProto of psoviz's messages, from :data:`~psoviz.formats.mcap.schema.PROTO_MESSAGES`."""
    proto = descriptor_pb2.FileDescriptorProto(name=S.PROTO_FILE, package=S.PROTO_PACKAGE, syntax="proto3")
    for name, fields in S.PROTO_MESSAGES.items():
        message = proto.message_type.add(name=name)
        for field_name, number, kind in fields:
            repeated = kind.startswith("repeated ")
            base = kind.split()[-1]
            field = message.field.add(name=field_name, number=number, label=_LABEL_REPEATED if repeated else _LABEL_OPTIONAL)
            if base in _PROTO_TYPES:
                field.type = _PROTO_TYPES[base]
            else:
                field.type = _TYPE_MESSAGE
                field.type_name = f".{S.PROTO_PACKAGE}.{base}"
    return proto


def _file_descriptor_set(message_class: Any, descriptor_pb2: Any) -> Any:
    """A message's .proto file and its dependencies, dependencies first (as Foxglove expects)."""
    result = descriptor_pb2.FileDescriptorSet()
    seen: set[str] = set()

    def add(file: Any) -> None:
        for dependency in file.dependencies:
            if dependency.name not in seen:
                seen.add(dependency.name)
                add(dependency)
        file.CopyToProto(result.file.add())

    add(message_class.DESCRIPTOR.file)
    return result
