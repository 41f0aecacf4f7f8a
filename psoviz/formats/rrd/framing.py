"""Is an ``.rrd`` file one whole Rerun stream? Its framing, checked without decoding a chunk.

Rerun's own reader is lenient: it reads a file cut inside its footer, ignores bytes after the end
of the stream ("trailing bytes in rrd stream", logged, not raised) and reads a file concatenated
to itself as one recording (measured, rerun-sdk 0.41). So psoviz walks the framing first:

* a 12-byte stream header: ``RRF2``, the writer's version (4 bytes), options (compression,
  serializer, 2 reserved);
* messages, each a 16-byte header (kind and payload length, little-endian u64) and its payload:
  kinds 1 (store info), 2 (chunk), 3 (blueprint activation), then 0 (end of stream);
* after the end: nothing, or the 32-byte stream footer that points at the end message's
  payload (offset, length, a checksum, ``RRF2FOOT``, an entry count) and ends the file.

A file that stops at a message boundary without an end message is what a killed run leaves:
readable, reported as not ended (:attr:`Framing.ended`). Anything else is refused in one line.
Only the headers are read (a seek per message): about 1 ms for a 100 MB file (see
docs/recording-format.md).
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from ...errors import RecordingError
from ..failures import failure

__all__ = ["Framing", "check_framing"]

_MAGIC = b"RRF2"
_HEADER = 12  # magic, version, options
_MESSAGE = struct.Struct("<QQ")  # kind, payload length
_END, _KINDS = 0, frozenset({1, 2, 3})
_FOOTER = struct.Struct("<QQI8sI")  # payload offset, payload length, checksum, magic, entries
_FOOTER_MAGIC = b"RRF2FOOT"
_COMPRESSIONS, _SERIALIZERS = frozenset({0, 1}), frozenset({1, 2})  # off/LZ4; MsgPack/Protobuf


@dataclass(frozen=True)
class Framing:
    """What the walk found: messages before the end, whether the stream ended, its footer."""

    messages: int
    ended: bool  # an end-of-stream message was read (a finished file); False for a killed run's
    footer: bool


def check_framing(path: Path) -> Framing:
    """The framing of ``path``, or a :class:`RecordingError` saying where it breaks."""
    try:
        with open(path, "rb") as stream:
            size = os.fstat(stream.fileno()).st_size
            _check_header(path, stream.read(_HEADER))
            return _walk(path, stream, size)
    except RecordingError:  # an OSError too: it is already the one line to show
        raise
    except OSError as exc:
        raise failure(path, f"cannot read ({exc.strerror or exc})") from None


def _check_header(path: Path, header: bytes) -> None:
    if len(header) < _HEADER:
        raise failure(path, f"too small to be a Rerun recording ({len(header)} bytes)")
    if header[:4] != _MAGIC:
        raise failure(path, "not a readable Rerun recording (it does not start with RRF2)")
    if header[8] not in _COMPRESSIONS or header[9] not in _SERIALIZERS:
        raise failure(path, f"not a readable Rerun recording (unknown stream options {header[8:12].hex()})")


def _walk(path: Path, stream: BinaryIO, size: int) -> Framing:
    """Message headers from byte 12 to the end of the stream, then what follows it."""
    position, messages = _HEADER, 0
    while position < size:
        header = stream.read(_MESSAGE.size)
        if header[:4] == _MAGIC:
            raise failure(path, f"is damaged: a second Rerun stream starts at byte {position} "
                                "(two recordings concatenated into one file?)")
        if len(header) < _MESSAGE.size:
            raise _cut(path, size, f"inside the header of message {messages + 1}")
        kind, length = _MESSAGE.unpack(header)
        if kind != _END and kind not in _KINDS:
            raise failure(path, f"is damaged: no Rerun message at byte {position} (kind {kind})")
        end = position + _MESSAGE.size + length
        if end > size:
            raise _cut(path, size, f"inside message {messages + 1}, which needs {end - size} more bytes")
        if kind == _END:
            return Framing(messages, ended=True, footer=_check_tail(path, stream, end, length, size))
        messages += 1
        position = stream.seek(end)
    return Framing(messages, ended=False, footer=False)


def _check_tail(path: Path, stream: BinaryIO, end: int, length: int, size: int) -> bool:
    """After the end message: nothing, or exactly the stream footer pointing back at it."""
    if end == size:
        return False
    stream.seek(end)
    tail = stream.read(_FOOTER.size + 4)
    if tail[:4] == _MAGIC:
        raise failure(path, f"is damaged: a second Rerun stream starts at byte {end} "
                            "(two recordings concatenated into one file?)")
    if len(tail) < _FOOTER.size:
        raise _cut(path, size, "inside its footer")
    offset, footer_length, _checksum, magic, _entries = _FOOTER.unpack(tail[:_FOOTER.size])
    if magic != _FOOTER_MAGIC or offset != end - length or footer_length != length:
        raise failure(path, f"is damaged: {size - end} bytes after the end of the Rerun stream (byte {end}) "
                            "are not its footer")
    if len(tail) > _FOOTER.size:
        after = end + _FOOTER.size
        if tail[_FOOTER.size:] == _MAGIC:
            raise failure(path, f"is damaged: a second Rerun stream starts at byte {after}, after the end of the "
                                "first (two recordings concatenated into one file?)")
        raise failure(path, f"is damaged: {size - after} trailing bytes from byte {after}, after the end of the recording")
    return True


def _cut(path: Path, size: int, where: str) -> RecordingError:
    return failure(path, f"is damaged: cut short at byte {size}, {where} (truncated, or still being written)")
