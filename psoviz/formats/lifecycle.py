"""What both recorders share about a run's iterations: which are recorded whole, and what is still owed.

Every iteration's small data (metrics, global best, events) is written; the whole swarm only
every ``record_every``-th iteration and at the last one. On close a recorder catches up on the
final state it has not written yet (an interrupted run's last state never came through
``write``). The file side, a unique temporary file renamed on close, is
:class:`psoviz.outputs.PartialFile`; :class:`CommitGroup` renames a run's files together.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ..errors import InputError, RecordingError

if TYPE_CHECKING:  # pragma: no cover
    from ..outputs import PartialFile
    from ..pso import SwarmState

__all__ = ["CommitGroup", "RecordedIterations", "whole_number", "write_failure"]


def write_failure(path: Any, exc: OSError) -> RecordingError:
    """The one line for a write that failed (a full disk): the file, the reason, what is left."""
    return RecordingError(f"cannot write recording {path}: {exc.strerror or exc} "
                          "(the run stopped; its partial files were removed)")


class CommitGroup:
    """A run's recordings: renamed into place together once every one is finished, or none is.

    Each recorder joins with its temporary file when it opens, then reports it ``ready``
    (finished, waiting for the others) or ``failed``. The last to report renames them all;
    a failure removes every file of the group, also those already finished: a full disk
    met by the .mcap's last chunk leaves no .rrd either. A recorder alone has a group of its own.
    """

    def __init__(self) -> None:
        self._pending: list[PartialFile] = []
        self._ready: list[PartialFile] = []
        self._failed = False

    def join(self, partial: PartialFile) -> None:
        self._pending.append(partial)

    def ready(self, partial: PartialFile) -> None:
        """``partial`` is finished; renamed now if it is the last, else when the last is."""
        self._leave(partial)
        if self._failed:
            partial.discard()
            return
        self._ready.append(partial)
        if not self._pending:
            ready, self._ready = self._ready, []
            for done, file in enumerate(ready):
                try:
                    file.commit()
                except RecordingError:
                    for rest in ready[done + 1:]:
                        rest.discard()
                    raise

    def failed(self, partial: PartialFile | None) -> None:
        """``partial`` (if any) failed: remove it and every other finished file of the group."""
        if partial is not None:
            self._leave(partial)
            partial.discard()
        self._failed = True
        ready, self._ready = self._ready, []
        for file in ready:
            file.discard()

    def _leave(self, partial: PartialFile) -> None:
        if any(p is partial for p in self._pending):
            self._pending = [p for p in self._pending if p is not partial]


def whole_number(name: str, value: Any) -> int:
    """``value`` if it is an int >= 1 (not a bool); an InputError naming ``name`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise InputError(f"{name}: expected a whole number >= 1, got {value!r}")
    return value


class RecordedIterations:
    """The iterations a recorder has written: the last one seen, the last one written whole, how many whole."""

    def __init__(self, record_every: int):
        self.record_every = whole_number("record_every", record_every)
        self.last_seen: int | None = None  # last iteration whose small data was written
        self.last_whole: int | None = None  # last iteration whose swarm was written
        self.whole = 0  # swarm snapshots written

    def is_whole(self, state: SwarmState) -> bool:
        """Whether ``state`` is one of the iterations recorded with the whole swarm."""
        return state.is_last or state.iteration % self.record_every == 0

    def saw(self, iteration: int, whole: bool) -> None:
        self.last_seen = iteration
        if whole:
            self.saw_whole(iteration)

    def saw_whole(self, iteration: int) -> None:
        self.last_whole = iteration
        self.whole += 1

    def owed(self, final: SwarmState | None) -> tuple[bool, bool]:
        """(small data, swarm) of ``final`` not written yet: what close must still write."""
        if final is None:
            return False, False
        return final.iteration != self.last_seen, final.iteration != self.last_whole
