"""``psoviz diff`` for two ``.rrd`` recordings, through Rerun's own reader.

Example::

    from psoviz.formats.rrd.diff import diff_rrd

    report = diff_rrd(Path("a.rrd"), Path("b.rrd"))
    print(report.text())

The same report as the MCAP diff (:class:`psoviz.formats.compare.DiffReport`), built from
what the ``.rrd`` holds:

* metadata: the resolved scenario (``run/scenario``) and ``run/status``'s seed,
  particles, waypoints, record_every and psoviz version: shown, compared only
  with ``strict``;
* every temporal entity on the ``iteration`` timeline, row by row (rows matched
  by iteration, then by order within it), every component element by element
  with the tolerances of :mod:`psoviz.formats.compare`;
* the run's outcome in ``run/status`` (status, stop reason, iterations, final
  gbest): compared last, as static data.

The static scene (map, obstacles, styling, blueprint) is not compared: it
follows from the scenario, which is. Rerun stores positions as float32, so a
difference below float32 resolution (~6e-8 relative) in the run may not show
here; the MCAP recording is the exact one. ``rtol=0, atol=0`` compares the
stored values exactly.

The files stream: one entity at a time, chunk by chunk (psoviz writes blocks of
iterations), so memory does not grow with the length of the run.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..compare import (
    DEFAULT_ATOL, DEFAULT_RTOL, DiffReport, Divergence, FieldStats, RecordComparer, compare_arrays, metadata_differences,
)
from . import schema
from .columns import METADATA_FIELDS, RrdColumns, aligned

__all__ = ["diff_rrd"]

# Entities compared first (the order a first divergence is looked for within an iteration).
_ORDER = (
    schema.SWARM_PATHS, schema.SWARM_WAYPOINTS, schema.SWARM_VELOCITIES, schema.SWARM_PBEST, schema.GBEST_PATH,
)
_PER_PARTICLE = {schema.SWARM_PATHS, schema.SWARM_PBEST, schema.SCENE_SWARM}  # instance i is particle i
_PER_WAYPOINT = {schema.SWARM_WAYPOINTS, schema.SWARM_VELOCITIES}  # instance i is waypoint i % K of particle i // K
_THINNED = _PER_PARTICLE | _PER_WAYPOINT  # recorded every record_every-th iteration
_AXES = "xyz"
_WINDOW = 8  # rows compared at a time: bounds the temporaries


def diff_rrd(a: Path, b: Path, *, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
             strict: bool = False) -> DiffReport:
    """Compare two psoviz ``.rrd`` recordings; see the module docstring for what is compared."""
    a, b = Path(a), Path(b)
    report = DiffReport(str(a), str(b), rtol, atol, strict=strict, kind="rrd")
    left, right = RrdColumns(a), RrdColumns(b)
    for key, x, y in metadata_differences(left.metadata, right.metadata):
        report.metadata[key] = (x, y)
    thinned = set()
    if left.status.get("record_every") != right.status.get("record_every"):
        thinned = _THINNED
        report.notes.append(
            f"record_every differs ({left.status.get('record_every')} vs {right.status.get('record_every')}): the swarm "
            f"entities are compared at the iterations both recorded, the per-iteration ones (gbest, metrics, events) "
            f"at every iteration"
        )
    for side, mine, theirs in (("a", left, right), ("b", right, left)):
        only = sorted(set(mine.entities) - set(theirs.entities))
        if only:
            report.notes.append(f"entities only in {side} ({mine.path.name}): {', '.join(only)}")
    candidates: list[tuple[int, int, Divergence]] = []
    iterations: set[int] = set()
    entities = sorted(set(left.entities) | set(right.entities), key=_rank)
    for rank, entity in enumerate(entities):
        if entity not in left.entities or entity not in right.entities:
            side = left if entity in left.entities else right
            rows = sum(len(iterations) for iterations, _ in side.batches(entity))
            report.counts[entity] = (rows, 0) if side is left else (0, rows)
            continue
        found = _EntityDiff(report, entity, left.waypoints)
        counts = [0, 0]
        for rows_a, rows_b in aligned(left.batches(entity), right.batches(entity), left.components(entity),
                                       right.components(entity)):
            counts[0] += len(rows_a[0])
            counts[1] += len(rows_b[0])
            found.run(rows_a, rows_b, skip_unpaired=entity in thinned)
        report.counts[entity] = (counts[0], counts[1])
        iterations.update(found.iterations)
        report.messages_compared += found.rows_compared
        if found.first is not None:
            candidates.append((found.first.iteration, rank, found.first))
    if candidates:
        report.first = min(candidates, key=lambda c: (c[0], c[1]))[2]
    report.iterations_compared = len(iterations)
    _compare_outcome(report, left.status, right.status, skip=("iterations_recorded",) if thinned else ())
    report.final_gbest = (left.status.get("gbest_cost"), right.status.get("gbest_cost"))
    return report


def _rank(entity: str) -> tuple[int, str]:
    return (_ORDER.index(entity) if entity in _ORDER else len(_ORDER), entity)


def _compare_outcome(report: DiffReport, a: dict[str, Any], b: dict[str, Any], skip: tuple[str, ...]) -> None:
    """``run/status`` minus the metadata: what the run ended with."""
    comparer = RecordComparer(report)
    for name in schema.RUN_STATUS_FIELDS:
        if name not in METADATA_FIELDS and name not in skip:
            comparer.leaf(schema.RUN_STATUS, None, name, a.get(name), b.get(name))


# --- one entity --------------------------------------------------------------------------


class _EntityDiff:
    """Compares one entity's rows of two files; fills the report's field statistics."""

    def __init__(self, report: DiffReport, entity: str, waypoints: int):
        self.report, self.entity, self.waypoints = report, entity, max(waypoints, 1)
        self.first: Divergence | None = None
        self.iterations: set[int] = set()
        self.rows_compared = 0

    def _candidate(self, divergence: Divergence) -> None:
        if self.first is None or divergence.iteration < self.first.iteration:
            self.first = divergence

    def _stats(self, component: str, iterations: np.ndarray, abs_diff: float | None, rel_diff: float | None) -> None:
        stats = self.report.fields.setdefault(f"{self.entity} {component}", FieldStats())
        stats.iterations_differing += len(np.unique(iterations))
        if abs_diff is None or stats.max_abs is None:
            stats.max_abs = stats.max_rel = None
        else:
            stats.max_abs = max(stats.max_abs, abs_diff)
            stats.max_rel = max(stats.max_rel or 0.0, rel_diff or 0.0)
        low, high = int(iterations.min()), int(iterations.max())
        stats.first = low if stats.first is None else min(stats.first, low)
        stats.last = high if stats.last is None else max(stats.last, high)

    def run(self, a: tuple[np.ndarray, dict[str, Any]], b: tuple[np.ndarray, dict[str, Any]],
            skip_unpaired: bool) -> None:
        """Compare one window of rows (whole iterations) of each side."""
        import pyarrow as pa

        (it_a, cols_a), (it_b, cols_b) = a, b
        ia, ib, only_a, only_b = _match(it_a, it_b)
        self.iterations.update(int(i) for i in it_a[ia])
        self.rows_compared += len(ia)
        if not skip_unpaired:
            for rows, iterations, in_a in ((only_a, it_a, True), (only_b, it_b, False)):
                if len(rows):
                    where = iterations[rows]
                    self._stats("(row)", where, None, None)
                    self._candidate(Divergence(self.entity, int(where.min()), "(message)",
                                               "present" if in_a else "(missing)", "(missing)" if in_a else "present"))
        iterations = it_a[ia]
        for component in list(cols_a) + [c for c in cols_b if c not in cols_a]:
            if component not in cols_a or component not in cols_b:
                present = cols_a if component in cols_a else cols_b
                if len(iterations):
                    self._stats(component, iterations, None, None)
                    self._candidate(Divergence(self.entity, int(iterations.min()), component,
                                               "present" if present is cols_a else "(missing)",
                                               "present" if present is cols_b else "(missing)"))
                continue
            for start in range(0, len(ia), _WINDOW):  # bounded temporaries, whatever the run's length
                rows = slice(start, start + _WINDOW)
                self._column(component, iterations[rows], cols_a[component].take(pa.array(ia[rows])),
                             cols_b[component].take(pa.array(ib[rows])))

    def _column(self, component: str, iterations: np.ndarray, x: Any, y: Any) -> None:
        if not len(iterations):
            return
        levels_a, leaves_a, point_size = _unnest(x)
        levels_b, leaves_b, _ = _unnest(y)
        if len(levels_a) != len(levels_b) or leaves_a.type != leaves_b.type and not (
                _is_numeric(leaves_a) and _is_numeric(leaves_b)):
            self._stats(component + ".type", iterations, None, None)
            self._candidate(Divergence(self.entity, int(iterations[0]), component + ".type", str(x.type), str(y.type)))
            return
        bounds_a, bounds_b = _row_bounds(levels_a, len(x)), _row_bounds(levels_b, len(y))
        counts_a, counts_b = np.diff(bounds_a), np.diff(bounds_b)
        same = counts_a == counts_b
        if not same.all():
            rows = np.flatnonzero(~same)
            self._stats(component + ".shape", iterations[rows], None, None)
            r = rows[0]
            self._candidate(Divergence(self.entity, int(iterations[r]), component + " values",
                                       f"{counts_a[r]} values", f"{counts_b[r]} values"))
        keep_a, keep_b = np.repeat(same, counts_a), np.repeat(same, counts_b)
        va, vb = _values(leaves_a)[keep_a], _values(leaves_b)[keep_b]
        if _is_numeric(leaves_a) and _is_numeric(leaves_b):
            found = compare_arrays(va.astype(np.float64), vb.astype(np.float64), self.report.rtol, self.report.atol)
            if found is None:
                return
            bad, abs_diff, rel_diff = found
        else:
            bad = va != vb
            if not bad.any():
                return
            abs_diff = rel_diff = None
        # Back from compared leaves to rows: the compared rows' leaves are contiguous runs.
        kept_rows = np.flatnonzero(same)
        starts = np.concatenate([[0], np.cumsum(counts_a[kept_rows])])
        bad_before = np.concatenate([[0], np.cumsum(bad)])
        bad_rows = kept_rows[(bad_before[starts[1:]] - bad_before[starts[:-1]]) > 0]
        self._stats(component, iterations[bad_rows], abs_diff, rel_diff)
        j = int(np.argmax(bad))  # the first bad compared leaf
        row_position = int(np.searchsorted(starts, j, side="right") - 1)
        row = kept_rows[row_position]
        leaf = int(bounds_a[row] + (j - starts[row_position]))
        index = _index_path(levels_a, leaf, bounds_a[row])
        name, particle = self._name(component, index, levels_a, row, point_size)
        self._candidate(Divergence(self.entity, int(iterations[row]), name, _item(va[j]), _item(vb[j]), particle))

    def _name(self, component: str, index: list[int], levels: list[np.ndarray], row: int,
              point_size: int | None) -> tuple[str, int | None]:
        """``LineStrips2D:strips`` at (12, 4, 1) on the swarm's paths -> ``strips[4].y``, particle 12."""
        short = component.split(":")[-1]
        particle = None
        if index and self.entity in _PER_PARTICLE:
            particle, index = index[0], index[1:]
        elif index and self.entity in _PER_WAYPOINT:
            particle, waypoint = divmod(index[0], self.waypoints)
            index = [waypoint] + index[1:]
        elif len(index) >= 1 and len(levels) and levels[0][row + 1] - levels[0][row] == 1:
            index = index[1:]  # a single instance (a scalar, one strip): no [0]
        if index and point_size in (2, 3):
            *rest, axis = index
            return short + "".join(f"[{i}]" for i in rest) + "." + _AXES[axis], particle
        return short + "".join(f"[{i}]" for i in index), particle


def _match(it_a: np.ndarray, it_b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Row indices pairing a's and b's rows by (iteration, n-th row of that iteration); the unpaired ones."""
    def keys(iterations: np.ndarray) -> np.ndarray:
        nth = np.zeros(len(iterations), dtype=np.int64)
        if len(iterations):
            starts = np.flatnonzero(np.r_[True, iterations[1:] != iterations[:-1]])
            lengths = np.diff(np.r_[starts, len(iterations)])
            nth = np.arange(len(iterations)) - np.repeat(starts, lengths)
        return np.rec.fromarrays([iterations.astype(np.int64), nth], names="iteration,nth")

    ka, kb = keys(it_a), keys(it_b)
    common, ia, ib = np.intersect1d(ka, kb, return_indices=True)
    only_a = np.setdiff1d(np.arange(len(ka)), ia)
    only_b = np.setdiff1d(np.arange(len(kb)), ib)
    return ia, ib, only_a, only_b


def _unnest(array: Any) -> tuple[list[np.ndarray], Any, int | None]:
    """The offsets of each list level (each from 0), the primitive leaves, and the size of
    the innermost level when it is a fixed-size list (a point's coordinates)."""
    import pyarrow as pa

    levels: list[np.ndarray] = []
    fixed: int | None = None
    while True:
        kind = array.type
        if pa.types.is_fixed_size_list(kind):
            levels.append(np.arange(len(array) + 1, dtype=np.int64) * kind.list_size)
            fixed = kind.list_size
            array = array.flatten()
        elif pa.types.is_list(kind) or pa.types.is_large_list(kind):
            offsets = np.asarray(array.offsets, dtype=np.int64)
            levels.append(offsets - offsets[0])
            fixed = None
            array = array.flatten()
        else:
            return levels, array, fixed


def _row_bounds(levels: list[np.ndarray], rows: int) -> np.ndarray:
    """For each row, where its leaves start (and, last, where the last one ends)."""
    bounds = np.arange(rows + 1, dtype=np.int64)
    for offsets in levels:
        bounds = offsets[bounds]
    return bounds


def _index_path(levels: list[np.ndarray], leaf: int, row_start: int) -> list[int]:
    """The leaf's index at each level within its row, outermost first."""
    path: list[int] = []
    element = leaf
    for offsets in reversed(levels[1:]):
        parent = int(np.searchsorted(offsets, element, side="right") - 1)
        path.append(element - int(offsets[parent]))
        element = parent
    first = levels[0] if levels else None
    if first is not None:
        row = int(np.searchsorted(first, element, side="right") - 1)
        path.append(element - int(first[row]))
    return path[::-1]


def _is_numeric(array: Any) -> bool:
    import pyarrow as pa

    kind = array.type
    return pa.types.is_floating(kind) or pa.types.is_integer(kind)


def _values(array: Any) -> np.ndarray:
    if _is_numeric(array):
        return np.asarray(array.fill_null(0) if array.null_count else array)
    return np.asarray(array.to_pylist(), dtype=object)


def _item(value: Any) -> Any:
    return value.item() if isinstance(value, np.generic) else value
