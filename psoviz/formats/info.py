"""``psoviz info``: one summary, the same keys for every format of recording."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..errors import RecordingError
from ..text import printable
from . import FORMATS, format_of

__all__ = ["recording_info", "format_info"]


def recording_info(path: Path) -> dict[str, Any]:
    """The same keys for every format: scenario, seed, particles, iterations, status, final gbest, streams, size."""
    if not path.exists():
        raise RecordingError(f"{path}: no such file")
    kind = format_of(path)
    facts = kind.summary(path)
    return {
        "file": str(path),
        "format": kind.name,
        "bytes": path.stat().st_size,
        **{key: facts[key] for key in ("scenario", "seed", "particles", "waypoints", "record_every", "iterations",
                                       "iterations_recorded", "status")},
        "complete": facts["status"] == "complete",
        **{key: facts[key] for key in ("stop_reason", "gbest_cost", "gbest_length", "optimal_length",
                                       "collision_free", "optimizer", "optimizer_settings", "streams")},
    }


def _value(value: Any) -> str:
    if value is None:
        return "unknown"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def format_info(info: dict[str, Any]) -> str:
    kind = FORMATS[f".{info['format']}"].streams
    lines = [
        f"{printable(info['file'])} ({info['format']}, {info['bytes']:,} bytes)",
        f"  scenario        {printable(_value(info['scenario']))}, seed {_value(info['seed'])}",
        f"  optimizer       {printable(_value(info['optimizer']))}"
        + (f" {printable(json.dumps(info['optimizer_settings'], sort_keys=True))}" if info["optimizer_settings"] else ""),
        f"  swarm           {_value(info['particles'])} particles x {_value(info['waypoints'])} waypoints",
        f"  iterations      {_value(info['iterations'])} run, {_value(info['iterations_recorded'])} recorded"
        + (f" (every {info['record_every']})" if info.get("record_every", 1) not in (None, 1) else ""),
        f"  status          {info['status']}" + (f" ({info['stop_reason']})" if info["stop_reason"] else ""),
        f"  final gbest     cost {_value(info['gbest_cost'])}, path length {_value(info['gbest_length'])}"
        f" (optimum {_value(info['optimal_length'])})",
        f"  {kind}:",
    ]
    width = max((len(k) for k in info["streams"]), default=0)
    lines += [f"    {name:{width}}  {count:>7}" for name, count in info["streams"].items()]
    return "\n".join(lines)
