"""Where a run's files go: file stems from scenario names, exclusive temporary files, atomic renames.

A scenario's ``name`` is a label written by whoever wrote the YAML: it may hold ``/``, ``..``,
newlines or NUL. Files are named after :func:`file_stem` of it, which always stays one plain file
name inside the output directory (:func:`psoviz.text.printable` is what reaches a terminal).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import unicodedata
from pathlib import Path
from typing import Iterable

from .errors import RecordingError

__all__ = ["file_stem", "check_outputs", "PartialFile", "write_atomically"]

# Bytes, not characters: most file systems cap a name at 255 bytes, and the stem still gets a
# suffix (".mcap", "-figures") and, while written, a random part and ".partial".
_MAX_STEM_BYTES = 160


def _unsafe(ch: str) -> bool:
    # Control and format characters (newline, NUL, ESC, bidi overrides) and both path separators.
    return ch in "/\\" or unicodedata.category(ch)[0] == "C"


def file_stem(name: str) -> str:
    """A file stem for a scenario name: separators and control characters become ``_``.

    Leading dots and spaces go too, so the stem is never ``..``, hidden or empty. A safe name
    (``three_obstacles``, ``my run``) is returned unchanged.
    """
    stem = "".join("_" if _unsafe(ch) else ch for ch in name).lstrip(". ").rstrip()
    encoded = stem.encode("utf-8")
    if len(encoded) > _MAX_STEM_BYTES:
        stem = encoded[:_MAX_STEM_BYTES].decode("utf-8", errors="ignore").rstrip()
    return stem or "scenario"


def check_outputs(paths: Iterable[Path]) -> None:
    """Fail before a run starts if a recording could not be put at one of ``paths``."""
    for path in paths:
        if path.is_dir():
            raise RecordingError(f"cannot write recording {path}: it is a directory")


def _umask() -> int:
    """The process's umask, read without setting it (os.umask would race other threads)."""
    with contextlib.suppress(OSError, ValueError, StopIteration):
        with open("/proc/self/status") as status:
            return int(next(line for line in status if line.startswith("Umask:")).split()[1], 8)
    return 0o022


class PartialFile:
    """A file written under a unique temporary name beside ``path``, renamed onto it at the end.

    The temporary file is created exclusively (``O_EXCL``: a planted symlink or file of the
    same name is never opened) with a random part in its name (``run.mcap.k3v9x1.partial``), so
    runs writing the same ``path`` at once never share one. :meth:`commit` renames it
    atomically: a reader sees the old file or the new one, whole; of two runs the last wins.
    """

    def __init__(self, path: Path):
        self.path = path
        try:
            self.fd, name = tempfile.mkstemp(dir=path.parent, prefix=f"{path.name}.", suffix=".partial")
        except OSError as exc:
            if not path.parent.is_dir():
                raise RecordingError(
                    f"cannot write recording {path}: directory {path.parent} does not exist"
                ) from None
            raise RecordingError(f"cannot write recording {path}: {exc.strerror or exc}") from None
        self.temp = Path(name)
        created = os.fstat(self.fd)
        self._identity = (created.st_dev, created.st_ino)  # what commit() renames, and nothing else
        # mkstemp makes it 0600; a recording is an ordinary file, readable as the umask allows.
        with contextlib.suppress(OSError):
            os.fchmod(self.fd, 0o666 & ~_umask())

    @property
    def writer_path(self) -> Path:
        """A path for a writer that takes only a path (Rerun's FileSink): the open file itself.

        ``/proc/self/fd/N`` (Linux) opens the file mkstemp created even if its name has been
        replaced since; elsewhere, the temporary name.
        """
        proc = Path(f"/proc/self/fd/{self.fd}")
        return proc if self.fd >= 0 and proc.exists() else self.temp

    def release_fd(self) -> int:
        """The open descriptor, for a writer that takes over closing it."""
        fd, self.fd = self.fd, -1
        return fd

    def close_fd(self) -> None:
        if self.fd >= 0:
            with contextlib.suppress(OSError):
                os.close(self.fd)
            self.fd = -1

    def commit(self) -> None:
        """Rename the finished file onto ``path``, if the temporary name still holds it."""
        self.close_fd()
        try:
            found = os.lstat(self.temp)
        except OSError:
            found = None
        if found is None or (found.st_dev, found.st_ino) != self._identity:
            raise RecordingError(f"cannot write recording {self.path}: its temporary file {self.temp} "
                                 "was removed or replaced while the run wrote it")
        try:
            os.replace(self.temp, self.path)
        except OSError as exc:
            self.discard()
            raise RecordingError(f"cannot write recording {self.path}: {exc.strerror or exc}") from None

    def discard(self) -> None:
        """Remove the temporary file; ``path`` is left as it was."""
        self.close_fd()
        with contextlib.suppress(OSError):
            found = os.lstat(self.temp)
            if (found.st_dev, found.st_ino) == self._identity:  # never someone else's file
                self.temp.unlink()


def write_atomically(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` the way recordings are written: a unique temporary file, created
    exclusively beside it (a planted symlink is never followed), renamed onto ``path`` when whole."""
    path = Path(path)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".partial")
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
        os.chmod(temporary, 0o666 & ~_umask())  # mkstemp's 0600 would make a figure private
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        raise
    return path

