"""The MCAP's Foxglove channels: the swarm as SceneUpdate lines, and a file Rerun's converter accepts."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

import psoviz
from psoviz.formats.mcap import schema as S
from psoviz.formats.mcap.recorder import McapRecorder
from psoviz.rerun_binary import rerun_command

from helpers import small_scenario


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    path = tmp_path_factory.mktemp("fox") / "run.mcap"
    result = psoviz.plan(small_scenario(12, 6), observers=[McapRecorder(path)])
    return path, result


def _scenes(path, topic):
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        for _, _, message in make_reader(f).iter_messages(topics=[topic], log_time_order=True):
            update = SceneUpdate()
            update.ParseFromString(message.data)
            yield message.log_time, update


def test_the_swarm_paths_are_line_lists_protobuf_reads_back_exactly(recording) -> None:
    path, result = recording
    scenes = list(_scenes(path, S.TOPIC_SCENE_PATHS))
    assert len(scenes) == result.iterations + 1  # every recorded iteration
    log_time, last = scenes[-1]
    entity = last.entities[0]
    assert entity.id == "swarm/paths" and entity.frame_id == S.SCENE_FRAME
    assert entity.timestamp.seconds * 10**9 + entity.timestamp.nanos == log_time
    n, k = 12, result.final_state.positions.shape[1]
    assert sum(len(line.points) for line in entity.lines) == n * (k + 2)  # start, K waypoints, goal
    assert all(line.type == line.LINE_LIST and len(line.indices) == 2 * len(line.points) // (k + 2) * (k + 1)
               for line in entity.lines)
    free = result.final_state.terms.collision_free
    first = entity.lines[0]
    drawn = np.array([[p.x, p.y] for p in first.points]).reshape(-1, k + 2, 2)
    expected = result.final_state.positions[free] if free.any() else result.final_state.positions[~free]
    assert np.array_equal(drawn[:, 1:-1], expected)  # float64, exact


def test_velocities_and_personal_bests_are_drawn_too(recording) -> None:
    path, result = recording
    _, velocities = list(_scenes(path, S.TOPIC_SCENE_VELOCITIES))[-1]
    line = velocities.entities[0].lines[0]
    state = result.final_state
    tips = np.array([[p.x, p.y] for p in line.points]).reshape(*state.positions.shape[:2], 2, 2)
    assert np.array_equal(tips[..., 0, :], state.positions)
    assert np.allclose(tips[..., 1, :], state.positions + state.velocities, rtol=0, atol=1e-12)
    pbests = list(_scenes(path, S.TOPIC_SCENE_PBESTS))
    assert 1 <= len(pbests) <= result.iterations + 1  # only when a personal best moved
    assert pbests[0][1].entities[0].id == "swarm/pbests"


def test_a_large_swarm_is_drawn_every_sth_particle_and_kept_whole_on_the_swarm_channel(tmp_path) -> None:
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    n = S.SCENE_MAX_PARTICLES * 2 + 50  # every 3rd particle drawn: 0, 3, ..., 249
    path = tmp_path / "big.mcap"
    result = psoviz.plan(small_scenario(n, 2), observers=[McapRecorder(path)])
    state = result.final_state
    _, velocities = list(_scenes(path, S.TOPIC_SCENE_VELOCITIES))[-1]
    tips = np.array([[p.x, p.y] for p in velocities.entities[0].lines[0].points]).reshape(-1, state.positions.shape[1], 2, 2)
    assert len(tips) == len(range(0, n, 3)) <= S.SCENE_MAX_PARTICLES
    assert np.array_equal(tips[..., 0, :], state.positions[::3])
    _, paths = list(_scenes(path, S.TOPIC_SCENE_PATHS))[-1]
    assert sum(len(line.points) for line in paths.entities[0].lines) == len(tips) * (state.positions.shape[1] + 2)
    with open(path, "rb") as f:  # the exact channel, read with the standard decoder: every particle
        *_, (_, _, _, swarm) = make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages([S.TOPIC_SWARM])
    assert np.array_equal(np.reshape(swarm.positions, state.positions.shape), state.positions)


@pytest.mark.slow
def test_rerun_converts_the_mcap_into_a_recording_its_verifier_accepts(recording, tmp_path) -> None:
    path, _ = recording
    rerun = rerun_command()
    out = tmp_path / "converted.rrd"
    subprocess.run([*rerun, "mcap", "convert", str(path), "-o", str(out)], check=True, capture_output=True,
                   timeout=120)
    verified = subprocess.run([*rerun, "rrd", "verify", str(out)], capture_output=True, text=True, timeout=120)
    assert verified.returncode == 0, verified.stdout[-2000:] + verified.stderr[-2000:]
