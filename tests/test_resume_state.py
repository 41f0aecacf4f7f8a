"""The MCAP holds the optimizer's whole state at every recorded iteration: every field, bit for bit.

These are the specification of /psoviz/state: a field added to SwarmState (or to CostTerms)
that is neither recorded nor declared derived fails here, before a resumed run could silently
continue from an incomplete state.
"""

from __future__ import annotations

import dataclasses
from itertools import groupby
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import psoviz
from helpers import small_scenario
from psoviz.cost.base import CostTerms
from psoviz.formats.mcap import schema as S
from psoviz.formats.mcap.reader import iter_records
from psoviz.formats.mcap.recorder import McapRecorder
from psoviz.formats.mcap.state import DERIVED, RECORDED, RECORDED_TERMS, restore_state
from psoviz.pso import SwarmState


def test_every_field_of_the_swarm_state_is_recorded_or_declared_derived() -> None:
    names = [f.name for f in dataclasses.fields(SwarmState)]
    missing = [name for name in names if name not in RECORDED and name not in DERIVED]
    assert not missing, f"SwarmState fields neither recorded nor declared derived (psoviz/formats/mcap/state.py): {missing}"
    assert not set(RECORDED) & set(DERIVED)
    assert set(RECORDED) | set(DERIVED) <= set(names), "a field listed in state.py is no longer in SwarmState"


def test_every_cost_term_is_recorded() -> None:
    assert sorted(RECORDED_TERMS) == sorted(f.name for f in dataclasses.fields(CostTerms))


class _Keeper:
    """Keeps every state a run hands its observers, and the generator's state after each."""

    def __init__(self) -> None:
        self.states: list[tuple[SwarmState, dict[str, Any]]] = []

    def open(self, run: psoviz.RunInfo) -> None:
        self.generator_state = run.generator_state

    def write(self, state: SwarmState) -> None:
        self.states.append((state, self.generator_state()))

    def close(self, result: Any) -> None:
        pass


def _same(a: Any, b: Any, where: str) -> None:
    """Equal bit for bit: arrays in dtype, shape and bytes; dataclasses field by field; events with kinds."""
    if dataclasses.is_dataclass(a):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            _same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape, where
        assert a.tobytes() == b.tobytes(), where
    elif isinstance(a, tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{where}[{i}]")
            assert getattr(x, "kind", None) == getattr(y, "kind", None), where
    else:
        assert a == b and float(a) == float(b) if isinstance(a, float) else a == b, (where, a, b)


@pytest.mark.parametrize("record_every", [1, 4])
def test_each_recorded_iteration_reads_back_as_the_state_and_generator_the_run_had(tmp_path: Path,
                                                                                   record_every: int) -> None:
    keeper = _Keeper()
    path = tmp_path / "run.mcap"
    psoviz.plan(small_scenario(12, 25), observers=[McapRecorder(path, record_every=record_every), keeper])
    topics = [S.TOPIC_SWARM, S.TOPIC_GBEST, S.TOPIC_STATE]
    restored = {}
    for iteration, group in groupby(iter_records(path, topics), key=lambda r: r.iteration):
        found = {r.topic: r.data for r in group}
        if S.TOPIC_SWARM in found:
            restored[iteration] = restore_state(found[S.TOPIC_SWARM], found[S.TOPIC_GBEST], found[S.TOPIC_STATE])
    assert sorted(restored) == [i for i in range(26) if i % record_every == 0 or i == 25]
    for state, generator in keeper.states:
        if state.iteration in restored:
            back, back_generator = restored[state.iteration]
            _same(state, back, f"iteration {state.iteration}")
            assert back_generator == generator


def test_the_state_channel_keeps_the_file_byte_identical_run_to_run(tmp_path: Path) -> None:
    for name in ("a.mcap", "b.mcap"):
        psoviz.plan(small_scenario(12, 15), observers=[McapRecorder(tmp_path / name)])
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()


def _protobuf_state(state: SwarmState, generator: dict[str, Any] | None) -> bytes:
    """psoviz.State filled into Protobuf's own message object: the reference for the hand encoder."""
    import json

    from psoviz.formats.mcap.encode import Encoders

    message = Encoders.load().ps["State"](
        iteration=state.iteration, generator=json.dumps(generator, sort_keys=True) if generator else "",
        collision_free=state.terms.collision_free.tolist(), pbest_collision_free=state.pbest_collision_free.tolist(),
        subswarm=state.subswarm.tolist(), stop_reason=state.stop_reason or "")
    for event in state.events:
        message.events.add(kind=event.kind.name, text=str(event))
    return message.SerializeToString()


def test_the_hand_encoded_state_is_the_bytes_protobuf_writes() -> None:
    from dataclasses import replace

    from psoviz.formats.mcap.encode import Encoders

    keeper = _Keeper()
    psoviz.plan(small_scenario(12, 12, subswarms=4, merge_fraction=0.5), observers=[keeper])
    encode = Encoders.load().state
    for state, generator in keeper.states:
        assert encode(state, generator) == _protobuf_state(state, generator), state.iteration
    last, generator = keeper.states[-1]
    wide = np.array([0, 1, 127, 128, 300, 16383, 16384, 2**31 - 1, 5, 7, 9, 11][: last.particles])
    assert last.stop_reason and encode(replace(last, subswarm=wide), None) == _protobuf_state(replace(last, subswarm=wide), None)
