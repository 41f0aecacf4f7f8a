"""What happened in an iteration: typed events, and the one mapping from their kind to a log level.

An :class:`Event` is its text (a ``str``, so code that reads events as words keeps working)
with a :class:`EventKind`. Every sink takes an event's level from :data:`LEVELS`; each spells
the level its own format's way (Rerun's ``WARN``, Foxglove's ``WARNING``).
"""

from __future__ import annotations

import enum

__all__ = ["Event", "EventKind", "LEVELS", "Level"]


class Level(enum.IntEnum):
    """How loud an event is, in the order of Python's logging levels."""

    DEBUG = 10
    INFO = 20
    WARNING = 30


class EventKind(enum.Enum):
    """The kinds of planner events; the value names the kind in words."""

    INITIAL = "initial gbest"  # the swarm's first global best
    IMPROVED = "gbest improved"
    RHO_DOUBLED = "perturbation succeeded"  # GCPSO: rho doubled after s_c successes
    RHO_HALVED = "perturbation failed"  # GCPSO: rho halved after f_c failures
    MERGE = "merge"  # the sub-swarms join one gbest swarm
    REFINE = "refine"  # island leaders' paths improved by the local refinement (one waypoint moved)
    RESTART = "restart"  # sub-swarms without a collision-free path start again from fresh paths
    STAGNATION = "stagnation"  # no improvement above epsilon for `patience` iterations
    STOP = "stop"  # the run's last state (its reason: SwarmState.stop_reason)
    RUN_COMPLETE = "run complete"  # a recorder's closing line
    RUN_INTERRUPTED = "run interrupted"  # a recorder's closing line: the recording is incomplete


LEVELS: dict[EventKind, Level] = {
    EventKind.INITIAL: Level.INFO,
    EventKind.IMPROVED: Level.INFO,
    EventKind.RHO_DOUBLED: Level.DEBUG,  # routine: rho changes every few iterations
    EventKind.RHO_HALVED: Level.DEBUG,
    EventKind.MERGE: Level.INFO,
    EventKind.RESTART: Level.INFO,
    EventKind.REFINE: Level.DEBUG,  # routine: every few iterations of a run
    EventKind.STAGNATION: Level.WARNING,
    EventKind.STOP: Level.INFO,
    EventKind.RUN_COMPLETE: Level.INFO,
    EventKind.RUN_INTERRUPTED: Level.WARNING,
}


class Event(str):
    """One event: its text (the string itself) and its ``kind``.

    Example::

        event = Event(EventKind.STAGNATION, "stagnation: no improvement above 1e-09 for 100 iterations")
        event.kind, event.level, event.text  # EventKind.STAGNATION, Level.WARNING, "stagnation: ..."
    """

    kind: EventKind

    def __new__(cls, kind: EventKind, text: str) -> "Event":
        event = super().__new__(cls, text)
        event.kind = kind
        return event

    def __getnewargs__(self) -> tuple[EventKind, str]:  # type: ignore[override]  # pickling (sweep workers)
        return (self.kind, str(self))

    @property
    def text(self) -> str:
        return str(self)

    @property
    def level(self) -> Level:
        return LEVELS[self.kind]

    def __repr__(self) -> str:
        return f"Event({self.kind.name}, {str(self)!r})"
