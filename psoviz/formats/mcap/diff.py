"""``psoviz diff`` for two MCAP recordings: streamed side by side, in bounded memory.

Example::

    from psoviz.formats.mcap.diff import diff_mcap

    report = diff_mcap(Path("golden.mcap"), Path("new.mcap"))
    print(report.text())

Both files are validated by :func:`psoviz.formats.mcap.reader.open_mcap` (magic,
footer, summary CRC, psoviz profile, format version) and must have psoviz's
channels; then their messages stream in iteration order through the same
reader (chunk CRCs checked), one iteration of each file in memory. Messages are matched by iteration, then by (topic, n-th message of that
topic in the iteration). Byte-identical messages of the same schema are equal
and not decoded; the others are decoded by :mod:`psoviz.formats.mcap.decode`
(the wire format, with the schema embedded in each file) and compared by
:class:`psoviz.formats.compare.RecordComparer`.

Compared: ``/psoviz/swarm``, ``/psoviz/state``, ``/psoviz/gbest``, ``/psoviz/metrics``,
``/psoviz/events`` and ``/psoviz/summary``, every field. The Foxglove channels
(point clouds, scenes) are float32 views of the same data: only their message
counts are compared. ``/psoviz/run`` is the metadata, shown, except its optimizer
and settings, which are compared (a recording without them was psoviz's planner).
Metadata records are not compared; a resumed run's ``psoviz.resume`` record (its
parent, iteration and changes) is said in a note, so a resumed file equals the run it continues.

``benchmarks/bench_diff.py``: two 1000 particles x 1000 iterations files
(0.5 GB each) diff in about 1.4 s when identical and 3.2 s when almost every
message differs, in ~75 MB of resident memory (~70 MB of it the imports).
"""

from __future__ import annotations

from itertools import groupby
from pathlib import Path
from typing import Any, Iterator


from ..compare import DEFAULT_ATOL, DEFAULT_RTOL, DiffReport, RecordComparer, metadata_differences
from ...errors import RecordingError
from . import schema as S
from .reader import open_mcap, run_optimizer

__all__ = ["diff_mcap"]


class _McapSide:
    """One MCAP file, validated and streamed by the psoviz reader, with psoviz's channels."""

    def __init__(self, path: Path):
        self.path = path
        self.recording = open_mcap(path)  # magic, footer, CRC, profile, /psoviz/run, format version
        try:
            summary = self.recording.summary
            self.channels = {c.topic: c for c in summary.channels.values()}
            self.schemas = {topic: summary.schemas.get(c.schema_id) for topic, c in self.channels.items()}
            for topic in (S.TOPIC_SWARM, S.TOPIC_GBEST, S.TOPIC_METRICS, S.TOPIC_SUMMARY):
                if topic not in self.channels:
                    raise RecordingError(f"{path}: not a complete psoviz recording: it has no {topic} channel")
            self.run = self.recording.run()
            self.counts = self.recording.message_counts()
            self.final = self.recording.final_summary() or {}
            self.lineage = self.recording.metadata(S.MCAP_RESUME_METADATA)
        except BaseException:
            self.close()
            raise

    def messages(self, topics: list[str]) -> Iterator[tuple[str, int, Any, bytes]]:
        """(topic, iteration, schema, raw bytes) in iteration order, file order within one."""
        return self.recording.messages(topics)

    def decode(self, topic: str, data: bytes) -> dict[str, Any]:
        return self.recording.decode(topic, self.schemas.get(topic), data)

    def close(self) -> None:
        self.recording.close()

    def __enter__(self) -> "_McapSide":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def diff_mcap(a: Path, b: Path, *, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
              strict: bool = False) -> DiffReport:
    """Compare two psoviz MCAP recordings; see the module docstring for what is compared."""
    a, b = Path(a), Path(b)
    report = DiffReport(str(a), str(b), rtol, atol, strict=strict, kind="mcap")
    with _McapSide(a) as left:
        with _McapSide(b) as right:
            optimizer_keys = ("optimizer", "optimizer_settings_json")
            for key, x, y in metadata_differences(left.run, right.run, skip=("scenario_json", *optimizer_keys)):
                report.metadata[key] = (x, y)
            for topic in sorted(set(left.channels) | set(right.channels)):
                report.counts[topic] = (left.counts.get(topic, 0), right.counts.get(topic, 0))
            thinned = _structure_notes(report, left, right)
            comparer = RecordComparer(report)
            # Unlike the rest of the metadata, another optimizer is another run: a difference.
            comparer.compare(S.TOPIC_RUN, None, run_optimizer(left.run), run_optimizer(right.run))
            # The psoviz channels carry every number exactly; the Foxglove ones (point clouds,
            # scenes) are float32 views of the same data, checked by their message counts only.
            behaviour = [S.TOPIC_SWARM, S.TOPIC_STATE, S.TOPIC_GBEST, S.TOPIC_METRICS, S.TOPIC_EVENTS, S.TOPIC_SUMMARY]
            same_schema = {
                t: _schema_key(left.schemas.get(t)) == _schema_key(right.schemas.get(t))
                for t in behaviour
            }
            topics = [t for t in behaviour if t in left.channels or t in right.channels]
            swarm_common = 0
            for iteration, pairs in _pairs(left.messages(topics), right.messages(topics)):
                report.iterations_compared += 1
                for topic, x, y in pairs:
                    if x is None or y is None:
                        if topic in thinned:  # different record_every: only common iterations compare
                            continue
                        comparer.missing(topic, iteration, in_a=x is not None)
                        continue
                    report.messages_compared += 1
                    swarm_common += topic == S.TOPIC_SWARM
                    if x == y and same_schema[topic]:
                        report.messages_identical += 1
                        continue
                    da, db = left.decode(topic, x), right.decode(topic, y)
                    if thinned and topic == S.TOPIC_SUMMARY:  # counts the snapshots: differs by construction
                        da.pop("swarm_messages", None), db.pop("swarm_messages", None)
                    comparer.compare(topic, iteration, da, db)
            if thinned:
                report.notes.append(f"{S.TOPIC_SWARM} compared at the {swarm_common} iterations both recorded")
            report.final_gbest = (left.final.get("cost"), right.final.get("cost"))
    return report


def _schema_key(schema: Any) -> tuple[Any, ...] | None:
    return None if schema is None else (schema.name, schema.encoding, schema.data)


def _structure_notes(report: DiffReport, left: _McapSide, right: _McapSide) -> set[str]:
    """Say in words how the recordings differ in shape; the topics to compare only where both have them."""
    ra, rb = left.run, right.run
    thinned: set[str] = set()
    if ra.get("record_every") != rb.get("record_every"):
        thinned = {S.TOPIC_SWARM, S.TOPIC_STATE, S.TOPIC_POINTS}
        report.notes.append(
            f"record_every differs ({ra.get('record_every')} vs {rb.get('record_every')}): {S.TOPIC_SWARM} holds "
            f"{left.counts.get(S.TOPIC_SWARM, 0)} vs {right.counts.get(S.TOPIC_SWARM, 0)} snapshots; the per-iteration "
            f"topics (gbest, metrics, events) are compared at every iteration"
        )
    for side, other in ((left, right), (right, left)):
        if side.lineage:
            report.notes.append(_lineage_note(side, other))
    for key, what in (("particles", "particles"), ("waypoints", "waypoints per particle")):
        if ra.get(key) != rb.get(key):
            report.notes.append(f"the swarms differ in size: {ra.get(key)} vs {rb.get(key)} {what}; "
                                f"per-particle fields cannot be compared element by element")
    if ra.get("mode") != rb.get("mode"):
        report.notes.append(f"the runs use different modes ({ra.get('mode')} vs {rb.get('mode')})")
    ia, ib = left.final.get("iteration"), right.final.get("iteration")
    if ia != ib:
        report.notes.append(f"a ran {ia} iterations ({left.final.get('stop_reason')}), "
                            f"b ran {ib} ({right.final.get('stop_reason')})")
    for side, name, ch in (("a", left.path, left.channels), ("b", right.path, right.channels)):
        other = right.channels if side == "a" else left.channels
        only = sorted(set(ch) - set(other))
        if only:
            report.notes.append(f"channels only in {side} ({name.name}): {', '.join(only)}")
    for topic in sorted(set(left.channels) & set(right.channels)):
        sa, sb = left.schemas.get(topic), right.schemas.get(topic)
        if (sa and sa.name) != (sb and sb.name):
            report.notes.append(f"{topic} has schema {sa and sa.name} in a, {sb and sb.name} in b")
    return thinned


def _lineage_note(side: _McapSide, other: _McapSide) -> str:
    """``run-at40-1a2b3c4d.mcap resumed run.mcap (the other file) at iteration 40, with {"c2": 2.0}``."""
    lineage = side.lineage
    changes = lineage.get("changes", "{}")
    how = "unchanged" if changes in ("", "{}") else f"with {changes}"
    parent = lineage.get("parent_file", "?")
    relation = " (the other file)" if parent == other.path.name else ""
    return f"{side.path.name} resumed {parent}{relation} at iteration {lineage.get('iteration', '?')}, {how}"


def _pairs(stream_a: Iterator[Any], stream_b: Iterator[Any]) -> Iterator[tuple[int, list[tuple[str, Any, Any]]]]:
    """Per iteration, the (topic, a, b) message pairs matched by (topic, n-th on that topic).

    One iteration of each stream is in memory at a time; a side without the message gives None.
    """

    def by_iteration(stream: Iterator[Any]) -> Iterator[tuple[int, dict[tuple[str, int], bytes]]]:
        for iteration, group in groupby(stream, key=lambda m: m[1]):
            slots: dict[tuple[str, int], bytes] = {}
            counts: dict[str, int] = {}
            for topic, _, _, data in group:
                counts[topic] = counts.get(topic, 0) + 1
                slots[(topic, counts[topic])] = data
            yield iteration, slots

    left, right = by_iteration(stream_a), by_iteration(stream_b)
    a, b = next(left, None), next(right, None)
    while a is not None or b is not None:
        if b is None or (a is not None and a[0] < b[0]):
            yield a[0], [(slot[0], data, None) for slot, data in a[1].items()]
            a = next(left, None)
        elif a is None or b[0] < a[0]:
            yield b[0], [(slot[0], None, data) for slot, data in b[1].items()]
            b = next(right, None)
        else:
            slots = list(a[1]) + [s for s in b[1] if s not in a[1]]
            yield a[0], [(slot[0], a[1].get(slot), b[1].get(slot)) for slot in slots]
            a, b = next(left, None), next(right, None)
