"""The .rrd framing walk: what a finished file, a killed run's file and damaged ones look like."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest

import psoviz
from psoviz.errors import RecordingError
from psoviz.formats.rrd.framing import check_framing
from psoviz.formats.rrd.recorder import RerunRecorder

from helpers import SCENARIOS


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> bytes:
    path = tmp_path_factory.mktemp("framing") / "run.rrd"
    scenario = psoviz.load_scenario(SCENARIOS / "one_obstacle.yaml").with_pso(particles=10, iterations=20)
    psoviz.plan(scenario, observers=[RerunRecorder(path)])
    return path.read_bytes()


def _boundaries(data: bytes) -> list[int]:
    """Where each message starts, and where the end message's payload ends."""
    position, starts = 12, []
    while True:
        starts.append(position)
        kind, length = struct.unpack_from("<QQ", data, position)
        position += 16 + length
        if kind == 0:
            return starts + [position]


def _write(tmp_path: Path, data: bytes) -> Path:
    path = tmp_path / "x.rrd"
    path.write_bytes(data)
    return path


def test_a_finished_file_has_its_end_and_footer(finished, tmp_path):
    framing = check_framing(_write(tmp_path, finished))
    assert framing.ended and framing.footer and framing.messages > 3


def test_a_killed_run_stops_at_a_message_boundary_and_is_still_read(finished, tmp_path):
    last = _boundaries(finished)[-3]  # the start of the message before the end message
    framing = check_framing(_write(tmp_path, finished[:last]))
    assert not framing.ended and not framing.footer


@pytest.mark.parametrize("cut, words", [(-10, "inside its footer"), (-40, "which needs"), (20, "inside the header")])
def test_a_cut_file_is_damaged(finished, tmp_path, cut, words):
    with pytest.raises(RecordingError, match=f"x.rrd: is damaged: cut short at byte .*{words}"):
        check_framing(_write(tmp_path, finished[:cut]))


def test_two_streams_one_after_the_other_are_two_recordings(finished, tmp_path):
    with pytest.raises(RecordingError, match="two recordings concatenated"):
        check_framing(_write(tmp_path, finished + finished))
    unfinished = finished[: _boundaries(finished)[-3]]
    with pytest.raises(RecordingError, match="two recordings concatenated"):
        check_framing(_write(tmp_path, unfinished + unfinished))


def test_bytes_after_the_footer_are_refused(finished, tmp_path):
    with pytest.raises(RecordingError, match="3 trailing bytes"):
        check_framing(_write(tmp_path, finished + b"abc"))
