"""A psoviz ``.rrd`` as columns: each temporal entity's rows, chunk by chunk, in iteration order.

What :mod:`psoviz.formats.rrd.diff` compares, read through Rerun's own reader
(``rerun.chunk.RrdReader``; needs ``datafusion``)::

    left, right = RrdColumns(a), RrdColumns(b)
    for rows_a, rows_b in aligned(left.batches(entity), right.batches(entity),
                                  left.components(entity), right.components(entity)):
        ...  # (iterations, {component: Arrow array}) of whole iterations on each side

Only a chunk or two of each file is in memory at a time, however long the run.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from ...errors import RecordingError
from ...optimizers.registry import DEFAULT
from . import schema
from ..failures import failure, first_line
from .reader import open_rrd, scenario_document

__all__ = ["METADATA_FIELDS", "RrdColumns", "aligned"]

# What a run's status and scenario say about it: shown by the diff, compared only when strict.
METADATA_FIELDS = ("scenario", "seed", "particles", "waypoints", "record_every", "psoviz_version")


class RrdColumns:
    """One ``.rrd``: its status, scenario, temporal entities, and their rows on demand."""

    def __init__(self, path: Path):
        self.path = path
        _, self._store = open_rrd(path)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                columns = list(self._store.schema().component_columns())
        except Exception as exc:  # noqa: BLE001 - the reader raises RuntimeError/ValueError with its reason
            raise failure(path, f"not a readable Rerun recording ({first_line(exc)})") from None
        self.entities: dict[str, list[str]] = {}  # entity (no leading /) -> temporal components
        for column in columns:
            entity = column.entity_path.lstrip("/")
            if column.is_static or entity.startswith("__"):
                continue
            self.entities.setdefault(entity, []).append(column.component)
        for components in self.entities.values():  # archetype components (strips) before AnyValues
            components.sort(key=lambda c: ":" not in c)
        self.status = self._static(schema.RUN_STATUS)
        if not self.status:
            raise failure(path, f"a Rerun recording, but not a psoviz one (no {schema.RUN_STATUS} status)")
        # Compared, not only shown: another optimizer is another run (and files without one were psoviz's).
        self.status.setdefault("optimizer", DEFAULT)
        self.status.setdefault("optimizer_settings", "{}")
        self.metadata: dict[str, Any] = {k: self.status.get(k) for k in METADATA_FIELDS}
        scenario = scenario_document(self._store, path)
        if scenario is not None:
            self.metadata["scenario"] = scenario
        self.waypoints = int(self.status.get("waypoints") or 0)

    def _chunks(self, entity: str) -> list[Any]:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return self._store.stream().filter(content=f"/{entity}").to_chunks()
        except Exception as exc:  # noqa: BLE001
            raise failure(self.path, f"cannot read {entity} ({first_line(exc)})") from None

    def _static(self, entity: str) -> dict[str, Any]:
        """The last value of each static component of ``entity`` (one instance each)."""
        values: dict[str, Any] = {}
        for chunk in self._chunks(entity):
            if not chunk.is_static:
                continue
            batch = chunk.to_record_batch()
            for name in batch.schema.names:
                if name.startswith("rerun.controls"):
                    continue
                cells = [c for c in batch.column(name).to_pylist() if c]
                if cells:
                    values[name] = cells[-1][0] if len(cells[-1]) == 1 else cells[-1]
        return values

    def components(self, entity: str) -> list[str]:
        return self.entities.get(entity, [])

    def batches(self, entity: str) -> Iterator[tuple[np.ndarray, dict[str, Any]]]:
        """The entity's temporal rows chunk by chunk, in iteration order: iterations, {component: Arrow array}.

        A component a chunk does not have is None. psoviz writes chunks in iteration order; a
        file whose chunks go back in time is refused rather than compared wrongly.
        """
        import pyarrow as pa

        components = self.components(entity)
        chunks = self._quietly(entity, lambda: iter(self._store.stream().filter(content=f"/{entity}", is_static=False)))
        last = None
        while True:
            # Warnings are silenced around each read, never across a yield: two of these
            # generators interleave, and catch_warnings restores global state on exit.
            batch = self._quietly(entity, lambda: _next_batch(chunks))
            if batch is None:
                return
            if schema.TIMELINE not in batch.schema.names:
                continue
            iterations = np.asarray(batch.column(schema.TIMELINE), dtype=np.int64)
            columns = {name: batch.column(name) if name in batch.schema.names else None for name in components}
            if len(iterations) > 1 and (np.diff(iterations) < 0).any():  # rows in log order within a chunk
                order = np.argsort(iterations, kind="stable")
                iterations = iterations[order]
                columns = {k: None if v is None else v.take(pa.array(order)) for k, v in columns.items()}
            if last is not None and iterations[0] < last:
                raise failure(self.path, f"{entity}: chunks out of iteration order (not written by psoviz?)")
            last = int(iterations[-1])
            yield iterations, columns

    def _quietly(self, entity: str, read: Any) -> Any:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return read()
        except RecordingError:
            raise
        except Exception as exc:  # noqa: BLE001
            raise failure(self.path, f"cannot read {entity} ({first_line(exc)})") from None


def _next_batch(chunks: Iterator[Any]) -> Any:
    """The next non-empty chunk's record batch, or None at the end."""
    for chunk in chunks:
        if chunk.num_rows:
            return chunk.to_record_batch()
    return None


class _Buffer:
    """Rows of one side read ahead of the other, until both have an iteration complete."""

    def __init__(self, batches: Iterator[tuple[np.ndarray, dict[str, Any]]], components: list[str]):
        self.batches, self.components = batches, components
        self.pieces: list[tuple[np.ndarray, dict[str, Any]]] = []
        self.done = False

    @property
    def horizon(self) -> float:
        """Every row before this iteration has been read."""
        if self.done:
            return math.inf
        return self.pieces[-1][0][-1] if self.pieces else -math.inf

    def fill(self) -> None:
        piece = next(self.batches, None)
        if piece is None:
            self.done = True
        else:
            self.pieces.append(piece)

    def pop_before(self, cut: float) -> tuple[np.ndarray, dict[str, Any]]:
        """The buffered rows of iterations before ``cut``, as one (iterations, columns)."""
        import pyarrow as pa

        taken: list[tuple[np.ndarray, dict[str, Any]]] = []
        while self.pieces and self.pieces[0][0][0] < cut:
            iterations, columns = self.pieces.pop(0)
            n = int(np.searchsorted(iterations, cut, side="left"))
            if n < len(iterations):  # keep the rest for later
                self.pieces.insert(0, (iterations[n:], {k: None if v is None else v.slice(n) for k, v in columns.items()}))
                iterations, columns = iterations[:n], {k: None if v is None else v.slice(0, n) for k, v in columns.items()}
            taken.append((iterations, columns))
        if not taken:
            return np.zeros(0, dtype=np.int64), {}
        merged: dict[str, Any] = {}
        for name in self.components:
            parts = [columns[name] for _, columns in taken]
            present = [p for p in parts if p is not None]
            if not present:
                continue
            kind = present[0].type
            parts = [pa.nulls(len(it), type=kind) if p is None else p for p, (it, _) in zip(parts, taken)]
            merged[name] = parts[0] if len(parts) == 1 else pa.concat_arrays(parts)
        return np.concatenate([it for it, _ in taken]), merged


def aligned(batches_a: Iterator[Any], batches_b: Iterator[Any], components_a: list[str],
             components_b: list[str]) -> Iterator[tuple[tuple[np.ndarray, dict[str, Any]], tuple[np.ndarray, dict[str, Any]]]]:
    """The two sides' rows in windows of whole iterations: a chunk of each in memory at a time."""
    left, right = _Buffer(batches_a, components_a), _Buffer(batches_b, components_b)
    while True:
        cut = min(left.horizon, right.horizon)
        rows_a, rows_b = left.pop_before(cut), right.pop_before(cut)
        if len(rows_a[0]) or len(rows_b[0]):
            yield rows_a, rows_b
        if left.done and right.done:
            return
        behind = left if (left.horizon <= right.horizon and not left.done) or right.done else right
        behind.fill()
