"""The MCAP recording (.mcap): schema, encoders, recorder, decoder, reader, diff.

The functions here are what :data:`psoviz.formats.FORMATS` dispatches to; each imports
its module (and the mcap library) on first use.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["check", "summary", "diff"]


def summary(path: Path) -> dict[str, Any]:
    """The format-independent facts ``psoviz info`` shows (see :func:`psoviz.formats.info.recording_info`)."""
    from .reader import mcap_info

    raw = mcap_info(path)
    return {
        **{key: raw[key] for key in ("scenario", "seed", "particles", "waypoints", "record_every",
                                     "iterations", "iterations_recorded", "stop_reason", "gbest_cost",
                                     "optimal_length", "collision_free", "optimizer", "optimizer_settings")},
        "status": "complete" if raw["complete"] else "interrupted",
        "gbest_length": raw["path_length"],
        "streams": {c["topic"]: c["messages"] for c in raw["channels"]},
    }


def diff(a: Path, b: Path, **tolerances: Any) -> Any:
    """:func:`psoviz.formats.mcap.diff.diff_mcap`."""
    from .diff import diff_mcap

    return diff_mcap(a, b, **tolerances)


def check(path: Path) -> None:
    """A RecordingError unless ``path`` is a whole psoviz MCAP whose every chunk passes its CRC."""
    from .reader import McapRecording

    with McapRecording(path) as recording:
        recording.check_chunks()
