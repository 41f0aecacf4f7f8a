"""Reading psoviz MCAP recordings back: decoded records in order, the run, a summary.

Usage::

    from psoviz.formats.mcap.reader import iter_records, mcap_info

    for record in iter_records("run.mcap", topics=["/psoviz/swarm"]):
        record.iteration, record.data["positions"]  # (n, K, 2) float64, exactly as recorded

    mcap_info("run.mcap")["complete"]

Messages are decoded with the schemas embedded in the file (the standard
``mcap_protobuf`` decoder), not with psoviz's own definitions, so this reads
what any other tool would. Records stream: one chunk is in memory at a time.

Every problem with the file (missing, not MCAP, truncated, corrupt, an MCAP
that psoviz did not write) raises :class:`~psoviz.errors.RecordingError` with
one line naming the path.
"""

from __future__ import annotations

import json
import os
import struct
import zlib
from pathlib import Path
from typing import Any, BinaryIO, Iterable, Iterator, NamedTuple

import numpy as np

from ...errors import RecordingError
from . import schema as S

__all__ = ["McapRecording", "Record", "iter_records", "mcap_info", "open_mcap", "read_metadata", "read_run"]

_MAGIC = b"\x89MCAP0\r\n"
_FOOTER_OPCODE = 0x02
_FOOTER_SIZE = 1 + 8 + 8 + 8 + 4  # opcode, length, summary_start, summary_offset_start, summary_crc

# (message type, field) -> shape of the flattened packed doubles; "n" and "k" come from the message.
_SHAPES: dict[tuple[str, str], tuple[Any, ...]] = {
    ("psoviz.Swarm", "positions"): ("n", "k", 2),
    ("psoviz.Swarm", "velocities"): ("n", "k", 2),
    ("psoviz.Swarm", "pbest_positions"): ("n", "k", 2),
    ("psoviz.GlobalBest", "position"): (-1, 2),
    ("psoviz.GlobalBest", "path"): (-1, 2),
    ("psoviz.Summary", "path"): (-1, 2),
    ("psoviz.Run", "obstacles"): (-1, 4),
    ("psoviz.Run", "optimum_path"): (-1, 2),
}
_POINT_TYPES = {1: "u1", 2: "i1", 3: "<u2", 4: "<i2", 5: "<u4", 6: "<i4", 7: "<f4", 8: "<f8"}


class Record(NamedTuple):
    """One decoded message: its topic, its iteration, and its fields as plain data and arrays."""

    topic: str
    iteration: int
    data: dict[str, Any]


class McapRecording:
    """An open, validated psoviz MCAP file. Use as a context manager, or call :meth:`close`."""

    def __init__(self, path: str | os.PathLike[str]):
        self.path = Path(path)
        self._file = _open_checked(self.path)
        try:
            from mcap.reader import SeekingReader
            from mcap_protobuf.decoder import DecoderFactory

            self._reader = SeekingReader(self._file, validate_crcs=True, decoder_factories=[DecoderFactory()])
            self.header = self._reader.get_header()
            self.summary = self._reader.get_summary()
        except RecordingError:
            self.close()
            raise
        except ImportError as exc:
            self.close()
            raise RecordingError(f"reading MCAP needs the packages mcap and mcap-protobuf-support ({exc.name} is missing)") from None
        except Exception as exc:  # noqa: BLE001 - any failure to parse the index is a corrupt file
            self.close()
            raise RecordingError(f"{self.path}: corrupt MCAP file ({_short(exc)})") from None
        topics = {c.topic: c for c in (self.summary.channels.values() if self.summary else ())}
        if self.header.profile != S.MCAP_PROFILE or S.TOPIC_RUN not in topics:
            self.close()
            profile = self.header.profile or "none"
            raise RecordingError(f"{self.path}: an MCAP file, but not a psoviz recording (profile {profile!r}, no {S.TOPIC_RUN} topic)")
        self._run: dict[str, Any] | None = None
        try:
            version = self.run().get("format_version", 0)
        except RecordingError:
            self.close()
            raise
        if version > S.MCAP_FORMAT_VERSION:
            self.close()
            raise RecordingError(
                f"{self.path}: recording format {version} is newer than this psoviz reads ({S.MCAP_FORMAT_VERSION}); upgrade psoviz"
            )

    # --- reading ---------------------------------------------------------------------

    def records(self, topics: Iterable[str] | None = None) -> Iterator[Record]:
        """Decoded records in log-time (iteration) order, file order within an iteration."""
        wanted = None if topics is None else list(topics)
        try:
            for schema, channel, message, decoded in self._reader.iter_decoded_messages(topics=wanted, log_time_order=True):
                name = schema.name if schema is not None else ""
                yield Record(channel.topic, message.log_time // S.MCAP_NS_PER_ITERATION, _to_data(name, decoded))
        except RecordingError:
            raise
        except Exception as exc:  # noqa: BLE001 - CRC mismatch, bad compression, undecodable message
            raise RecordingError(f"{self.path}: corrupt MCAP data ({_short(exc)})") from None

    def run(self) -> dict[str, Any]:
        """The ``/psoviz/run`` message: scenario (as a dict), seed, versions, optimum, ..."""
        if self._run is None:
            found = next(iter(self.records([S.TOPIC_RUN])), None)
            if found is None:
                raise RecordingError(f"{self.path}: the psoviz recording has no {S.TOPIC_RUN} message")
            self._run = found.data
        return self._run

    def metadata(self) -> dict[str, str]:
        """The ``psoviz.run`` metadata record written at close ({} if there is none)."""
        try:
            for record in self._reader.iter_metadata():
                if record.name == S.MCAP_RUN_METADATA:
                    return dict(record.metadata)
        except Exception as exc:  # noqa: BLE001
            raise RecordingError(f"{self.path}: corrupt MCAP metadata ({_short(exc)})") from None
        return {}

    def final_summary(self) -> dict[str, Any] | None:
        """The ``/psoviz/summary`` message, or None."""
        return next((r.data for r in self.records([S.TOPIC_SUMMARY])), None)

    def message_counts(self) -> dict[str, int]:
        """Messages per topic, from the file's statistics."""
        if self.summary is None or self.summary.statistics is None:
            return {}
        counts = self.summary.statistics.channel_message_counts
        return {c.topic: int(counts.get(c.id, 0)) for c in sorted(self.summary.channels.values(), key=lambda c: c.id)}

    def verify(self) -> int:
        """Read and check every chunk (CRCs, decompression, decoding); the number of messages."""
        return sum(1 for _ in self.records())

    def info(self) -> dict[str, Any]:
        """What ``psoviz info`` shows; see :func:`mcap_info`."""
        run = self.run()
        meta = self.metadata()
        final = self.final_summary()
        counts = self.message_counts()
        schemas = {c.topic: (self.summary.schemas[c.schema_id].name if c.schema_id else "") for c in self.summary.channels.values()}
        encodings = {c.topic: c.message_encoding for c in self.summary.channels.values()}
        complete = meta.get("complete") == "true" and bool(final and final.get("complete"))
        return {
            "path": str(self.path),
            "file_size": self.path.stat().st_size,
            "format": "mcap",
            "format_version": run.get("format_version"),
            "scenario": run.get("scenario_name"),
            "seed": run.get("seed"),
            "mode": run.get("mode"),
            "particles": run.get("particles"),
            "waypoints": run.get("waypoints"),
            "iteration_limit": run.get("iteration_limit"),
            "record_every": run.get("record_every"),
            "iterations": final.get("iteration") if final else None,
            "iterations_recorded": counts.get(S.TOPIC_SWARM, 0),
            "complete": complete,
            "interrupted": not complete,
            "stop_reason": (final or {}).get("stop_reason") or meta.get("stop_reason"),
            "gbest_cost": final.get("cost") if final else None,
            "path_length": final.get("path_length") if final else None,
            "collision_free": final.get("collision_free") if final else None,
            "optimal_length": run.get("optimum_length"),
            "versions": {k: run.get(f"{k}_version") for k in ("psoviz", "numpy", "python")},
            "compression": sorted({c.compression or "none" for c in self.summary.chunk_indexes}),
            "chunks": len(self.summary.chunk_indexes),
            "messages": sum(counts.values()),
            "channels": [
                {"topic": topic, "schema": schemas[topic], "encoding": encodings[topic], "messages": count}
                for topic, count in counts.items()
            ],
        }

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None  # type: ignore[assignment]

    def __enter__(self) -> "McapRecording":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_mcap(path: str | os.PathLike[str]) -> McapRecording:
    """Open and validate a psoviz MCAP recording."""
    return McapRecording(path)


def iter_records(path: str | os.PathLike[str], topics: Iterable[str] | None = None) -> Iterator[Record]:
    """Stream the decoded records of a recording, in iteration order."""
    with McapRecording(path) as recording:
        yield from recording.records(topics)


def read_run(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The run message: the resolved scenario, seed, versions and optimum."""
    with McapRecording(path) as recording:
        return recording.run()


def read_metadata(path: str | os.PathLike[str]) -> dict[str, str]:
    """The ``psoviz.run`` metadata: complete, stop_reason, iterations, ... as strings."""
    with McapRecording(path) as recording:
        return recording.metadata()


def mcap_info(path: str | os.PathLike[str]) -> dict[str, Any]:
    """A recording at a glance: scenario, seed, particles, iterations recorded, final gbest cost
    and path length, complete or interrupted, channels with message counts, file size.

    Reads the index, the first and the last chunk only; :meth:`McapRecording.verify` reads all.
    """
    with McapRecording(path) as recording:
        return recording.info()


# --- validation --------------------------------------------------------------------------


def _short(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def _open_checked(path: Path) -> BinaryIO:
    """Open the file if it looks like a whole MCAP: magic at both ends, a footer whose CRC matches."""
    try:
        file = open(path, "rb")
    except FileNotFoundError:
        raise RecordingError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise RecordingError(f"{path}: is a directory, expected an .mcap file") from None
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read ({exc.strerror or exc})") from None
    try:
        size = os.fstat(file.fileno()).st_size
        if file.read(len(_MAGIC)) != _MAGIC:
            raise RecordingError(f"{path}: not an MCAP file (it does not start with the MCAP magic bytes)")
        footer_start = size - len(_MAGIC) - _FOOTER_SIZE
        if footer_start < len(_MAGIC):
            raise RecordingError(f"{path}: truncated MCAP file ({size} bytes, no footer)")
        file.seek(footer_start)
        tail = file.read(_FOOTER_SIZE + len(_MAGIC))
        opcode, length, summary_start, summary_offset_start, summary_crc = struct.unpack("<BQQQI", tail[:_FOOTER_SIZE])
        if tail[_FOOTER_SIZE:] != _MAGIC or opcode != _FOOTER_OPCODE or length != _FOOTER_SIZE - 9:
            raise RecordingError(
                f"{path}: truncated or unfinished MCAP file (no footer at the end): it was cut short or is still being written"
            )
        if summary_start == 0 or not (len(_MAGIC) < summary_start <= footer_start):
            raise RecordingError(f"{path}: MCAP file without a summary section; psoviz recordings always have one")
        if summary_crc:
            file.seek(summary_start)
            covered = file.read(footer_start + _FOOTER_SIZE - 4 - summary_start)
            if zlib.crc32(covered) != summary_crc:
                raise RecordingError(f"{path}: corrupt MCAP file (summary CRC mismatch)")
        file.seek(0)
        return file
    except BaseException:
        file.close()
        raise


# --- decoding ----------------------------------------------------------------------------


def _is_repeated(field: Any) -> bool:
    flag = getattr(field, "is_repeated", None)
    return bool(flag) if flag is not None else field.label == field.LABEL_REPEATED


def _message_dict(message: Any) -> dict[str, Any]:
    """Every field of a Protobuf message (defaults included): doubles as float64 arrays."""
    out: dict[str, Any] = {}
    for field in message.DESCRIPTOR.fields:
        value = getattr(message, field.name)
        if _is_repeated(field):
            if field.type == field.TYPE_MESSAGE:
                out[field.name] = [_message_dict(v) for v in value]
            elif field.type in (field.TYPE_DOUBLE, field.TYPE_FLOAT):
                out[field.name] = np.array(value, dtype=np.float64)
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
    data = _message_dict(message)
    if schema_name.startswith(S.PROTO_PACKAGE + "."):
        n, k = data.get("particles", 0), data.get("waypoints", 0)
        for (name, field), shape in _SHAPES.items():
            if name == schema_name and field in data:
                data[field] = data[field].reshape(tuple({"n": n, "k": k}.get(d, d) for d in shape))
        if schema_name == "psoviz.Swarm":
            data["terms"] = {t["name"]: t["values"] for t in data["terms"]}
        elif schema_name == "psoviz.Metrics":
            data.update({v["name"]: v["value"] for v in data.pop("other")})
        elif schema_name == "psoviz.Run":
            data["scenario"] = json.loads(data["scenario_json"]) if data["scenario_json"] else {}
            data["start"], data["goal"] = data["start"].reshape(2), data["goal"].reshape(2)
    elif schema_name == "foxglove.PointCloud":
        data = _point_cloud(message)
    return data


def _point_cloud(message: Any) -> dict[str, Any]:
    """A foxglove.PointCloud as one array per field."""
    stride = message.point_stride
    raw = np.frombuffer(message.data, dtype=np.uint8)
    count = len(raw) // stride if stride else 0
    rows = raw[: count * stride].reshape(count, stride)
    out: dict[str, Any] = {"frame_id": message.frame_id}
    for field in message.fields:
        dtype = np.dtype(_POINT_TYPES.get(field.type, "u1"))
        out[field.name] = rows[:, field.offset : field.offset + dtype.itemsize].copy().view(dtype).reshape(count)
    return out
