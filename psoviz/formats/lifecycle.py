"""What both recorders share about a run's iterations: which are recorded whole, and what is still owed.

Every iteration's small data (metrics, global best, events) is written; the whole swarm only
every ``record_every``-th iteration and at the last one. On close a recorder catches up on the
final state it has not written yet (an interrupted run's last state never came through
``write``). The file side, a unique temporary file renamed on close, is
:class:`psoviz.outputs.PartialFile`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ..errors import InputError

if TYPE_CHECKING:  # pragma: no cover
    from ..pso import SwarmState

__all__ = ["RecordedIterations", "whole_number"]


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
