"""What a picture needs to know about a recording: ids, iterations, world size."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ...errors import InputError, PsovizError, RecordingError
from ..failures import failure, first_line
from . import schema
from .reader import open_rrd, scenario_document

__all__ = ["Comparison", "RecordingInfo", "check_iteration", "read_recording_info"]


@dataclass(frozen=True)
class RecordingInfo:
    """Facts read from an .rrd before showing it: ids, iterations, world size."""

    application_id: str
    recording_id: str
    first_iteration: int
    last_iteration: int
    width: float
    height: float
    start: tuple[float, float] | None  # None when the recording does not say
    entities: frozenset[str]  # entity paths, each with a leading "/"
    comparison: Comparison | None = None  # a comparison recording's contenders (psoviz compare)


@dataclass(frozen=True)
class Comparison:
    """What a comparison recording's summary says (``schema.COMPARISON_SUMMARY``)."""

    contenders: tuple[str, ...]  # in recorded order: the order of the colours
    cost_range: tuple[float, float] | None  # the cost plot's y range
    fork_iteration: int | None  # where two runs part, when marked


def read_recording_info(recording: str | Path) -> RecordingInfo:
    """Read ids, the recorded iteration range and the world's size from ``recording``.

    The world's size comes from the scenario document (``schema.RUN_SCENARIO``), or else
    from the map border (``schema.MAP_BORDER``). Raises
    :class:`~psoviz.errors.RecordingError` for a file that is not a psoviz recording.
    """
    path = Path(recording)
    if not path.is_file():
        raise RecordingError(f"{path}: no such recording")
    try:
        return _read(path)
    except PsovizError:
        raise
    except Exception as exc:  # noqa: BLE001 - a chunk Rerun cannot decode: its RuntimeError, in one line
        raise failure(path, f"is damaged: Rerun cannot read it ({first_line(exc)})") from None


def _read(path: Path) -> RecordingInfo:
    reader, contents = open_rrd(path)  # also a killed run's file, which has no footer
    summary = contents.summary()
    store = reader.recordings()[0]
    entities = frozenset(line.split(" ", 1)[0] for line in summary.splitlines() if line)
    if f"/{schema.WORLD_2D}" not in entities and not any(e.startswith(f"/{schema.WORLD_2D}/") for e in entities):
        raise RecordingError(f"{path}: not a psoviz recording (no /{schema.WORLD_2D} entities)")

    first, last = _iteration_range(reader, store, path)
    size, start = _world_size(path, reader, store, contents, entities)
    if size is None:
        raise RecordingError(
            f"{path}: cannot tell the world's size (neither /{schema.RUN_SCENARIO} nor /{schema.MAP_BORDER})"
        )
    return RecordingInfo(
        application_id=str(store.application_id),
        recording_id=str(store.recording_id),
        first_iteration=first,
        last_iteration=last,
        width=size[0],
        height=size[1],
        start=start,
        entities=entities,
        comparison=_comparison(reader, store, entities),
    )


def _comparison(reader: Any, store: Any, entities: frozenset[str]) -> Comparison | None:
    if f"/{schema.COMPARISON_SUMMARY}" not in entities:
        return None
    field = lambda name: next(iter(_static_column(reader, store, schema.COMPARISON_SUMMARY, name)), None)  # noqa: E731
    flat = lambda value: value[0] if isinstance(value, list) and value else value  # noqa: E731
    names = flat(field("contenders"))
    low, high, fork = flat(field("cost_low")), flat(field("cost_high")), flat(field("fork_iteration"))
    return Comparison(
        contenders=tuple(str(names).split(",")) if names else (),
        cost_range=(float(low), float(high)) if low is not None and high is not None else None,
        fork_iteration=int(fork) if fork is not None else None,
    )


def _iteration_range(reader: Any, store: Any, path: Path) -> tuple[int, int]:
    import pyarrow.compute as pc

    lows, highs = [], []
    # The metrics are small and written at every recorded iteration; any entity will do else.
    for content in (f"/{schema.METRICS}/**", "/**"):
        for chunk in reader.stream(store=store).filter(has_timeline=schema.TIMELINE, content=content).to_chunks():
            column = chunk.to_record_batch().column(schema.TIMELINE)
            if len(column):
                lows.append(pc.min(column).as_py())
                highs.append(pc.max(column).as_py())
        if highs:
            break
    if not highs:
        raise RecordingError(f"{path}: no data on the '{schema.TIMELINE}' timeline")
    return int(min(lows)), int(max(highs))


def _static_column(reader: Any, store: Any, entity: str, suffix: str) -> list[Any]:
    values: list[Any] = []
    for chunk in reader.stream(store=store).filter(content=f"/{entity}").to_chunks():
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if name.endswith(suffix):
                values.extend(v for v in batch.column(name).to_pylist() if v is not None)
    return values


def _world_size(
    path: Path, reader: Any, store: Any, contents: Any, entities: frozenset[str]
) -> tuple[tuple[float, float] | None, tuple[float, float] | None]:
    start = None
    if f"/{schema.RUN_SCENARIO}" in entities:
        try:
            document = scenario_document(contents, path)
        except RecordingError:
            document = None  # a damaged document: the map border still tells the size
        size = _size_of(document)
        if size is not None:
            if isinstance(document.get("start"), (list, tuple)) and len(document["start"]) == 2:
                start = (float(document["start"][0]), float(document["start"][1]))
            return size, start
    if f"/{schema.MAP_BORDER}" in entities:
        points = [
            p
            for strips in _static_column(reader, store, schema.MAP_BORDER, ":strips")
            for strip in strips
            for p in strip
        ]
        if points:
            xs, ys = [p[0] for p in points], [p[1] for p in points]
            if max(xs) > min(xs) and max(ys) > min(ys):
                return (float(max(xs)), float(max(ys))), start
    return None, start


def _size_of(document: Any) -> tuple[float, float] | None:
    if not isinstance(document, dict):
        return None
    if "width" in document and "height" in document:
        return float(document["width"]), float(document["height"])
    grid = document.get("grid")
    if isinstance(grid, (int, float)) and not isinstance(grid, bool):
        return float(grid), float(grid)
    if isinstance(grid, (list, tuple)) and len(grid) == 2:
        return float(grid[0]), float(grid[1])
    return None


def check_iteration(info: RecordingInfo, iteration: int | None, recording: Path) -> int:
    """``iteration`` if the recording has it; None means the last recorded one."""
    if iteration is None:
        return info.last_iteration
    if isinstance(iteration, bool) or not isinstance(iteration, int):
        raise InputError(f"iteration: expected a whole number, got {iteration!r}")
    if not info.first_iteration <= iteration <= info.last_iteration:
        raise InputError(
            f"iteration {iteration} is not in {recording} "
            f"(iterations {info.first_iteration}..{info.last_iteration})"
        )
    return iteration
