"""Compare two recordings record by record, with tolerances, and say where they part.

Records are matched by (topic, iteration) and compared field by field: every
numeric array element with ``|a - b| <= atol + rtol * |b|`` (numpy's
``isclose``), strings and integers exactly. The two files are streamed side by
side, so memory stays bounded by one iteration of each.

Default tolerances: ``rtol = 1e-9``, ``atol = 1e-12``. PSO is chaotic: a change
of one ulp in one update grows into visible differences within iterations, so
these catch any algorithmic change, while a platform's last-bit differences in
an elementary function (~1e-16 relative) stay inside them for at least the
iteration where they first appear.
"""

from __future__ import annotations

import math
from itertools import groupby
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from .errors import InputError, RecordingError

__all__ = ["DEFAULT_RTOL", "DEFAULT_ATOL", "Divergence", "FieldStats", "DiffReport", "diff_recordings"]

DEFAULT_RTOL = 1e-9
DEFAULT_ATOL = 1e-12


@dataclass(frozen=True)
class Divergence:
    """The first place two recordings differ beyond tolerance."""

    topic: str
    iteration: int
    field: str  # e.g. "velocities[12][3][1]"
    a: Any
    b: Any
    particle: int | None = None

    def describe(self) -> str:
        where = f"iteration {self.iteration}"
        if self.particle is not None:
            where += f", particle {self.particle}"
        if isinstance(self.a, (float, int, np.floating, np.integer)) and isinstance(self.b, (float, int, np.floating, np.integer)) \
                and not isinstance(self.a, bool):
            a, b = float(self.a), float(self.b)
            rel = abs(a - b) / max(abs(a), abs(b)) * 100 if max(abs(a), abs(b)) > 0 else 0.0
            return f"{where}, {self.topic} {self.field}: {a:.6g} vs {b:.6g} (rel {rel:.3g}%)"
        return f"{where}, {self.topic} {self.field}: {_short(self.a)} vs {_short(self.b)}"


@dataclass
class FieldStats:
    """How one (topic, field) differs across the recording."""

    iterations_differing: int = 0
    max_abs: float = 0.0
    max_rel: float = 0.0
    first: int | None = None
    last: int | None = None

    def add(self, iteration: int, abs_diff: float, rel_diff: float) -> None:
        self.iterations_differing += 1
        self.max_abs = max(self.max_abs, abs_diff)
        self.max_rel = max(self.max_rel, rel_diff)
        self.first = iteration if self.first is None else self.first
        self.last = iteration


@dataclass
class DiffReport:
    """Everything ``psoviz diff`` prints, as data."""

    a: str
    b: str
    rtol: float
    atol: float
    metadata: dict[str, tuple[Any, Any]] = field(default_factory=dict)  # differing metadata: (a, b)
    counts: dict[str, tuple[int, int]] = field(default_factory=dict)  # topic -> message counts
    first: Divergence | None = None
    fields: dict[str, FieldStats] = field(default_factory=dict)  # "topic field" -> stats
    final_gbest: tuple[float | None, float | None] = (None, None)
    strict: bool = False

    @property
    def equal(self) -> bool:
        counts_match = all(x == y for x, y in self.counts.values())
        metadata_ok = not (self.strict and self.metadata)
        return self.first is None and counts_match and metadata_ok

    def to_dict(self) -> dict[str, Any]:
        return {
            "a": self.a, "b": self.b, "equal": self.equal, "rtol": self.rtol, "atol": self.atol,
            "metadata_differences": {k: [_plain(x), _plain(y)] for k, (x, y) in self.metadata.items()},
            "message_counts": {k: list(v) for k, v in self.counts.items()},
            "first_divergence": None if self.first is None else {
                "topic": self.first.topic, "iteration": self.first.iteration, "field": self.first.field,
                "particle": self.first.particle, "a": _plain(self.first.a), "b": _plain(self.first.b),
                "text": self.first.describe(),
            },
            "fields": {
                k: {"iterations_differing": s.iterations_differing, "max_abs": s.max_abs, "max_rel": s.max_rel,
                    "first_iteration": s.first, "last_iteration": s.last}
                for k, s in self.fields.items()
            },
            "final_gbest_cost": list(self.final_gbest),
        }

    def text(self) -> str:
        lines = [f"a: {self.a}", f"b: {self.b}"]
        if self.equal:
            lines.append(f"equal within rtol={self.rtol:g}, atol={self.atol:g}")
        elif self.first is not None:
            lines.append(f"first divergence: {self.first.describe()}")
        for key, (x, y) in self.metadata.items():
            lines.append(f"metadata {key}: {_short(x)} vs {_short(y)}" + ("" if self.strict else " (not compared)"))
        for topic, (x, y) in self.counts.items():
            if x != y:
                lines.append(f"messages on {topic}: {x} vs {y}")
        if self.fields:
            lines.append("differences by field:")
            width = max(len(k) for k in self.fields)
            lines.append(f"  {'field':{width}}  {'iterations':>10}  {'max abs':>10}  {'max rel':>10}  {'first':>6}  {'last':>6}")
            for key, s in self.fields.items():
                lines.append(f"  {key:{width}}  {s.iterations_differing:>10}  {s.max_abs:>10.3g}  {s.max_rel:>10.3g}  "
                             f"{s.first:>6}  {s.last:>6}")
        a, b = self.final_gbest
        lines.append(f"final gbest cost: {_short(a)} vs {_short(b)}")
        return "\n".join(lines)


def _short(value: Any) -> str:
    if isinstance(value, (float, np.floating)):
        return f"{float(value):.10g}"
    if value is None:
        return "none"
    text = str(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def _flatten(data: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    """(field path, leaf) pairs of a decoded record, arrays kept whole."""
    if isinstance(data, dict):
        for key in data:  # message field order: positions before velocities before costs
            yield from _flatten(data[key], f"{prefix}.{key}" if prefix else str(key))
    elif isinstance(data, (list, tuple)) and data and isinstance(data[0], dict):
        for i, item in enumerate(data):
            yield from _flatten(item, f"{prefix}[{i}]")
    else:
        yield prefix, data


_POINT_FIELDS = {"positions", "velocities", "pbest_positions", "position", "path"}  # arrays of (x, y)


def _element(name: str, index: tuple[int, ...], per_particle: bool) -> str:
    """``positions`` at (12, 3, 1) -> ``positions[3].y``, the particle (12) being named apart."""
    if per_particle:
        index = index[1:]
    if name.split(".")[-1] in _POINT_FIELDS and index:
        *rest, axis = index
        return name + "".join(f"[{i}]" for i in rest) + "." + "xy"[axis]
    return name + "".join(f"[{i}]" for i in index)


class _Comparer:
    def __init__(self, report: DiffReport):
        self.report = report

    def compare(self, topic: str, iteration: int, a: dict[str, Any], b: dict[str, Any]) -> None:
        left, right = dict(_flatten(a)), dict(_flatten(b))
        for name in list(left) + [k for k in right if k not in left]:
            if name not in left or name not in right:
                self._differ(topic, iteration, name, left.get(name, "(absent)"), right.get(name, "(absent)"), math.inf, math.inf)
                continue
            self._leaf(topic, iteration, name, left[name], right[name])

    def _leaf(self, topic: str, iteration: int, name: str, x: Any, y: Any) -> None:
        r = self.report
        numeric = isinstance(x, (np.ndarray, float, int, np.number)) and not isinstance(x, bool)
        if numeric and isinstance(y, (np.ndarray, float, int, np.number)) and not isinstance(y, bool):
            xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
            if xa.shape != ya.shape:
                self._differ(topic, iteration, name + ".shape", xa.shape, ya.shape, math.inf, math.inf)
                return
            close = np.isclose(xa, ya, rtol=r.rtol, atol=r.atol, equal_nan=True)
            if close.all():
                return
            with np.errstate(invalid="ignore", divide="ignore"):
                abs_diff = np.abs(xa - ya)
                scale = np.maximum(np.abs(xa), np.abs(ya))
                rel_diff = np.where(scale > 0, abs_diff / scale, 0.0)
            bad = np.argwhere(~close)
            first = tuple(int(i) for i in bad[0]) if xa.ndim else ()
            particle = first[0] if (xa.ndim >= 1 and _per_particle(topic, name)) else None
            self._differ(
                topic, iteration, _element(name, first, particle is not None), xa[first] if xa.ndim else float(xa),
                ya[first] if ya.ndim else float(ya), float(np.nanmax(abs_diff[~close])),
                float(np.nanmax(rel_diff[~close])), particle,
            )
        elif _as_comparable(x) != _as_comparable(y):
            self._differ(topic, iteration, name, x, y, math.inf, math.inf)

    def _differ(self, topic: str, iteration: int, name: str, x: Any, y: Any, abs_diff: float, rel_diff: float,
                particle: int | None = None) -> None:
        r = self.report
        if r.first is None:
            r.first = Divergence(topic, iteration, name, x, y, particle)
        key = f"{topic} {_strip_index(name)}"
        r.fields.setdefault(key, FieldStats()).add(iteration, abs_diff, rel_diff)


def _as_comparable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def _strip_index(name: str) -> str:
    return name.split("[", 1)[0] if "[" in name and not name.startswith("[") else name


def _per_particle(topic: str, name: str) -> bool:
    return topic.endswith("/swarm") and not name.startswith("gbest")


def diff_recordings(a: Path, b: Path, *, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
                    strict: bool = False) -> DiffReport:
    """Compare two recordings of the same kind (.mcap or .rrd)."""
    if rtol < 0 or atol < 0:
        raise InputError(f"tolerances must be non-negative, got rtol={rtol}, atol={atol}")
    kinds = {Path(a).suffix.lower(), Path(b).suffix.lower()}
    if kinds == {".mcap"}:
        return _diff_mcap(Path(a), Path(b), rtol, atol, strict)
    if kinds == {".rrd"}:
        from .record.rrd_diff import diff_rrd

        return diff_rrd(Path(a), Path(b), rtol=rtol, atol=atol, strict=strict)
    raise InputError(f"diff compares two .mcap or two .rrd files, got {Path(a).name} and {Path(b).name}")


def _diff_mcap(a: Path, b: Path, rtol: float, atol: float, strict: bool) -> DiffReport:
    from .record import schema as S
    from .record.mcap_read import open_mcap

    report = DiffReport(str(a), str(b), rtol, atol, strict=strict)
    with open_mcap(a) as left, open_mcap(b) as right:
        run_a, run_b = left.run(), right.run()
        for key, x, y in _metadata_differences(run_a, run_b):
            report.metadata[key] = (x, y)
        counts_a, counts_b = left.message_counts(), right.message_counts()
        for topic in sorted(set(counts_a) | set(counts_b)):
            report.counts[topic] = (counts_a.get(topic, 0), counts_b.get(topic, 0))
        comparer = _Comparer(report)
        # The psoviz channels carry every number exactly; the Foxglove ones are views of the same data.
        behaviour = (S.TOPIC_SWARM, S.TOPIC_GBEST, S.TOPIC_METRICS, S.TOPIC_EVENTS, S.TOPIC_SUMMARY)
        topics = [t for t in behaviour if t in counts_a or t in counts_b]
        stream_a, stream_b = left.records(topics), right.records(topics)
        for record_a, record_b in _pairs(stream_a, stream_b):
            if record_a is None or record_b is None:
                present = record_a or record_b
                comparer._differ(present.topic, present.iteration, "(message)",
                                 "present" if record_a else "missing", "present" if record_b else "missing",
                                 math.inf, math.inf)
                continue
            comparer.compare(record_a.topic, record_a.iteration, record_a.data, record_b.data)
        final_a, final_b = left.final_summary(), right.final_summary()
        report.final_gbest = ((final_a or {}).get("cost"), (final_b or {}).get("cost"))
    return report


def _metadata_differences(run_a: dict[str, Any], run_b: dict[str, Any]) -> Iterator[tuple[str, Any, Any]]:
    # scenario_json is the same scenario as the decoded "scenario" fields; one mention is enough.
    flat_a, flat_b = ({k: v for k, v in _flatten(run) if k != "scenario_json"} for run in (run_a, run_b))
    for key in sorted(set(flat_a) | set(flat_b)):
        x, y = flat_a.get(key), flat_b.get(key)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            same = np.array_equal(np.asarray(x), np.asarray(y))
        else:
            same = x == y
        if not same:
            yield key, x, y


def _pairs(stream_a: Iterator[Any], stream_b: Iterator[Any]) -> Iterator[tuple[Any, Any]]:
    """Match records by iteration, then by (topic, n-th on that topic); one iteration in memory at a time."""

    def by_iteration(stream: Iterator[Any]) -> Iterator[tuple[int, dict[tuple[str, int], Any]]]:
        for iteration, group in groupby(stream, key=lambda record: record.iteration):
            slots: dict[tuple[str, int], Any] = {}
            counts: dict[str, int] = {}
            for record in group:
                counts[record.topic] = counts.get(record.topic, 0) + 1
                slots[(record.topic, counts[record.topic])] = record
            yield iteration, slots

    left, right = by_iteration(stream_a), by_iteration(stream_b)
    a, b = next(left, None), next(right, None)
    while a is not None or b is not None:
        if b is None or (a is not None and a[0] < b[0]):
            yield from ((record, None) for record in a[1].values())
            a = next(left, None)
        elif a is None or b[0] < a[0]:
            yield from ((None, record) for record in b[1].values())
            b = next(right, None)
        else:
            for slot in list(a[1]) + [s for s in b[1] if s not in a[1]]:
                yield a[1].get(slot), b[1].get(slot)
            a, b = next(left, None), next(right, None)
