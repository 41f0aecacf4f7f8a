"""Recording formats: one table from file suffix to format, and the sinks a run writes.

Each format is a package with its schema, recorder, reader and diff (:mod:`.rrd`,
:mod:`.mcap`); what does not depend on the format is beside them (:mod:`.compare`, the
diff report; :mod:`.lifecycle`, the recorders' shared file handling). :data:`FORMATS` is
the one place that maps a suffix to a format: ``psoviz info``, ``diff``, ``view`` and
``render`` all go through :func:`format_of`. :func:`build_recorders` is the one place that
turns output options into sinks. The heavy libraries (rerun, mcap) are imported only when
a format's function or a sink is used.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ..errors import InputError, RecordingError
from ..outputs import check_outputs, file_stem
from . import mcap, rrd
from .compare import DEFAULT_ATOL, DEFAULT_RTOL, DiffReport

__all__ = ["FORMATS", "Format", "build_recorders", "diff_recordings", "format_of"]


@dataclass(frozen=True)
class Format:
    """What psoviz does with one kind of recording."""

    name: str  # "rrd", "mcap": the suffix without its dot
    streams: str  # what ``psoviz info`` lists per stream: "entities" or "channels"
    summary: Callable[[Path], dict[str, Any]]  # the facts ``psoviz info`` shows
    diff: Callable[..., DiffReport]  # (a, b, rtol=, atol=, strict=)
    renders: bool  # ``psoviz render`` draws it with the headless viewer
    check: Callable[[Path], None]  # a RecordingError unless the file can be read whole


FORMATS: dict[str, Format] = {
    ".mcap": Format("mcap", "channels", mcap.summary, mcap.diff, renders=False, check=mcap.check),
    ".rrd": Format("rrd", "entities", rrd.summary, rrd.diff, renders=True, check=rrd.check),
}


def format_of(path: Path) -> Format:
    """The format of ``path`` by its suffix; an :class:`~psoviz.errors.InputError` naming it otherwise."""
    found = FORMATS.get(Path(path).suffix.lower())
    if found is None:
        raise InputError(f"{path}: expected a {' or '.join(FORMATS)} recording")
    return found


def diff_recordings(a: str | Path, b: str | Path, *, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
                    strict: bool = False) -> DiffReport:
    """Compare two recordings of the same format (two .mcap or two .rrd files).

    Raises :class:`~psoviz.errors.RecordingError` (exit code 2 in the CLI) when a file is
    missing, corrupt, truncated or not a psoviz recording, and
    :class:`~psoviz.errors.InputError` for negative tolerances or mixed formats.
    """
    if not (rtol >= 0 and atol >= 0):  # also refuses NaN
        raise InputError(f"tolerances must be non-negative numbers, got rtol={rtol}, atol={atol}")
    kinds = {FORMATS.get(Path(p).suffix.lower()) for p in (a, b)}
    if len(kinds) != 1 or None in kinds:
        raise InputError(f"diff compares two .mcap or two .rrd files, got {Path(a).name} and {Path(b).name}")
    return kinds.pop().diff(Path(a), Path(b), rtol=rtol, atol=atol, strict=strict)


def build_recorders(
    out_dir: Path,
    name: str,
    *,
    rrd: bool = True,
    mcap: bool = True,
    spawn: bool = False,
    connect: str | None = None,
    record_every: int = 1,
    mcap_metadata: dict[str, dict[str, str]] | None = None,
) -> list[Any]:
    """The sinks for one run: ``<out_dir>/<stem>.rrd`` and ``.mcap`` as asked.

    ``stem`` is :func:`~psoviz.outputs.file_stem` of the scenario ``name``: the files stay in
    ``out_dir`` whatever the name holds. Every path is checked before the run starts. The
    files are renamed into place together at the end, or all removed if one fails
    (:class:`~.lifecycle.CommitGroup`). ``mcap_metadata``: more Metadata records for the .mcap
    (e.g. ``psoviz.resume``).
    """
    stem = file_stem(name)
    rrd_path = out_dir / f"{stem}.rrd" if rrd else None
    mcap_path = out_dir / f"{stem}.mcap" if mcap else None
    check_outputs(p for p in (rrd_path, mcap_path) if p is not None)
    if rrd or mcap:
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RecordingError(f"{out_dir}: cannot create the output directory ({exc.strerror})") from None
    from .lifecycle import CommitGroup

    group = CommitGroup()
    sinks: list[Any] = []
    if rrd or spawn or connect:
        from .rrd.recorder import RerunRecorder

        sinks.append(
            RerunRecorder(rrd_path, spawn=spawn, connect=connect,
                          record_every=record_every, group=group)
        )
    if mcap:
        from .mcap.recorder import McapRecorder

        sinks.append(McapRecorder(mcap_path, record_every=record_every, group=group, metadata=mcap_metadata))
    return sinks
