"""``psoviz diff`` for two MCAP recordings: streamed side by side, in bounded memory.

Example::

    from psoviz.formats.mcap.diff import diff_mcap

    report = diff_mcap(Path("golden.mcap"), Path("new.mcap"))
    print(report.text())

Both files are validated by :func:`psoviz.formats.mcap.reader.open_mcap` (magic,
footer, summary CRC, psoviz profile, format version) and must have psoviz's
channels; then their messages stream in iteration order through the ``mcap``
library's seeking reader (chunk CRCs checked), one iteration of each file in
memory. Messages are matched by iteration, then by (topic, n-th message of that
topic in the iteration). Byte-identical messages of the same schema are equal
and not decoded; the others are decoded straight from the Protobuf wire format
with the schema embedded in each file (packed doubles become
``numpy.frombuffer`` views, not a Python float per value) and compared by
:class:`psoviz.formats.compare.RecordComparer`.

Compared: ``/psoviz/swarm``, ``/psoviz/gbest``, ``/psoviz/metrics``,
``/psoviz/events`` and ``/psoviz/summary``, every field. The Foxglove channels
(point clouds, scenes) are float32 views of the same data: only their message
counts are compared. ``/psoviz/run`` is the metadata.

``benchmarks/bench_diff.py``: two 1000 particles x 1000 iterations files
(0.5 GB each) diff in about 1.4 s when identical and 3.2 s when almost every
message differs, in ~75 MB of resident memory (~70 MB of it the imports).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from itertools import groupby
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from ..compare import DEFAULT_ATOL, DEFAULT_RTOL, DiffReport, RecordComparer, metadata_differences
from ...errors import RecordingError
from . import schema as S
from .reader import _SHAPES, open_mcap  # _SHAPES: (message type, field) -> array shape
from .reader import _short as _reason  # one wording for reader errors

__all__ = ["diff_mcap"]


class _McapSide:
    """One MCAP file: validated by the psoviz reader, streamed raw by the mcap library."""

    def __init__(self, path: Path):
        self.path = path
        self.recording = open_mcap(path)  # magic, footer, CRC, profile, /psoviz/run, format version
        self._file = None
        try:
            summary = self.recording.summary
            self.channels = {c.topic: c for c in summary.channels.values()}
            self.schemas = {topic: summary.schemas.get(c.schema_id) for topic, c in self.channels.items()}
            for topic in (S.TOPIC_SWARM, S.TOPIC_GBEST, S.TOPIC_METRICS, S.TOPIC_SUMMARY):
                if topic not in self.channels:
                    raise RecordingError(f"{path}: not a complete psoviz recording: it has no {topic} channel")
            self.run = self.recording.run()
            self.counts = self.recording.message_counts()
            self.final = self.recording.final_summary() or {}
            from mcap.reader import SeekingReader

            self._file = open(path, "rb")
            self._reader = SeekingReader(self._file, validate_crcs=True)
        except BaseException:
            self.close()
            raise
        self._types: dict[int, _ProtoTypes] = {}

    def messages(self, topics: list[str]) -> Iterator[tuple[str, int, Any, bytes]]:
        """(topic, iteration, schema, raw bytes) in iteration order, file order within one."""
        try:
            for schema, channel, message in self._reader.iter_messages(topics=topics, log_time_order=True):
                yield channel.topic, message.log_time // S.MCAP_NS_PER_ITERATION, schema, message.data
        except RecordingError:
            raise
        except Exception as exc:  # noqa: BLE001 - CRC mismatch, bad compression, cut-off chunk
            raise RecordingError(f"{self.path}: corrupt MCAP data ({_reason(exc)})") from None

    def decode(self, topic: str, data: bytes) -> dict[str, Any]:
        schema = self.schemas.get(topic)
        channel = self.channels[topic]
        if schema is None or channel.message_encoding != "protobuf" or schema.encoding != "protobuf":
            return {"bytes": data}
        if schema.id not in self._types:
            self._types[schema.id] = _ProtoTypes.parse(schema.data, self.path)
        try:
            return _psoviz_layout(schema.name, self._types[schema.id].decode(schema.name, data))
        except RecordingError:
            raise
        except Exception as exc:  # noqa: BLE001 - malformed wire data
            raise RecordingError(f"{self.path}: undecodable {topic} message ({_reason(exc)})") from None

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
        self.recording.close()

    def __enter__(self) -> "_McapSide":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def diff_mcap(a: Path, b: Path, *, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
              strict: bool = False) -> DiffReport:
    """Compare two psoviz MCAP recordings; see the module docstring for what is compared."""
    a, b = Path(a), Path(b)
    report = DiffReport(str(a), str(b), rtol, atol, strict=strict, kind="mcap")
    with _McapSide(a) as left:
        with _McapSide(b) as right:
            for key, x, y in metadata_differences(left.run, right.run, skip=("scenario_json",)):
                report.metadata[key] = (x, y)
            for topic in sorted(set(left.channels) | set(right.channels)):
                report.counts[topic] = (left.counts.get(topic, 0), right.counts.get(topic, 0))
            thinned = _structure_notes(report, left, right)
            comparer = RecordComparer(report)
            # The psoviz channels carry every number exactly; the Foxglove ones (point clouds,
            # scenes) are float32 views of the same data, checked by their message counts only.
            behaviour = [S.TOPIC_SWARM, S.TOPIC_GBEST, S.TOPIC_METRICS, S.TOPIC_EVENTS, S.TOPIC_SUMMARY]
            same_schema = {
                t: _schema_key(left.schemas.get(t)) == _schema_key(right.schemas.get(t))
                for t in behaviour
            }
            topics = [t for t in behaviour if t in left.channels or t in right.channels]
            swarm_common = 0
            for iteration, pairs in _pairs(left.messages(topics), right.messages(topics)):
                report.iterations_compared += 1
                for topic, x, y in pairs:
                    if x is None or y is None:
                        if topic in thinned:  # different record_every: only common iterations compare
                            continue
                        comparer.missing(topic, iteration, in_a=x is not None)
                        continue
                    report.messages_compared += 1
                    swarm_common += topic == S.TOPIC_SWARM
                    if x == y and same_schema[topic]:
                        report.messages_identical += 1
                        continue
                    da, db = left.decode(topic, x), right.decode(topic, y)
                    if thinned and topic == S.TOPIC_SUMMARY:  # counts the snapshots: differs by construction
                        da.pop("swarm_messages", None), db.pop("swarm_messages", None)
                    comparer.compare(topic, iteration, da, db)
            if thinned:
                report.notes.append(f"{S.TOPIC_SWARM} compared at the {swarm_common} iterations both recorded")
            report.final_gbest = (left.final.get("cost"), right.final.get("cost"))
    return report


def _schema_key(schema: Any) -> tuple[Any, ...] | None:
    return None if schema is None else (schema.name, schema.encoding, schema.data)


def _structure_notes(report: DiffReport, left: _McapSide, right: _McapSide) -> set[str]:
    """Say in words how the recordings differ in shape; the topics to compare only where both have them."""
    ra, rb = left.run, right.run
    thinned: set[str] = set()
    if ra.get("record_every") != rb.get("record_every"):
        thinned = {S.TOPIC_SWARM, S.TOPIC_POINTS}
        report.notes.append(
            f"record_every differs ({ra.get('record_every')} vs {rb.get('record_every')}): {S.TOPIC_SWARM} holds "
            f"{left.counts.get(S.TOPIC_SWARM, 0)} vs {right.counts.get(S.TOPIC_SWARM, 0)} snapshots; the per-iteration "
            f"topics (gbest, metrics, events) are compared at every iteration"
        )
    for key, what in (("particles", "particles"), ("waypoints", "waypoints per particle")):
        if ra.get(key) != rb.get(key):
            report.notes.append(f"the swarms differ in size: {ra.get(key)} vs {rb.get(key)} {what}; "
                                f"per-particle fields cannot be compared element by element")
    if ra.get("mode") != rb.get("mode"):
        report.notes.append(f"the runs use different modes ({ra.get('mode')} vs {rb.get('mode')})")
    ia, ib = left.final.get("iteration"), right.final.get("iteration")
    if ia != ib:
        report.notes.append(f"a ran {ia} iterations ({left.final.get('stop_reason')}), "
                            f"b ran {ib} ({right.final.get('stop_reason')})")
    for side, name, ch in (("a", left.path, left.channels), ("b", right.path, right.channels)):
        other = right.channels if side == "a" else left.channels
        only = sorted(set(ch) - set(other))
        if only:
            report.notes.append(f"channels only in {side} ({name.name}): {', '.join(only)}")
    for topic in sorted(set(left.channels) & set(right.channels)):
        sa, sb = left.schemas.get(topic), right.schemas.get(topic)
        if (sa and sa.name) != (sb and sb.name):
            report.notes.append(f"{topic} has schema {sa and sa.name} in a, {sb and sb.name} in b")
    return thinned


def _pairs(stream_a: Iterator[Any], stream_b: Iterator[Any]) -> Iterator[tuple[int, list[tuple[str, Any, Any]]]]:
    """Per iteration, the (topic, a, b) message pairs matched by (topic, n-th on that topic).

    One iteration of each stream is in memory at a time; a side without the message gives None.
    """

    def by_iteration(stream: Iterator[Any]) -> Iterator[tuple[int, dict[tuple[str, int], bytes]]]:
        for iteration, group in groupby(stream, key=lambda m: m[1]):
            slots: dict[tuple[str, int], bytes] = {}
            counts: dict[str, int] = {}
            for topic, _, _, data in group:
                counts[topic] = counts.get(topic, 0) + 1
                slots[(topic, counts[topic])] = data
            yield iteration, slots

    left, right = by_iteration(stream_a), by_iteration(stream_b)
    a, b = next(left, None), next(right, None)
    while a is not None or b is not None:
        if b is None or (a is not None and a[0] < b[0]):
            yield a[0], [(slot[0], data, None) for slot, data in a[1].items()]
            a = next(left, None)
        elif a is None or b[0] < a[0]:
            yield b[0], [(slot[0], None, data) for slot, data in b[1].items()]
            b = next(right, None)
        else:
            slots = list(a[1]) + [s for s in b[1] if s not in a[1]]
            yield a[0], [(slot[0], a[1].get(slot), b[1].get(slot)) for slot in slots]
            a, b = next(left, None), next(right, None)


# --- Protobuf wire format, decoded with the schema embedded in the file ------------------

_DOUBLE, _FLOAT, _INT64, _UINT64, _INT32, _FIXED64, _FIXED32, _BOOL, _STRING = 1, 2, 3, 4, 5, 6, 7, 8, 9
_GROUP, _MESSAGE, _BYTES, _UINT32, _ENUM, _SFIXED32, _SFIXED64, _SINT32, _SINT64 = 10, 11, 12, 13, 14, 15, 16, 17, 18
_VARINT_TYPES = {_INT64, _UINT64, _INT32, _BOOL, _UINT32, _ENUM, _SINT32, _SINT64}
_FIXED = {_DOUBLE: "<f8", _FLOAT: "<f4", _FIXED64: "<u8", _FIXED32: "<u4", _SFIXED32: "<i4", _SFIXED64: "<i8"}
_STRUCT = {_DOUBLE: "<d", _FLOAT: "<f", _FIXED64: "<Q", _FIXED32: "<I", _SFIXED32: "<i", _SFIXED64: "<q"}


@dataclass(frozen=True)
class _Field:
    name: str
    type: int
    repeated: bool
    type_name: str  # message or enum, fully qualified without the leading dot


class _ProtoTypes:
    """The message layouts of one FileDescriptorSet, and a decoder of the wire format.

    Packed ``repeated double`` fields become read-only ``numpy.frombuffer`` views of the
    message bytes: decoding a whole swarm costs a few array headers, not a Python float
    per value.
    """

    def __init__(self, messages: dict[str, dict[int, _Field]], enums: dict[str, dict[int, str]]):
        self.messages = messages
        self.enums = enums

    @classmethod
    def parse(cls, schema_data: bytes, path: Path) -> "_ProtoTypes":
        from google.protobuf import descriptor_pb2

        try:
            files = descriptor_pb2.FileDescriptorSet.FromString(schema_data)
        except Exception as exc:  # noqa: BLE001
            raise RecordingError(f"{path}: unreadable Protobuf schema ({_reason(exc)})") from None
        messages: dict[str, dict[int, _Field]] = {}
        enums: dict[str, dict[int, str]] = {}

        def add_enum(prefix: str, enum: Any) -> None:
            values: dict[int, str] = {}
            for v in enum.value:
                values.setdefault(v.number, v.name)
            enums[f"{prefix}{enum.name}"] = values

        def add_message(prefix: str, message: Any) -> None:
            name = f"{prefix}{message.name}"
            messages[name] = {
                f.number: _Field(f.name, f.type, f.label == f.LABEL_REPEATED, f.type_name.lstrip("."))
                for f in message.field
            }
            for nested in message.nested_type:
                add_message(name + ".", nested)
            for enum in message.enum_type:
                add_enum(name + ".", enum)

        for file in files.file:
            prefix = f"{file.package}." if file.package else ""
            for message in file.message_type:
                add_message(prefix, message)
            for enum in file.enum_type:
                add_enum(prefix, enum)
        return cls(messages, enums)

    def decode(self, type_name: str, data: bytes, start: int = 0, end: int | None = None) -> dict[str, Any]:
        fields = self.messages.get(type_name)
        if fields is None:
            raise RecordingError(f"message type {type_name} is not in the file's schema")
        end = len(data) if end is None else end
        out: dict[str, Any] = {}
        lists: dict[str, list[Any]] = {}
        for f in fields.values():  # descriptor order, defaults first (proto3 omits them on the wire)
            out[f.name] = self._default(f)
        pos = start
        while pos < end:
            key, pos = _varint(data, pos)
            number, wire = key >> 3, key & 7
            if wire == 0:
                value, pos = _varint(data, pos)
                span = None
            elif wire == 1:
                span, pos = (pos, pos + 8), pos + 8
            elif wire == 5:
                span, pos = (pos, pos + 4), pos + 4
            elif wire == 2:
                length, pos = _varint(data, pos)
                span, pos = (pos, pos + length), pos + length
            else:
                raise ValueError(f"unsupported wire type {wire} (field {number})")
            if pos > end:
                raise ValueError(f"field {number} runs past the end of the message")
            f = fields.get(number)
            if f is None:
                continue  # unknown field: written by a newer schema
            if f.repeated and wire == 2 and f.type not in (_STRING, _BYTES, _MESSAGE):
                out[f.name] = self._packed(f, data, *span)
                continue
            value = self._scalar(f, data, value if span is None else span)
            if f.repeated:
                lists.setdefault(f.name, []).append(value)
            else:
                out[f.name] = value
        for name, values in lists.items():
            f = next(x for x in fields.values() if x.name == name)
            out[name] = np.array(values, dtype=_FIXED[f.type]) if f.type in (_DOUBLE, _FLOAT) else values
        return out

    def _default(self, f: _Field) -> Any:
        if f.repeated:
            return np.zeros(0, dtype=_FIXED[f.type]) if f.type in (_DOUBLE, _FLOAT) else []
        if f.type == _MESSAGE:
            return None
        if f.type == _STRING:
            return ""
        if f.type == _BYTES:
            return b""
        if f.type == _BOOL:
            return False
        if f.type == _ENUM:
            return self.enums.get(f.type_name, {}).get(0, 0)
        return 0.0 if f.type in (_DOUBLE, _FLOAT) else 0

    def _scalar(self, f: _Field, data: bytes, value: Any) -> Any:
        if f.type in _VARINT_TYPES:
            return self._varint_value(f, value)
        start, stop = value
        if f.type in _FIXED:
            number = struct.unpack_from(_STRUCT[f.type], data, start)[0]
            return float(number) if f.type in (_DOUBLE, _FLOAT) else int(number)
        if f.type == _STRING:
            return bytes(data[start:stop]).decode("utf-8")
        if f.type == _BYTES:
            return bytes(data[start:stop])
        if f.type == _MESSAGE:
            return self.decode(f.type_name, data, start, stop)
        raise ValueError(f"unsupported field type {f.type} ({f.name})")

    def _varint_value(self, f: _Field, value: int) -> Any:
        if f.type == _BOOL:
            return bool(value)
        if f.type in (_SINT32, _SINT64):
            return (value >> 1) ^ -(value & 1)
        if f.type in (_INT32, _INT64, _ENUM) and value >= 1 << 63:
            value -= 1 << 64
        if f.type == _ENUM:
            return self.enums.get(f.type_name, {}).get(value, value)
        return value

    def _packed(self, f: _Field, data: bytes, start: int, stop: int) -> Any:
        if f.type in _FIXED:
            dtype = np.dtype(_FIXED[f.type])
            if (stop - start) % dtype.itemsize:
                raise ValueError(f"packed field {f.name} is not a whole number of values")
            return np.frombuffer(data, dtype=dtype, count=(stop - start) // dtype.itemsize, offset=start)
        values = []
        pos = start
        while pos < stop:
            value, pos = _varint(data, pos)
            values.append(self._varint_value(f, value))
        return values


def _varint(data: bytes, pos: int) -> tuple[int, int]:
    result = shift = 0
    while True:
        byte = data[pos]
        pos += 1
        result |= (byte & 0x7F) << shift
        if not byte & 0x80:
            return result, pos
        shift += 7
        if shift > 63:
            raise ValueError("varint longer than 10 bytes")


def _psoviz_layout(schema_name: str, data: dict[str, Any]) -> dict[str, Any]:
    """Arrays in their shapes and named values by name, as :mod:`psoviz.formats.mcap.reader` gives them."""

    if not schema_name.startswith(S.PROTO_PACKAGE + "."):
        return data
    n, k = data.get("particles", 0), data.get("waypoints", 0)
    for (name, fname), shape in _SHAPES.items():
        if name == schema_name and isinstance(data.get(fname), np.ndarray):
            try:
                data[fname] = data[fname].reshape(tuple({"n": n, "k": k}.get(d, d) for d in shape))
            except ValueError:
                pass  # inconsistent sizes: compared flat, the shape difference is reported
    if schema_name == "psoviz.Swarm":
        data["terms"] = {t["name"]: t["values"] for t in data.get("terms", [])}
    elif schema_name == "psoviz.Metrics":
        data.update({v["name"]: v["value"] for v in data.pop("other", [])})
    return data
