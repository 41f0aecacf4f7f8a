"""Reading psoviz MCAP recordings back: decoded records in order, the run, a summary.

Usage::

    from psoviz.formats.mcap.reader import iter_records, mcap_info

    for record in iter_records("run.mcap", topics=["/psoviz/swarm"]):
        record.iteration, record.data["positions"]  # (n, K, 2) float64, exactly as recorded

    mcap_info("run.mcap")["complete"]

Messages are decoded with the schemas embedded in the file, not with psoviz's
own definitions, by :mod:`psoviz.formats.mcap.decode` (packed doubles become
read-only numpy views of the message bytes). Records stream: one chunk is in
memory at a time.

Every problem with the file (missing, not MCAP, truncated, corrupt, an MCAP
that psoviz did not write) raises :class:`~psoviz.errors.RecordingError` with
one line naming the path.
"""

from __future__ import annotations

import os
import struct
import zlib
from pathlib import Path
from typing import Any, BinaryIO, Iterable, Iterator, NamedTuple

from ...errors import RecordingError, unreadable
from ...optimizers.registry import DEFAULT, recorded_settings
from ..failures import short_reason
from . import schema as S
from .decode import ProtoTypes, psoviz_layout

__all__ = ["McapRecording", "Record", "iter_records", "mcap_info", "open_mcap", "read_metadata", "read_run",
           "run_optimizer"]

_MAGIC = b"\x89MCAP0\r\n"
_FOOTER_OPCODE = 0x02
_CHUNK_OPCODE = 0x06
_FOOTER_SIZE = 1 + 8 + 8 + 8 + 4  # opcode, length, summary_start, summary_offset_start, summary_crc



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

            self._reader = SeekingReader(self._file, validate_crcs=True)
            self.header = self._reader.get_header()
            self.summary = self._reader.get_summary()
        except RecordingError:
            self.close()
            raise
        except ImportError as exc:
            self.close()
            raise RecordingError(f"reading MCAP needs the packages mcap and protobuf ({exc.name} is missing)") from None
        except Exception as exc:  # noqa: BLE001 - any failure to parse the index is a corrupt file
            self.close()
            raise RecordingError(f"{self.path}: corrupt MCAP file ({short_reason(exc)})") from None
        topics = {c.topic: c for c in (self.summary.channels.values() if self.summary else ())}
        self.channels = topics
        self._types: dict[int, ProtoTypes] = {}  # schema id -> its message layouts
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

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, Any, bytes]]:
        """(topic, iteration, schema, raw bytes) in log-time (iteration) order, file order within one."""
        wanted = None if topics is None else list(topics)
        try:
            for schema, channel, message in self._reader.iter_messages(topics=wanted, log_time_order=True):
                yield channel.topic, message.log_time // S.MCAP_NS_PER_ITERATION, schema, message.data
        except RecordingError:
            raise
        except Exception as exc:  # noqa: BLE001 - CRC mismatch, bad compression, cut-off chunk
            raise RecordingError(f"{self.path}: the file is damaged ({short_reason(exc)})") from None

    def decode(self, topic: str, schema: Any, data: bytes) -> dict[str, Any]:
        """One message's fields as plain data and arrays (see :func:`~.decode.psoviz_layout`)."""
        channel = self.channels.get(topic)
        if schema is None or schema.encoding != "protobuf" or (channel and channel.message_encoding != "protobuf"):
            return {"bytes": data}
        if schema.id not in self._types:
            self._types[schema.id] = ProtoTypes.parse(schema.data, self.path)
        try:
            return psoviz_layout(schema.name, self._types[schema.id].decode(schema.name, data))
        except RecordingError:
            raise
        except Exception as exc:  # noqa: BLE001 - malformed wire data
            raise RecordingError(f"{self.path}: undecodable {topic} message ({short_reason(exc)})") from None

    def records(self, topics: Iterable[str] | None = None) -> Iterator[Record]:
        """Decoded records in log-time (iteration) order, file order within an iteration."""
        for topic, iteration, schema, data in self.messages(topics):
            yield Record(topic, iteration, self.decode(topic, schema, data))

    def run(self) -> dict[str, Any]:
        """The ``/psoviz/run`` message: scenario (as a dict), seed, versions, optimum, ..."""
        if self._run is None:
            found = next(iter(self.records([S.TOPIC_RUN])), None)
            if found is None:
                raise RecordingError(f"{self.path}: the psoviz recording has no {S.TOPIC_RUN} message")
            self._run = found.data
        return self._run

    def metadata(self, name: str = S.MCAP_RUN_METADATA) -> dict[str, str]:
        """The Metadata record ``name`` ({} if there is none): ``psoviz.run``, written at close, or
        ``psoviz.resume``, a resumed run's parent, iteration and changes."""
        try:
            for record in self._reader.iter_metadata():
                if record.name == name:
                    return dict(record.metadata)
        except Exception as exc:  # noqa: BLE001
            raise RecordingError(f"{self.path}: corrupt MCAP metadata ({short_reason(exc)})") from None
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

    def check_chunks(self) -> int:
        """Decompress every chunk and check its CRC; the number of chunks, or a RecordingError.

        ``info`` reads only the index and the first and last chunks, which cannot tell a
        damaged chunk in the middle. Records are not parsed (docs/recording-format.md gives a
        one-off timing).
        """
        from mcap.records import Chunk
        from mcap.data_stream import ReadDataStream
        from mcap.stream_reader import get_chunk_data_stream

        chunks = sorted(self.summary.chunk_indexes if self.summary else (), key=lambda c: c.chunk_start_offset)
        for number, index in enumerate(chunks, 1):
            try:
                self._file.seek(index.chunk_start_offset)
                opcode, length = struct.unpack("<BQ", self._file.read(9))
                if opcode != _CHUNK_OPCODE or length + 9 != index.chunk_length:
                    raise ValueError("no chunk record where the index points")
                get_chunk_data_stream(Chunk.read(ReadDataStream(self._file)), validate_crc=True)
            except Exception as exc:  # noqa: BLE001 - CRC mismatch, bad compression, cut-off record
                raise RecordingError(f"{self.path}: the file is damaged: chunk {number} of {len(chunks)} "
                                     f"(at byte {index.chunk_start_offset}): {short_reason(exc)}") from None
        return len(chunks)

    def verify(self) -> int:
        """Read and check every chunk (CRCs, decompression, decoding); the number of messages."""
        return sum(1 for _ in self.records())

    def info(self) -> dict[str, Any]:
        """What ``psoviz info`` shows; see :func:`mcap_info`. Every chunk is checked first."""
        self.check_chunks()
        run = self.run()
        meta = self.metadata()
        final = self.final_summary()
        counts = self.message_counts()
        schemas = {c.topic: (self.summary.schemas[c.schema_id].name if c.schema_id else "") for c in self.summary.channels.values()}
        encodings = {c.topic: c.message_encoding for c in self.summary.channels.values()}
        complete = meta.get("complete") == "true" and bool(final and final.get("complete"))
        return {
            "file": str(self.path),
            "bytes": self.path.stat().st_size,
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
            **run_optimizer(run),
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


def run_optimizer(run: dict[str, Any]) -> dict[str, Any]:
    """``optimizer`` and ``optimizer_settings`` of a ``/psoviz/run`` message.

    Recordings from before Run had these fields were all made by psoviz's own planner.
    """
    return {"optimizer": run.get("optimizer") or DEFAULT,
            "optimizer_settings": recorded_settings(run.get("optimizer_settings_json"))}


def mcap_info(path: str | os.PathLike[str]) -> dict[str, Any]:
    """A recording at a glance: scenario, seed, particles, iterations recorded, final gbest cost
    and path length, complete or interrupted, channels with message counts, file size.

    Checks every chunk's CRC (:meth:`McapRecording.check_chunks`), then reads the index and the
    first and last chunks; :meth:`McapRecording.verify` also decodes every message.
    """
    with McapRecording(path) as recording:
        return recording.info()


# --- validation --------------------------------------------------------------------------


def _open_checked(path: Path) -> BinaryIO:
    """Open the file if it looks like a whole MCAP: magic at both ends, a footer whose CRC matches."""
    try:
        file = open(path, "rb")
    except OSError as exc:
        raise RecordingError(unreadable(path, exc, "an .mcap file")) from None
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
