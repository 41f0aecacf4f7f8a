"""The Rerun recording (.rrd): schema, recorder, static scene, blueprints, reader, diff.

The functions here are what :data:`psoviz.formats.FORMATS` dispatches to; each imports
its module (and rerun) on first use.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ...errors import RecordingError

__all__ = ["check", "summary", "diff"]


def summary(path: Path) -> dict[str, Any]:
    """The format-independent facts ``psoviz info`` shows (see :func:`psoviz.formats.info.recording_info`)."""
    from .reader import rrd_info

    raw = rrd_info(path)
    if not raw["psoviz"]:
        from .schema import CONTENDERS

        if any(entity.startswith(f"{CONTENDERS}/") for entity in raw["entities"]):
            raise RecordingError(f"{path}: a comparison of several runs (psoviz compare, diff --view): look at it with "
                                 "psoviz view or psoviz render; psoviz info reads one run's file, e.g. its .mcap")
        raise RecordingError(f"{path}: a Rerun recording, but not one psoviz wrote (no run status)")
    return {
        **{key: raw[key] for key in ("scenario", "seed", "particles", "waypoints", "record_every",
                                     "iterations", "iterations_recorded", "stop_reason", "gbest_cost",
                                     "gbest_length", "optimal_length", "collision_free", "status",
                                     "optimizer", "optimizer_settings")},
        "streams": {entity: row["rows"] for entity, row in raw["entities"].items()},
    }


def diff(a: Path, b: Path, **tolerances: Any) -> Any:
    """:func:`psoviz.formats.rrd.diff.diff_rrd`."""
    from .diff import diff_rrd

    return diff_rrd(a, b, **tolerances)


def check(path: Path) -> None:
    """A RecordingError unless ``path`` is one whole Rerun stream (:mod:`.framing`)."""
    from .reader import checked_framing

    checked_framing(path)
