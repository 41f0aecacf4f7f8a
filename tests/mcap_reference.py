"""A reference decoding of psoviz MCAP files with the standard decoder (mcap_protobuf), for tests.

psoviz reads its files with its own wire-format decoder (psoviz.formats.mcap.decode); this is
what the mcap library with mcap_protobuf's DecoderFactory gives, in the same layout, so a test
can hold the two side by side.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterable, Iterator

import numpy as np

from psoviz.formats.mcap import schema as S
from psoviz.formats.mcap.decode import SHAPES

_POINT_TYPES = {1: "u1", 2: "i1", 3: "<u2", 4: "<i2", 5: "<u4", 6: "<i4", 7: "<f4", 8: "<f8"}


def standard_records(path: Path, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, dict[str, Any]]]:
    """(topic, iteration, data) of every message, decoded by mcap_protobuf."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        wanted = None if topics is None else list(topics)
        for schema, channel, message, decoded in reader.iter_decoded_messages(topics=wanted, log_time_order=True):
            yield channel.topic, message.log_time // S.MCAP_NS_PER_ITERATION, _to_data(schema.name, decoded)


# FieldDescriptor.TYPE_FIXED64, TYPE_FIXED32, TYPE_SFIXED32, TYPE_SFIXED64 -> what psoviz's decoder gives
_FIXED_INTEGERS = {6: "<u8", 7: "<u4", 15: "<i4", 16: "<i8"}
_VARINT_ARRAYS = {8: bool, 13: np.int64}  # FieldDescriptor.TYPE_BOOL, TYPE_UINT32


def _is_repeated(field: Any) -> bool:
    flag = getattr(field, "is_repeated", None)
    return bool(flag) if flag is not None else field.label == field.LABEL_REPEATED


def _message_dict(message: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for field in message.DESCRIPTOR.fields:
        value = getattr(message, field.name)
        if _is_repeated(field):
            if field.type == field.TYPE_MESSAGE:
                out[field.name] = [_message_dict(v) for v in value]
            elif field.type in (field.TYPE_DOUBLE, field.TYPE_FLOAT):
                out[field.name] = np.array(value, dtype=np.float64 if field.type == field.TYPE_DOUBLE else np.float32)
            elif field.type in _FIXED_INTEGERS:  # packed fixed-width integers (e.g. LinePrimitive.indices)
                out[field.name] = np.array(value, dtype=_FIXED_INTEGERS[field.type])
            elif field.type in _VARINT_ARRAYS:  # packed bools and uint32s (e.g. State.subswarm): arrays
                out[field.name] = np.array(value, dtype=_VARINT_ARRAYS[field.type])
            elif field.type == field.TYPE_ENUM:
                out[field.name] = [field.enum_type.values_by_number[v].name for v in value]
            else:
                out[field.name] = list(value)
        elif field.type == field.TYPE_MESSAGE:
            out[field.name] = _message_dict(value) if message.HasField(field.name) else None
        elif field.type == field.TYPE_ENUM:
            enum = field.enum_type.values_by_number.get(value)
            out[field.name] = enum.name if enum is not None else value
        else:
            out[field.name] = value
    return out


def _to_data(schema_name: str, message: Any) -> dict[str, Any]:
    if schema_name == "foxglove.PointCloud":
        return _point_cloud(message)
    data = _message_dict(message)
    if schema_name.startswith(S.PROTO_PACKAGE + "."):
        n, k = data.get("particles", 0), data.get("waypoints", 0)
        for (name, field), shape in SHAPES.items():
            if name == schema_name and field in data:
                data[field] = data[field].reshape(tuple({"n": n, "k": k}.get(d, d) for d in shape))
        if schema_name == "psoviz.Swarm":
            data["terms"] = {t["name"]: t["values"] for t in data["terms"]}
        elif schema_name == "psoviz.Metrics":
            data.update({v["name"]: v["value"] for v in data.pop("other")})
        elif schema_name == "psoviz.Run":
            data["scenario"] = json.loads(data["scenario_json"]) if data["scenario_json"] else {}
            data["start"], data["goal"] = data["start"].reshape(2), data["goal"].reshape(2)
    return data


def _point_cloud(message: Any) -> dict[str, Any]:
    stride = message.point_stride
    raw = np.frombuffer(message.data, dtype=np.uint8)
    count = len(raw) // stride if stride else 0
    rows = raw[: count * stride].reshape(count, stride)
    out: dict[str, Any] = {"frame_id": message.frame_id}
    for field in message.fields:
        dtype = np.dtype(_POINT_TYPES.get(field.type, "u1"))
        out[field.name] = rows[:, field.offset : field.offset + dtype.itemsize].copy().view(dtype).reshape(count)
    return out
