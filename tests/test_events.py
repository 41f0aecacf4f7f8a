"""Typed events: a kind and a text; the stop reason is a field of the state, not a parsed prefix."""

from __future__ import annotations

import pickle

from psoviz import load_scenario, plan
from psoviz.events import LEVELS, Event, EventKind, Level

from helpers import SCENARIOS


def test_every_event_kind_has_one_level() -> None:
    assert set(LEVELS) == set(EventKind)
    assert LEVELS[EventKind.STAGNATION] is Level.WARNING and LEVELS[EventKind.RHO_HALVED] is Level.DEBUG


def test_an_event_is_its_text_with_a_kind_and_survives_pickling() -> None:
    event = Event(EventKind.MERGE, "merge: 2 sub-swarms join one gbest swarm")
    assert event == "merge: 2 sub-swarms join one gbest swarm" and event.text == str(event)
    back = pickle.loads(pickle.dumps(event))
    assert back.kind is EventKind.MERGE and back == event and back.level is Level.INFO


def test_the_stop_reason_is_a_field_of_the_last_state_only() -> None:
    scenario = load_scenario(SCENARIOS / "one_obstacle.yaml").with_pso(particles=10, iterations=30)
    states = []
    result = plan(scenario, observers=[states.append])
    assert [s.stop_reason for s in states[:-1]] == [None] * (len(states) - 1)
    assert states[-1].stop_reason == result.stop_reason == "iteration limit" and states[-1].is_last
    assert states[-1].events[-1].kind is EventKind.STOP
    kinds = {e.kind for s in states for e in s.events}
    assert EventKind.INITIAL in kinds and EventKind.IMPROVED in kinds
    assert all(isinstance(e, Event) for s in states for e in s.events)
