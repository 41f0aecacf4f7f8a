"""Recorders: sinks that turn a run's snapshots into files and live views.

:func:`build_recorders` is the one place that turns output options into sinks;
the heavy libraries (rerun, mcap) are imported only when a sink is built.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import RecordingError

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
    """The sinks for one run: ``<out_dir>/<name>.rrd`` and ``.mcap`` as asked."""
    if rrd or mcap:
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RecordingError(f"{out_dir}: cannot create the output directory ({exc.strerror})") from None
    sinks: list[Any] = []
    if rrd or spawn or connect:
        from .rerun_sink import RerunRecorder

        sinks.append(
            RerunRecorder(out_dir / f"{name}.rrd" if rrd else None, spawn=spawn, connect=connect,
                          record_every=record_every)
        )
    if mcap:
        from .mcap_sink import McapRecorder

        sinks.append(McapRecorder(out_dir / f"{name}.mcap", record_every=record_every))
    return sinks
