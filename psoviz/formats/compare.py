"""Compare two recordings record by record, with tolerances, and say where they part.

Usage::

    from psoviz.formats import diff_recordings

    report = diff_recordings("golden.mcap", "new.mcap")
    report.equal          # True within tolerance
    print(report.text())  # first divergence in words, then per-field statistics
    report.to_dict()      # the same as plain data (``psoviz diff --json``)

Records are matched by iteration, then by (topic, n-th message of that topic in
the iteration), and compared field by field: numbers element by element with

    |a - b| <= atol + rtol * max(|a|, |b|)

(symmetric, like :func:`math.isclose` but with the two tolerances added; NaN
equals NaN, an infinity equals only itself), strings, booleans and message
presence exactly. The run's metadata (scenario, seed, versions) is shown, and
fails the comparison only with ``strict``.

Default tolerances: ``rtol = 1e-9``, ``atol = 1e-12``, chosen from a measurement
(``python benchmarks/bench_diff.py --sensitivity``; the table is in
docs/regression-testing.md): with c1 moved by one ulp, the recordings of the
paper's scenarios still compare equal at ``rtol = 1e-14`` (60 iterations) to
``1e-13`` (300 iterations) with the default atol; the swarm does not blow small
perturbations up until they flip a discrete decision (a personal best, the
leader). The defaults leave a margin of 10^4 for rounding-level differences
(another numpy summing in another order, an FMA) and still fail any relative
change of a parameter from ~1e-12 up. No tolerance can tell a one-ulp change to
the algorithm from one-ulp platform noise: they are the same size. psoviz runs
are bit-reproducible for a given numpy (IEEE + - * / and sqrt, no BLAS, no
threads), so ``rtol=0, atol=0`` catches both.

This module holds the report and the comparison of decoded records, whatever
the format; reading the files is in :func:`psoviz.formats.mcap.diff.diff_mcap` (streamed, bounded
memory, byte-identical messages not decoded) and
:func:`psoviz.formats.rrd.diff.diff_rrd` (Rerun's reader).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterator

import numpy as np

from ..text import printable

__all__ = [
    "DEFAULT_RTOL", "DEFAULT_ATOL", "MISSING", "Divergence", "FieldStats", "DiffReport", "RecordComparer",
    "compare_arrays", "flatten", "metadata_differences",
]

DEFAULT_RTOL = 1e-9
DEFAULT_ATOL = 1e-12

MISSING = "(missing)"  # the value of a message, field or entity one recording does not have


# --- the report ------------------------------------------------------------------------


@dataclass(frozen=True)
class Divergence:
    """The first place two recordings differ beyond tolerance."""

    topic: str  # MCAP topic or Rerun entity path
    iteration: int | None  # None: static data (e.g. an .rrd's run status)
    field: str  # e.g. "velocities[3].y" (waypoint 3, the particle apart)
    a: Any
    b: Any
    particle: int | None = None

    def describe(self) -> str:
        """``iteration 37, particle 12, /psoviz/swarm velocities[3].y: 0.41 vs 0.44 (diff 0.03, rel 7.3%)``."""
        where = "static data" if self.iteration is None else f"iteration {self.iteration}"
        if self.particle is not None:
            where += f", particle {self.particle}"
        if self.field == "(message)":
            side = "a" if self.b == MISSING else "b"
            other = "b" if side == "a" else "a"
            return f"{where}, {self.topic}: a message only in {side} ({other} has none there)"
        if _is_number(self.a) and _is_number(self.b):
            a, b = float(self.a), float(self.b)
            return f"{where}, {self.topic} {self.field}: {_pair(a, b)} ({_delta(a, b)})"
        return f"{where}, {self.topic} {self.field}: {_short(self.a)} vs {_short(self.b)}"


@dataclass
class FieldStats:
    """How one (topic, field) differs across the recording."""

    iterations_differing: int = 0
    max_abs: float | None = 0.0  # None: not numbers (text, presence, shape)
    max_rel: float | None = 0.0
    first: int | None = None
    last: int | None = None

    def add(self, iteration: int | None, abs_diff: float | None, rel_diff: float | None) -> None:
        if self.iterations_differing == 0 or iteration != self.last:  # count each iteration once
            self.iterations_differing += 1
        if abs_diff is None or self.max_abs is None:
            self.max_abs = self.max_rel = None
        else:
            self.max_abs = max(self.max_abs, abs_diff)
            self.max_rel = max(self.max_rel or 0.0, rel_diff or 0.0)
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
    counts: dict[str, tuple[int, int]] = field(default_factory=dict)  # topic/entity -> messages/rows
    first: Divergence | None = None
    fields: dict[str, FieldStats] = field(default_factory=dict)  # "topic field" -> stats
    final_gbest: tuple[float | None, float | None] = (None, None)
    strict: bool = False
    notes: list[str] = field(default_factory=list)  # structural differences, in words
    kind: str = "mcap"
    iterations_compared: int = 0
    messages_compared: int = 0
    messages_identical: int = 0  # byte-identical, not decoded (MCAP)

    @property
    def equal(self) -> bool:
        counts_match = all(x == y for x, y in self.counts.values())
        metadata_ok = not (self.strict and self.metadata)
        return self.first is None and counts_match and metadata_ok

    def to_dict(self) -> dict[str, Any]:
        return {
            "a": self.a, "b": self.b, "kind": self.kind, "equal": self.equal,
            "rtol": self.rtol, "atol": self.atol, "strict": self.strict,
            "first_divergence": None if self.first is None else {
                "topic": self.first.topic, "iteration": self.first.iteration, "field": self.first.field,
                "particle": self.first.particle, "a": _plain(self.first.a), "b": _plain(self.first.b),
                "text": self.first.describe(),
            },
            "notes": list(self.notes),
            "metadata_differences": {k: [_plain(x), _plain(y)] for k, (x, y) in self.metadata.items()},
            "message_counts": {k: list(v) for k, v in self.counts.items()},
            "fields": {
                k: {"iterations_differing": s.iterations_differing, "max_abs": _plain(s.max_abs),
                    "max_rel": _plain(s.max_rel), "first_iteration": s.first, "last_iteration": s.last}
                for k, s in self.fields.items()
            },
            "iterations_compared": self.iterations_compared,
            "messages_compared": self.messages_compared,
            "messages_identical": self.messages_identical,
            "final_gbest_cost": [_plain(v) for v in self.final_gbest],
        }

    def text(self) -> str:
        lines = [f"a: {self.a}", f"b: {self.b}"]
        tolerance = f"rtol={self.rtol:g}, atol={self.atol:g}"
        if self.equal:
            lines.append(f"equal within {tolerance}")
        elif self.first is not None:
            lines.append(f"first divergence: {self.first.describe()}")
        elif all(x == y for x, y in self.counts.values()):
            lines.append(f"values equal within {tolerance}, but the metadata differs (strict)")
        else:
            lines.append(f"values equal within {tolerance}, but the recordings differ in structure (below)")
        lines.extend(f"note: {note}" for note in self.notes)
        if self.metadata:
            lines.append("metadata differences" + (" (compared: strict)" if self.strict else
                                                   " (shown, not compared; --strict compares them)") + ":")
            lines.extend(f"  {key}: {_short(x)} vs {_short(y)}" for key, (x, y) in self.metadata.items())
        unit = "rows" if self.kind == "rrd" else "messages"
        for topic, (x, y) in self.counts.items():
            if x != y:
                lines.append(f"{unit} on {topic}: {x} vs {y}")
        if self.fields:
            lines.append(f"differences by field ({tolerance}):")
            width = max(len(k) for k in self.fields)
            lines.append(f"  {'field':{width}}  {'iterations':>10}  {'max abs':>9}  {'max rel':>9}  {'first':>6}  {'last':>6}")
            topics: dict[str, int] = {}
            for key in self.fields:  # grouped by topic, in the order each topic first differs
                topics.setdefault(key.split(" ", 1)[0], len(topics))
            for key, s in sorted(self.fields.items(), key=lambda item: topics[item[0].split(" ", 1)[0]]):
                lines.append(f"  {key:{width}}  {s.iterations_differing:>10}  {_stat(s.max_abs):>9}  {_stat(s.max_rel):>9}  "
                             f"{_iteration(s.first):>6}  {_iteration(s.last):>6}")
        detail = f"compared {self.iterations_compared} iterations, {self.messages_compared} {unit}"
        if self.kind == "mcap":
            detail += f" ({self.messages_identical} byte-identical)"
        lines.append(detail)
        a, b = self.final_gbest
        lines.append(f"final gbest cost: {_short(a)} vs {_short(b)}")
        return "\n".join(printable(line) for line in lines)  # names and values as recorded: no control characters


def _is_number(value: Any) -> bool:
    return isinstance(value, (float, int, np.floating, np.integer)) and not isinstance(value, (bool, np.bool_))


def _pair(a: float, b: float) -> str:
    """Two numbers with just enough digits to tell them apart."""
    for digits in (6, 10, 17):
        x, y = f"{a:.{digits}g}", f"{b:.{digits}g}"
        if x != y:
            return f"{x} vs {y}"
    return f"{a!r} vs {b!r}"


def _delta(a: float, b: float) -> str:
    if not (math.isfinite(a) and math.isfinite(b)):
        return "not finite"
    diff = abs(a - b)
    scale = max(abs(a), abs(b))
    rel = diff / scale if scale else 0.0
    return f"diff {diff:.3g}, rel {rel * 100:.3g}%" if rel >= 1e-6 else f"diff {diff:.3g}, rel {rel:.3g}"


def _stat(value: float | None) -> str:
    return "-" if value is None else f"{value:.3g}"


def _iteration(value: int | None) -> str:
    return "static" if value is None else str(value)


def _short(value: Any) -> str:
    if isinstance(value, (float, np.floating)):
        return f"{float(value):.10g}"
    if value is None:
        return "none"
    if isinstance(value, np.ndarray):
        value = value.tolist()
    text = str(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return list(value)
    return value


# --- comparing decoded records (shared with rrd_diff) -----------------------------------


def compare_arrays(x: np.ndarray, y: np.ndarray, rtol: float, atol: float) -> tuple[np.ndarray, float, float] | None:
    """Where ``x`` and ``y`` (same shape, float) are not close, and the max abs and rel difference there.

    Close means ``|x - y| <= atol + rtol * max(|x|, |y|)``; NaN equals NaN, an infinity only
    itself. None when every element is close.
    """
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        diff = np.abs(x - y)
        scale = np.maximum(np.abs(x), np.abs(y))
        bad = diff > atol + rtol * scale
        special = ~np.isfinite(diff)  # a NaN or an infinity on either side: only equality counts
        if special.any():
            same = (x == y) | (np.isnan(x) & np.isnan(y))
            bad = np.where(special, ~same, bad)
            diff = np.where(special, np.inf, diff)
        if not bad.any():
            return None
        max_abs = float(np.max(diff, where=bad, initial=0.0))
        rel = np.divide(diff, scale, out=np.zeros_like(diff), where=bad & (scale > 0))
        max_rel = float(np.nanmax(rel))
        if not np.isfinite(max_abs):  # NaN or an infinity against a number
            max_rel = math.inf
    return bad, max_abs, max_rel


def flatten(data: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    """(field path, leaf) pairs of a decoded record, arrays kept whole."""
    if isinstance(data, dict):
        for key in data:  # message field order: positions before velocities before costs
            yield from flatten(data[key], f"{prefix}.{key}" if prefix else str(key))
    elif isinstance(data, (list, tuple)) and data and isinstance(data[0], dict):
        for i, item in enumerate(data):
            yield from flatten(item, f"{prefix}[{i}]")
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


def _strip_index(name: str) -> str:
    return name.split("[", 1)[0] if "[" in name and not name.startswith("[") else name


def _per_particle(topic: str, name: str) -> bool:
    return topic.endswith("/swarm") and not name.startswith("gbest")


class RecordComparer:
    """Compares decoded records and fills a :class:`DiffReport` (used by the MCAP and .rrd diffs)."""

    def __init__(self, report: DiffReport):
        self.report = report

    def compare(self, topic: str, iteration: int | None, a: dict[str, Any], b: dict[str, Any]) -> None:
        left, right = dict(flatten(a)), dict(flatten(b))
        for name in list(left) + [k for k in right if k not in left]:
            if name not in left or name not in right:
                self.differ(topic, iteration, name, left.get(name, MISSING), right.get(name, MISSING))
                continue
            self.leaf(topic, iteration, name, left[name], right[name])

    def leaf(self, topic: str, iteration: int | None, name: str, x: Any, y: Any, particle_axis: bool | None = None) -> None:
        """Compare one field; ``particle_axis`` says whether the first array index is the particle."""
        r = self.report
        if _numeric(x) and _numeric(y):
            xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
            if xa.shape != ya.shape:
                self.differ(topic, iteration, name + ".shape", xa.shape, ya.shape)
                return
            found = compare_arrays(xa, ya, r.rtol, r.atol)
            if found is None:
                return
            bad, abs_diff, rel_diff = found
            first = tuple(int(i) for i in np.unravel_index(int(np.argmax(bad)), bad.shape)) if xa.ndim else ()
            per_particle = _per_particle(topic, name) if particle_axis is None else particle_axis
            particle = first[0] if (xa.ndim >= 1 and per_particle) else None
            a_value, b_value = (x, y) if xa.ndim == 0 else (xa[first], ya[first])  # scalars as recorded (ints stay ints)
            self.differ(topic, iteration, _element(name, first, particle is not None), a_value, b_value,
                        abs_diff, rel_diff, particle)
        elif _comparable(x) != _comparable(y):
            self.differ(topic, iteration, name, x, y)

    def differ(self, topic: str, iteration: int | None, name: str, x: Any, y: Any,
               abs_diff: float | None = None, rel_diff: float | None = None, particle: int | None = None) -> None:
        r = self.report
        if r.first is None:
            r.first = Divergence(topic, iteration, name, x, y, particle)
        key = f"{topic} {_strip_index(name)}"
        r.fields.setdefault(key, FieldStats()).add(iteration, abs_diff, rel_diff)

    def missing(self, topic: str, iteration: int | None, in_a: bool) -> None:
        """A message (or row) that only one recording has."""
        a, b = ("present", MISSING) if in_a else (MISSING, "present")
        self.differ(topic, iteration, "(message)", a, b)


def _numeric(value: Any) -> bool:
    if isinstance(value, np.ndarray):
        return value.dtype.kind in "fiu"
    return _is_number(value)


def _comparable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def metadata_differences(run_a: dict[str, Any], run_b: dict[str, Any], skip: tuple[str, ...] = ()) -> Iterator[tuple[str, Any, Any]]:
    """(key, a, b) for every flattened metadata field that differs."""
    flat_a, flat_b = ({k: v for k, v in flatten(run) if k not in skip} for run in (run_a, run_b))
    for key in sorted(set(flat_a) | set(flat_b)):
        x, y = flat_a.get(key, MISSING), flat_b.get(key, MISSING)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            same = np.array_equal(np.asarray(x), np.asarray(y))
        else:
            same = x == y
        if not same:
            yield key, x, y
