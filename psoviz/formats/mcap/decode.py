"""Decoding psoviz's MCAP messages straight from the Protobuf wire format, with the file's own schema.

The one decoder of psoviz MCAP files, used by the reader and the diff::

    types = ProtoTypes.parse(schema.data, path)            # the FileDescriptorSet embedded in the file
    data = psoviz_layout(schema.name, types.decode(schema.name, message.data))
    data["positions"]                                      # (n, K, 2) float64, read-only

Packed ``repeated double`` fields become read-only ``numpy.frombuffer`` views of the
message bytes: decoding a whole swarm costs a few array headers, not a Python float per
value (the standard ``mcap_protobuf`` decoder builds Protobuf objects, then a Python float
per value; tests/test_diff.py checks that both read the same). Measured on a 2-core
machine, reading the 1001 ``/psoviz/swarm`` messages of a 1000 particles x 1000
iterations file (the one benchmarks/bench_diff.py writes), once, by hand: median of 3,
1.46 s with this decoder, 1.88 s with ``mcap_protobuf``; much of either is LZ4 decompression.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import RecordingError
from ..failures import short_reason
from . import schema as S

__all__ = ["ProtoTypes", "SHAPES", "psoviz_layout"]

# (message type, field) -> shape of the flattened packed doubles; "n" and "k" come from the message.
SHAPES: dict[tuple[str, str], tuple[Any, ...]] = {
    ("psoviz.Swarm", "positions"): ("n", "k", 2),
    ("psoviz.Swarm", "velocities"): ("n", "k", 2),
    ("psoviz.Swarm", "pbest_positions"): ("n", "k", 2),
    ("psoviz.GlobalBest", "position"): (-1, 2),
    ("psoviz.GlobalBest", "path"): (-1, 2),
    ("psoviz.Summary", "path"): (-1, 2),
    ("psoviz.Run", "obstacles"): (-1, 4),
    ("psoviz.Run", "optimum_path"): (-1, 2),
}
# foxglove.NumericType, by name (the decoder gives enum names) and by number (a newer schema).
_POINT_TYPES = {"UINT8": "u1", "INT8": "i1", "UINT16": "<u2", "INT16": "<i2", "UINT32": "<u4", "INT32": "<i4",
                "FLOAT32": "<f4", "FLOAT64": "<f8"}
_POINT_TYPES.update({number: dtype for number, dtype in enumerate(list(_POINT_TYPES.values()), start=1)})

_DOUBLE, _FLOAT, _INT64, _UINT64, _INT32, _FIXED64, _FIXED32, _BOOL, _STRING = 1, 2, 3, 4, 5, 6, 7, 8, 9
_GROUP, _MESSAGE, _BYTES, _UINT32, _ENUM, _SFIXED32, _SFIXED64, _SINT32, _SINT64 = 10, 11, 12, 13, 14, 15, 16, 17, 18
_VARINT_TYPES = {_INT64, _UINT64, _INT32, _BOOL, _UINT32, _ENUM, _SINT32, _SINT64}
_FIXED = {_DOUBLE: "<f8", _FLOAT: "<f4", _FIXED64: "<u8", _FIXED32: "<u4", _SFIXED32: "<i4", _SFIXED64: "<i8"}
_VARINT_ARRAYS = {_BOOL: np.dtype(bool), _UINT32: np.dtype(np.int64)}  # packed, they decode to arrays
_STRUCT = {_DOUBLE: "<d", _FLOAT: "<f", _FIXED64: "<Q", _FIXED32: "<I", _SFIXED32: "<i", _SFIXED64: "<q"}


@dataclass(frozen=True)
class _Field:
    name: str
    type: int
    repeated: bool
    type_name: str  # message or enum, fully qualified without the leading dot


class ProtoTypes:
    """The message layouts of one FileDescriptorSet, and a decoder of the wire format.

    Packed ``repeated double`` fields become read-only ``numpy.frombuffer`` views of the
    message bytes: decoding a whole swarm costs a few array headers, not a Python float
    per value.
    """

    def __init__(self, messages: dict[str, dict[int, _Field]], enums: dict[str, dict[int, str]]):
        self.messages = messages
        self.enums = enums

    @classmethod
    def parse(cls, schema_data: bytes, path: Path) -> "ProtoTypes":
        from google.protobuf import descriptor_pb2

        try:
            files = descriptor_pb2.FileDescriptorSet.FromString(schema_data)
        except Exception as exc:  # noqa: BLE001
            raise RecordingError(f"{path}: unreadable Protobuf schema ({short_reason(exc)})") from None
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
            out[name] = np.array(values, dtype=_FIXED[f.type]) if f.type in _FIXED else values
        return out

    def _default(self, f: _Field) -> Any:
        if f.repeated:
            if f.type in _FIXED or f.type in _VARINT_ARRAYS:  # arrays, as when packed
                return np.zeros(0, dtype=_FIXED.get(f.type) or _VARINT_ARRAYS[f.type])
            return []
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
        raw = np.frombuffer(data, dtype=np.uint8, count=stop - start, offset=start)
        dtype = _VARINT_ARRAYS.get(f.type)
        if dtype is not None and not (raw & 0x80).any():
            # Every value fits one byte (bools, small indices such as /psoviz/state's sub-swarms): the
            # bytes are the values, read in one numpy pass rather than a Python loop over varints.
            return raw.astype(dtype)
        values = []
        pos = start
        while pos < stop:
            value, pos = _varint(data, pos)
            values.append(self._varint_value(f, value))
        return values if dtype is None else np.array(values, dtype=dtype)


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


def psoviz_layout(schema_name: str, data: dict[str, Any]) -> dict[str, Any]:
    """A decoded message as psoviz's readers give it: arrays in their shapes, named values by name.

    ``psoviz.Run`` also gets ``scenario`` (the parsed JSON); a ``foxglove.PointCloud`` becomes
    its ``frame_id`` and one array per point field.
    """
    if schema_name == "foxglove.PointCloud":
        return _point_cloud(data)
    if not schema_name.startswith(S.PROTO_PACKAGE + "."):
        return data
    n, k = data.get("particles", 0), data.get("waypoints", 0)
    for (name, field), shape in SHAPES.items():
        if name == schema_name and isinstance(data.get(field), np.ndarray):
            try:
                data[field] = data[field].reshape(tuple({"n": n, "k": k}.get(d, d) for d in shape))
            except ValueError:
                pass  # inconsistent sizes: compared flat, the shape difference is reported
    if schema_name == "psoviz.Swarm":
        data["terms"] = {t["name"]: t["values"] for t in data.get("terms", [])}
    elif schema_name == "psoviz.Metrics":
        data.update({v["name"]: v["value"] for v in data.pop("other", [])})
    elif schema_name == "psoviz.Run":
        data["scenario"] = json.loads(data["scenario_json"]) if data.get("scenario_json") else {}
        for end in ("start", "goal"):
            if isinstance(data.get(end), np.ndarray) and data[end].size == 2:
                data[end] = data[end].reshape(2)
    return data


def _point_cloud(data: dict[str, Any]) -> dict[str, Any]:
    """A foxglove.PointCloud as one array per field."""
    stride = int(data.get("point_stride") or 0)
    raw = np.frombuffer(data.get("data") or b"", dtype=np.uint8)
    count = len(raw) // stride if stride else 0
    rows = raw[: count * stride].reshape(count, stride)
    out: dict[str, Any] = {"frame_id": data.get("frame_id", "")}
    for field in data.get("fields", []):
        dtype = np.dtype(_POINT_TYPES.get(field["type"], "u1"))
        offset = int(field["offset"])
        out[field["name"]] = rows[:, offset : offset + dtype.itemsize].copy().view(dtype).reshape(count)
    return out
