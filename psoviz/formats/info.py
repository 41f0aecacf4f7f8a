"""``psoviz info``: one summary for either kind of recording."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import RecordingError
from ..outputs import printable

__all__ = ["recording_info", "format_info"]


def recording_info(path: Path) -> dict[str, Any]:
    """The same keys for .mcap and .rrd: scenario, seed, particles, iterations, status, final gbest, streams, size."""
    if not path.exists():
        raise RecordingError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix == ".mcap":
        from .mcap.reader import mcap_info

        raw = mcap_info(path)
        streams = {c["topic"]: c["messages"] for c in raw["channels"]}
        status = "complete" if raw["complete"] else "interrupted"
        gbest_length = raw["path_length"]
    elif suffix == ".rrd":
        from .rrd.reader import rrd_info

        raw = rrd_info(path)
        if not raw["psoviz"]:
            raise RecordingError(f"{path}: a Rerun recording, but not one psoviz wrote (no run status)")
        streams = {entity: row["rows"] for entity, row in raw["entities"].items()}
        status = raw["status"]
        gbest_length = raw["gbest_length"]
    else:
        raise RecordingError(f"{path}: expected a .mcap or .rrd recording")
    return {
        "file": str(path),
        "format": suffix[1:],
        "bytes": path.stat().st_size,
        "scenario": raw["scenario"],
        "seed": raw["seed"],
        "particles": raw["particles"],
        "waypoints": raw["waypoints"],
        "record_every": raw["record_every"],
        "iterations": raw["iterations"],
        "iterations_recorded": raw["iterations_recorded"],
        "status": status,
        "complete": status == "complete",
        "stop_reason": raw["stop_reason"],
        "gbest_cost": raw["gbest_cost"],
        "gbest_length": gbest_length,
        "optimal_length": raw["optimal_length"],
        "collision_free": raw["collision_free"],
        "streams": streams,
    }


def _value(value: Any) -> str:
    if value is None:
        return "unknown"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def format_info(info: dict[str, Any]) -> str:
    kind = "channels" if info["format"] == "mcap" else "entities"
    lines = [
        f"{printable(info['file'])} ({info['format']}, {info['bytes']:,} bytes)",
        f"  scenario        {printable(_value(info['scenario']))}, seed {_value(info['seed'])}",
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
