"""Rerun's FileSink writes into a pipe; psoviz copies the pipe into the file and sees its errors.

Why: given a file, Rerun's file-writer thread meets a full disk in Rust. It logs 2-5 coloured
lines on stderr, stops writing and the SDK only says "File-writer thread shut down
prematurely" at the next flush, naming no file. Written through a pipe, Rerun's writes
always succeed, and the write to the disk is a Python ``os.write`` whose ``OSError``
(ENOSPC, EIO, EFBIG) the recorder reports in one line, naming the file.

Why not ``RecordingStream.binary_stream()``: in rerun-sdk 0.41 every ``read()`` returns a
whole RRD stream of its own (``RRF2`` header, the messages, an end message and an
``RRF2FOOT`` footer), so reading it in blocks gives a file of many concatenated streams,
which ``rerun rrd verify`` rejects ("Corrupt RRD manifest"); read once at the end it holds
the whole recording in memory (measured). A pipe keeps Rerun's own single stream, byte for
byte what the FileSink writes to a file, and memory flat (the pipe's 1 MiB buffer applies
back-pressure to Rerun's writer thread).

Linux only (the FileSink is given ``/proc/self/fd/N`` of the pipe's write end):
:func:`pipe_available` says whether it can be used.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import select
import struct
import termios
import threading
import time
from pathlib import Path

__all__ = ["PipeDrain", "pipe_available"]

_READ = 1 << 20  # bytes read from the pipe at a time
_PIPE_BYTES = 1 << 20  # the pipe's buffer: Linux's default pipe-max-size for a user
_write = os.write  # the one write to the disk: tests put a full disk here
_FINISH_TIMEOUT = 120.0  # seconds Rerun may take to write its last bytes after disconnect


def pipe_available() -> bool:
    """Whether a writer given a path can be handed a pipe here (``/proc/self/fd``)."""
    return Path("/proc/self/fd").is_dir()


class PipeDrain:
    """A pipe whose write end Rerun opens by path, copied by a thread into ``target`` (an fd).

    After the first failed write the thread keeps reading and drops the bytes, so Rerun's
    writer never blocks or fails; :attr:`error` holds that first ``OSError``.
    """

    def __init__(self, target: int):
        self._target = target
        self._read, self._write = os.pipe()
        os.set_blocking(self._read, False)
        # A larger buffer than the default 64 KiB: Rerun's writer blocks less often while this
        # thread waits for the GIL, and what it holds meanwhile stays in the pipe, bounded.
        with contextlib.suppress(OSError, AttributeError):
            fcntl.fcntl(self._write, fcntl.F_SETPIPE_SZ, _PIPE_BYTES)
        self.error: OSError | None = None
        self._lock = threading.Lock()  # held while bytes are out of the pipe but not yet written
        self._thread = threading.Thread(target=self._run, name="psoviz-rrd-drain", daemon=True)
        self._thread.start()

    @property
    def writer_path(self) -> Path:
        """The path Rerun's FileSink opens: the pipe's write end."""
        return Path(f"/proc/self/fd/{self._write}")

    def sync(self) -> None:
        """Return once every byte Rerun has put in the pipe so far is written to the file."""
        while self._thread.is_alive():
            with self._lock:  # the thread reads only under the lock, and writes before releasing it
                if _pending(self._read) == 0:
                    return
            time.sleep(0.001)

    def finish(self) -> OSError | None:
        """After Rerun has closed its end: copy the rest, stop the thread; the first error."""
        with contextlib.suppress(OSError):
            os.close(self._write)
        self._thread.join(_FINISH_TIMEOUT)
        if self._thread.is_alive():  # Rerun still holds the pipe: never close it under the thread
            return self.error or OSError(f"Rerun did not finish writing within {_FINISH_TIMEOUT:g} s")
        with contextlib.suppress(OSError):
            os.close(self._read)
        return self.error

    def _run(self) -> None:
        poller = select.poll()
        poller.register(self._read, select.POLLIN | select.POLLHUP)
        while True:
            poller.poll()
            with self._lock:
                if not self._copy_available():
                    return

    def _copy_available(self) -> bool:
        """Copy what the pipe holds now; False at the end of the stream (every writer closed)."""
        while True:
            try:
                data = os.read(self._read, _READ)
            except BlockingIOError:
                return True
            if not data:
                return False
            if self.error is None:
                self._write_all(data)

    def _write_all(self, data: bytes) -> None:
        view = memoryview(data)
        try:
            while view:
                view = view[_write(self._target, view):]
        except OSError as exc:
            self.error = exc


def _pending(fd: int) -> int:
    """Bytes waiting in the pipe (FIONREAD)."""
    return struct.unpack("i", fcntl.ioctl(fd, termios.FIONREAD, b"\0\0\0\0"))[0]
