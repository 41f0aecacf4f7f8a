"""Reading a psoviz ``.rrd`` back with Rerun's own reader (for ``psoviz info`` and tests).

Uses ``rerun.chunk.RrdReader`` and its DataFusion queries (``datafusion`` must be
installed). Every failure to read a file becomes a one-line
:class:`~psoviz.errors.RecordingError` naming the file.

Example::

    info = rrd_info("run.rrd")
    print(info["status"], info["iterations_recorded"], info["gbest_cost"])
"""

from __future__ import annotations

import os
import re
import warnings
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import RecordingError
from ...optimizers.registry import DEFAULT, recorded_settings
from ..failures import failure, first_line
from . import schema
from .framing import Framing, check_framing

__all__ = [
    "checked_framing",
    "gbest_cost_series",
    "recorded_iterations",
    "recorded_optimizer",
    "rrd_info",
    "open_rrd",
    "rrd_scenario",
    "run_status",
    "scenario_document",
    "scalar_series",
    "swarm_paths",
]

_SUMMARY_LINE = re.compile(r"^(?P<entity>\S+)\s+rows=(?P<rows>\d+)\s+static=(?P<static>True|False)\b")


@lru_cache(maxsize=32)
def _framing(path: Path, identity: tuple[int, int, int, int]) -> Framing:
    return check_framing(path)


def checked_framing(path: str | Path) -> Framing:
    """:func:`~.framing.check_framing` of ``path``, once per version of the file.

    Every reader of an .rrd goes through here first: Rerun's own reader takes a file cut in
    its footer, padded, or concatenated to itself for a whole one. ``info`` opens the file
    several times; the walk is done again only if the file changed (size, mtime, inode).
    """
    path = Path(path)
    try:
        found = path.stat()
    except FileNotFoundError:
        raise failure(path, "no such file") from None
    except OSError as exc:
        raise failure(path, f"cannot read ({exc.strerror or exc})") from None
    if path.is_dir():
        raise failure(path, "is a directory, expected a .rrd recording")
    return _framing(path, (found.st_dev, found.st_ino, found.st_size, found.st_mtime_ns))


def _reader(path: str | Path) -> Any:
    path = Path(path)
    checked_framing(path)
    import rerun as rr

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "no footer/manifest" on files not closed by the SDK
            reader = rr.chunk.RrdReader(path)
            recordings = reader.recordings()
    except Exception as exc:  # noqa: BLE001 - the reader raises RuntimeError/ValueError with its reason
        raise failure(path, f"not a readable Rerun recording ({first_line(exc)})") from None
    if not recordings:
        raise failure(path, "holds no Rerun recording (only blueprints?)")
    return reader


def open_rrd(path: str | Path) -> tuple[Any, Any]:
    """A checked reader of ``path`` and its first recording's store: the manifest (chunks load on
    demand), or everything read for a file with no footer (a run that was killed)."""
    reader = _reader(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                store = reader.store()
                store.schema()
            except Exception:  # noqa: BLE001 - no footer, no manifest: read it all
                store = reader.stream().collect()
    except Exception as exc:  # noqa: BLE001
        raise failure(Path(path), f"not a readable Rerun recording ({first_line(exc)})") from None
    return reader, store


def _store(path: str | Path, contents: str | list[str] | None = None) -> Any:
    """A materialized ChunkStore of the first recording, optionally only some entities."""
    path = Path(path)
    reader = _reader(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            stream = reader.stream()
            if contents is not None:
                stream = stream.filter(content=contents)
            return stream.collect()
    except Exception as exc:  # noqa: BLE001
        raise failure(path, f"cannot be read ({first_line(exc)})") from None


def _has_index(store: Any, index: str) -> bool:
    return any(column.name == index for column in store.schema().index_columns())


def _table(store: Any, path: Path, index: str | None, contents: str) -> Any:
    """An arrow table of ``contents``; None when the store has no ``index`` timeline at all."""
    if index is not None and not _has_index(store, index):
        return None
    try:
        return store.reader(index=index, contents=contents).to_arrow_table()
    except ImportError as exc:
        raise RecordingError(f"reading {path} needs the 'datafusion' package ({exc})") from None
    except Exception as exc:  # noqa: BLE001
        raise failure(path, f"cannot be queried ({first_line(exc)})") from None


def _column(table: Any, entity: str, component: str) -> list[Any] | None:
    name = f"/{entity}:{component}"
    return table.column(name).to_pylist() if table is not None and name in table.column_names else None


def _status_from(store: Any, path: Path) -> dict[str, Any]:
    table = _table(store, path, None, f"/{schema.RUN_STATUS}")
    status: dict[str, Any] = {}
    if table.num_rows:
        for field in schema.RUN_STATUS_FIELDS:
            values = _column(table, schema.RUN_STATUS, field)
            if values and values[-1]:
                status[field] = values[-1][0]
    if status:  # recordings from before runs named their optimizer were psoviz's planner's
        status.setdefault("optimizer", DEFAULT)
        status.setdefault("optimizer_settings", "{}")
    return status


def _series_from(store: Any, path: Path, entity: str) -> dict[int, float]:
    table = _table(store, path, schema.TIMELINE, f"/{entity}")
    values = _column(table, entity, "Scalars:scalars")
    if values is None:
        return {}
    iterations = table.column(schema.TIMELINE).to_pylist()
    return {int(i): float(v[0]) for i, v in zip(iterations, values) if v}


def _metric_entity(metric: str) -> str:
    return schema.metric_path(metric) if "/" not in metric else metric.strip("/")


def run_status(path: str | Path) -> dict[str, Any]:
    """The static ``run/status`` values (``schema.RUN_STATUS_FIELDS``); empty for a non-psoviz file."""
    path = Path(path)
    return _status_from(_store(path, f"/{schema.RUN_STATUS}"), path)


def recorded_optimizer(path: str | Path) -> dict[str, Any] | None:
    """The recording property ``optimizer`` as ``{"name": ..., "settings": {...}}``; None when not recorded."""
    path = Path(path)
    entity = f"__properties/{schema.OPTIMIZER_PROPERTY}"
    table = _table(_store(path, f"/{entity}"), path, None, f"/{entity}")

    def column(field: str) -> list[Any] | None:  # properties' columns are named property:NAME:FIELD
        name = f"property:{schema.OPTIMIZER_PROPERTY}:{field}"
        return table.column(name).to_pylist() if table is not None and name in table.column_names else None

    names, settings = column("name"), column("settings")
    if not names or not names[-1]:
        return None
    return {"name": names[-1][0], "settings": recorded_settings(settings[-1][0] if settings and settings[-1] else None)}


def scalar_series(path: str | Path, metric: str) -> dict[int, float]:
    """One time series (a name in ``schema.METRIC_NAMES`` or an entity path), iteration -> value.

    Values are float64, exactly as recorded.
    """
    path = Path(path)
    entity = _metric_entity(metric)
    return _series_from(_store(path, f"/{entity}"), path, entity)


def gbest_cost_series(path: str | Path) -> dict[int, float]:
    """The global best's cost at every recorded iteration."""
    return scalar_series(path, "gbest_cost")


def rrd_scenario(path: str | Path) -> dict[str, Any]:
    """The resolved scenario the run used (``Scenario.to_dict()``), from ``run/scenario``."""
    path = Path(path)
    data = scenario_document(_store(path, f"/{schema.RUN_SCENARIO}"), path)
    if data is None:
        raise failure(path, f"has no {schema.RUN_SCENARIO} document (not a psoviz recording?)")
    return data


def scenario_document(store: Any, path: Path) -> dict[str, Any] | None:
    """The scenario in ``run/scenario`` of an open recording's ``store``; None when it has none.

    The one reader of the recorded scenario: ``psoviz info``, the diff's metadata and the
    figures' world size all come from here. ``store`` is a reader's lazy store (the
    manifest) or a collected one (a file without a footer).
    """
    import yaml

    entity = schema.RUN_SCENARIO
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            chunks = store.stream().filter(content=f"/{entity}").to_chunks()
    except Exception as exc:  # noqa: BLE001
        raise failure(path, f"cannot read {entity} ({first_line(exc)})") from None
    texts = [
        cell[0]
        for chunk in chunks
        for batch in [chunk.to_record_batch()]
        for name in batch.schema.names if name.endswith("TextDocument:text")
        for cell in batch.column(name).to_pylist() if cell
    ]
    if not texts:
        return None
    try:
        data = yaml.safe_load(texts[-1])
    except yaml.YAMLError as exc:
        raise failure(path, f"{entity} is not valid YAML ({exc.__class__.__name__})") from None
    if not isinstance(data, dict):
        raise failure(path, f"{entity} is not a scenario mapping")
    return data


def recorded_iterations(path: str | Path, entity: str = schema.SWARM_PATHS) -> list[int]:
    """The iterations at which the swarm was recorded (reads that entity's data)."""
    path = Path(path)
    table = _table(_store(path, f"/{entity}"), path, schema.TIMELINE, f"/{entity}")
    return [] if table is None else sorted(int(i) for i in table.column(schema.TIMELINE).to_pylist())


def swarm_paths(path: str | Path, iteration: int, entity: str = schema.SWARM_PATHS) -> np.ndarray:
    """Every particle's polyline ``(n, P, 2)`` (float32 as stored) at one recorded iteration."""
    path = Path(path)
    store = _store(path, f"/{entity}")
    try:
        import datafusion

        frame = store.reader(index=schema.TIMELINE, contents=f"/{entity}")
        table = frame.filter(datafusion.col(schema.TIMELINE) == datafusion.lit(int(iteration))).to_arrow_table()
    except ImportError as exc:
        raise RecordingError(f"reading {path} needs the 'datafusion' package ({exc})") from None
    except Exception as exc:  # noqa: BLE001
        raise failure(path, f"cannot be queried ({first_line(exc)})") from None
    strips = _column(table, entity, "LineStrips2D:strips")
    if not strips or strips[0] is None:
        raise failure(path, f"has no {entity} at iteration {iteration}")
    return np.array(strips[0], dtype=np.float32)


def _entity_rows(path: Path, reader: Any) -> dict[str, dict[str, Any]]:
    """Rows per entity from the chunk manifest (no data loaded), or from the data without one."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            summary = reader.store().summary()
    except Exception:  # noqa: BLE001 - no footer: scan the file
        summary = _store(path).summary()
    entities: dict[str, dict[str, Any]] = {}
    for line in summary.splitlines():
        match = _SUMMARY_LINE.match(line)
        if not match or match["entity"].startswith("/__"):
            continue
        entry = entities.setdefault(match["entity"].lstrip("/"), {"rows": 0, "static": False})
        if match["static"] == "True":
            entry["static"] = True
        else:
            entry["rows"] += int(match["rows"])
    return dict(sorted(entities.items()))


def rrd_info(path: str | Path) -> dict[str, Any]:
    """What a psoviz recording holds: run, status, final gbest, entities, size.

    Keys: ``file``, ``bytes``, ``application_id``, ``recording_id``, ``scenario``,
    ``seed``, ``particles``, ``waypoints``, ``status`` ("complete", "interrupted" or
    "incomplete"), ``complete`` (bool), ``stop_reason``, ``iterations`` (the last
    iteration run), ``iterations_recorded`` (swarm snapshots), ``record_every``,
    ``gbest_cost`` and ``gbest_length`` (at the last iteration), ``optimal_length``,
    ``collision_free``, ``entities`` ({path: {"rows": temporal rows, "static": bool}}).
    Unknown values are None.
    """
    path = Path(path)
    reader = _reader(path)
    recording = reader.recordings()[0]
    entities = _entity_rows(path, reader)
    cost_entity, length_entity = _metric_entity("gbest_cost"), _metric_entity("gbest_length")
    store = _store(path, [f"/{schema.RUN_STATUS}", f"/{cost_entity}", f"/{length_entity}"])
    status = _status_from(store, path)
    costs = _series_from(store, path, cost_entity)
    lengths = _series_from(store, path, length_entity)
    iterations = sorted(costs)
    last = iterations[-1] if iterations else None
    state = status.get("status", schema.STATUS_INCOMPLETE if status else None)
    return {
        "file": str(path),
        "bytes": os.path.getsize(path),
        "application_id": recording.application_id,
        "recording_id": recording.recording_id,
        "psoviz": bool(status),
        "scenario": status.get("scenario"),
        "seed": status.get("seed"),
        "particles": status.get("particles"),
        "waypoints": status.get("waypoints"),
        "record_every": status.get("record_every"),
        "status": state,
        "complete": state == schema.STATUS_COMPLETE,
        "stop_reason": status.get("stop_reason"),
        "optimizer": status.get("optimizer"),
        "optimizer_settings": recorded_settings(status.get("optimizer_settings")),
        "iterations": status.get("iterations", last),
        "iterations_recorded": entities.get(schema.SWARM_PATHS, {}).get("rows", 0),
        "gbest_cost": costs[last] if last is not None else None,
        "gbest_length": lengths.get(last) if last is not None else None,
        "optimal_length": status.get("optimal_length"),
        "collision_free": status.get("collision_free"),
        "entities": entities,
    }
