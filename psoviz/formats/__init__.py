"""Recorders: sinks that turn a run's snapshots into files and live views.

:func:`build_recorders` is the one place that turns output options into sinks;
the heavy libraries (rerun, mcap) are imported only when a sink is built.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import RecordingError
from ..outputs import check_outputs, file_stem

__all__ = ["build_recorders"]


def build_recorders(
    out_dir: Path,
    name: str,
    *,
    rrd: bool = True,
    mcap: bool = True,
    spawn: bool = False,
    connect: str | None = None,
    record_every: int = 1,
) -> list[Any]:
    """The sinks for one run: ``<out_dir>/<stem>.rrd`` and ``.mcap`` as asked.

    ``stem`` is :func:`~psoviz.outputs.file_stem` of the scenario ``name``: the files stay in
    ``out_dir`` whatever the name holds. Every path is checked before the run starts.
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
    sinks: list[Any] = []
    if rrd or spawn or connect:
        from .rrd.recorder import RerunRecorder

        sinks.append(
            RerunRecorder(rrd_path, spawn=spawn, connect=connect,
                          record_every=record_every)
        )
    if mcap:
        from .mcap.recorder import McapRecorder

        sinks.append(McapRecorder(mcap_path, record_every=record_every))
    return sinks
