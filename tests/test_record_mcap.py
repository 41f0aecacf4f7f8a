"""The MCAP recorder and reader, as specifications."""

from __future__ import annotations

import errno
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import helpers
from helpers import ROOT
import psoviz
from psoviz import interrupts
from psoviz.errors import RecordingError
from psoviz.formats.mcap import encode as mcap_encode, recorder as mcap_sink
from psoviz.formats.mcap import schema as S
from psoviz.formats.mcap.reader import iter_records, mcap_info, open_mcap, read_metadata, read_run
from psoviz.formats.mcap.recorder import McapRecorder

PARTICLES, ITERATIONS = 20, 30


def small_scenario(**changes) -> psoviz.Scenario:
    return helpers.small_scenario(**{"particles": PARTICLES, "iterations": ITERATIONS, **changes})


@pytest.fixture(scope="module")
def optimum():
    return psoviz.optimum_for(small_scenario())


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, optimum):
    """One small run recorded, with the states it went through kept in memory."""
    path = tmp_path_factory.mktemp("mcap") / "run.mcap"
    states: list[psoviz.SwarmState] = []
    result = psoviz.plan(small_scenario(), observers=[McapRecorder(path), states.append], optimum=optimum)
    return path, states, result


def plain_messages(path: Path, topic: str) -> list:
    """Decoded messages of one topic with the mcap reader and the standard Protobuf decoder only."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(m.log_time, proto) for _, _, m, proto in reader.iter_decoded_messages(topics=[topic])]


class Interrupt:
    """A callback observer that raises KeyboardInterrupt (Ctrl-C) at one iteration."""

    def __init__(self, at: int):
        self.at = at

    def __call__(self, state: psoviz.SwarmState) -> None:
        if state.iteration == self.at:
            raise KeyboardInterrupt


# --- what a recording holds -----------------------------------------------------------


def test_the_plain_mcap_reader_reads_every_iteration_of_the_swarm(recorded):
    path, states, _ = recorded
    swarm = plain_messages(path, S.TOPIC_SWARM)
    assert [m.iteration for _, m in swarm] == [s.iteration for s in states] == list(range(ITERATIONS + 1))
    assert {m.particles for _, m in swarm} == {PARTICLES}
    assert [t for t, _ in swarm] == [s.iteration * S.MCAP_NS_PER_ITERATION for s in states]


def test_recorded_positions_and_velocities_are_exactly_the_in_memory_float64(recorded):
    path, states, _ = recorded
    for (_, m), state in zip(plain_messages(path, S.TOPIC_SWARM), states):
        shape = state.positions.shape
        assert np.array_equal(np.array(m.positions).reshape(shape), state.positions)
        assert np.array_equal(np.array(m.velocities).reshape(shape), state.velocities)
        assert np.array_equal(np.array(m.pbest_positions).reshape(shape), state.pbest_positions)
        assert np.array_equal(np.array(m.costs), state.costs)
        assert np.array_equal(np.array(m.pbest_costs), state.pbest_costs)
        assert {t.name: list(t.values) for t in m.terms} == {k: list(v) for k, v in state.terms.as_dict().items()}


def test_the_gbest_cost_series_equals_the_in_memory_run(recorded):
    path, states, _ = recorded
    gbest = plain_messages(path, S.TOPIC_GBEST)
    assert [m.cost for _, m in gbest] == [s.gbest_cost for s in states]
    assert [m.index for _, m in gbest] == [s.gbest_index for s in states]
    assert [m.rho for _, m in gbest] == [s.rho for s in states]
    metrics = plain_messages(path, S.TOPIC_METRICS)
    assert [m.diversity for _, m in metrics] == [s.metrics["diversity"] for s in states]


def test_the_run_message_holds_the_resolved_scenario_seed_and_versions(recorded):
    path, _, result = recorded
    [(_, run)] = plain_messages(path, S.TOPIC_RUN)
    assert json.loads(run.scenario_json) == json.loads(json.dumps(result.scenario.to_dict()))
    assert run.seed == result.seed
    assert (run.psoviz_version, run.numpy_version, run.python_version) == tuple(psoviz.planner.versions().values())
    assert list(run.cost_terms) == ["length", "collision", "bounds"]
    assert run.optimum_length == result.optimal_length


def test_events_are_foxglove_log_messages_at_their_iteration(recorded):
    path, states, _ = recorded
    logged = [(t // S.MCAP_NS_PER_ITERATION, m.message) for t, m in plain_messages(path, S.TOPIC_EVENTS)]
    expected = [(s.iteration, e) for s in states for e in s.events]
    assert logged[: len(expected)] == expected
    assert logged[-1][1].startswith("run complete: iteration limit")


def test_the_point_cloud_carries_every_waypoint_with_a_colour(recorded):
    path, states, _ = recorded
    clouds = list(iter_records(path, [S.TOPIC_POINTS]))
    assert len(clouds) == len(states)
    cloud, state = clouds[-1].data, states[-1]
    assert np.array_equal(cloud["x"], state.positions[..., 0].ravel().astype(np.float32))
    assert np.array_equal(cloud["particle"], np.repeat(np.arange(PARTICLES), state.positions.shape[1]))
    assert set(cloud) >= {"x", "y", "z", "red", "green", "blue", "alpha", "cost"}


def test_the_world_scene_has_every_obstacle_and_the_gbest_scene_follows_the_leader(recorded):
    path, states, result = recorded
    [world] = list(iter_records(path, [S.TOPIC_SCENE_WORLD]))
    entities = {e["id"]: e for e in world.data["entities"]}
    assert len(entities["world/obstacles"]["cubes"]) == len(result.scenario.obstacles)
    assert {"world/start", "world/goal", "world/border", "world/optimum"} <= set(entities)
    updates = [r.iteration for r in iter_records(path, [S.TOPIC_SCENE_GBEST])]
    changed = [s.iteration for i, s in enumerate(states) if i == 0 or (s.gbest_index, s.gbest_cost) != (states[i - 1].gbest_index, states[i - 1].gbest_cost)]
    assert updates == changed


def test_the_psoviz_reader_streams_records_in_iteration_order_with_shaped_arrays(recorded):
    path, states, _ = recorded
    records = list(iter_records(path))
    assert [r.iteration for r in records] == sorted(r.iteration for r in records)
    swarm = [r for r in records if r.topic == S.TOPIC_SWARM]
    for record, state in zip(swarm, states):
        assert record.data["positions"].shape == state.positions.shape
        assert np.array_equal(record.data["positions"], state.positions)
        assert np.array_equal(record.data["terms"]["collision"], state.terms.collision)
    run = read_run(path)
    assert run["scenario"]["name"] == "three_obstacles" and run["start"].shape == (2,)


def test_mcap_info_summarizes_scenario_seed_progress_result_and_channels(recorded):
    path, states, result = recorded
    info = mcap_info(path)
    assert info["scenario"] == "three_obstacles"
    assert (info["seed"], info["particles"], info["waypoints"]) == (0, PARTICLES, 8)
    assert info["iterations"] == ITERATIONS and info["iterations_recorded"] == len(states)
    assert info["gbest_cost"] == result.cost and info["path_length"] == result.path_length
    assert info["complete"] is True and info["interrupted"] is False
    assert info["stop_reason"] == "iteration limit"
    assert info["bytes"] == path.stat().st_size
    counts = {c["topic"]: c["messages"] for c in info["channels"]}
    assert counts[S.TOPIC_SWARM] == counts[S.TOPIC_GBEST] == len(states)
    assert set(counts) == set(S.MCAP_TOPICS)
    assert read_metadata(path)["complete"] == "true"


def test_the_hand_encoded_swarm_message_is_what_protobuf_itself_writes(recorded):
    _, states, _ = recorded
    encoders = mcap_encode.Encoders.load()
    state = states[3]
    message = encoders.ps["Swarm"](
        iteration=state.iteration, particles=state.particles, waypoints=state.positions.shape[1],
        positions=state.positions.ravel().tolist(), velocities=state.velocities.ravel().tolist(),
        costs=state.costs.tolist(), pbest_positions=state.pbest_positions.ravel().tolist(),
        pbest_costs=state.pbest_costs.tolist(), pbest_lengths=state.pbest_lengths.tolist(),
    )
    for name, values in state.terms.as_dict().items():
        message.terms.add(name=name, values=values.tolist())
    assert encoders.swarm(state) == message.SerializeToString()
    assert encoders.swarm(states[0])[:1] != b"\x08"  # iteration 0 is left out, as Protobuf does


def test_the_hand_assembled_point_cloud_is_what_protobuf_itself_writes(recorded):
    from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud

    _, states, _ = recorded
    encoded = mcap_encode.Encoders.load().points(states[7])
    decoded = PointCloud.FromString(encoded)
    assert decoded.timestamp.seconds == 7 and decoded.point_stride == 24
    assert decoded.SerializeToString() == encoded


def test_a_cells_mode_run_records_its_cell_route_as_the_gbest_path(tmp_path):
    scenario = small_scenario(mode="cells", iterations=5)
    path = tmp_path / "cells.mcap"
    result = psoviz.plan(scenario, observers=[McapRecorder(path)])
    [last] = [r.data for r in iter_records(path, [S.TOPIC_GBEST]) if r.iteration == 5]
    assert np.array_equal(last["path"], result.path)
    assert mcap_info(path)["mode"] == "cells"


# --- the fast paths write what the slow ones would ----------------------------------------


def test_the_hand_encoded_gbest_scene_update_is_what_protobuf_itself_writes():
    encoders = mcap_encode.Encoders.load()
    rng = np.random.default_rng(3)
    awkward = np.array([[0.0, -0.0], [1e-300, 5.0], [-3.0, 0.0]])  # zeros are left out, -0.0 is not
    paths = [rng.random((10, 2)) * 10, np.zeros((2, 2)), awkward, rng.random((300, 2))]
    for iteration in (0, 1, 299, 10**6):
        for path in paths:
            for thickness in (0.06, 0.0):
                update = encoders.fg["SceneUpdate"]()
                entity = encoders._entity("gbest/path", iteration)
                entity.lines.append(encoders._line(path, mcap_encode._GBEST_LINE_RGBA, thickness))
                update.entities.append(entity)
                assert encoders.gbest_scene(iteration, path, thickness) == update.SerializeToString()


def test_recorded_metrics_are_numpys_mean_median_and_norm_bit_for_bit(recorded):
    path, states, _ = recorded
    for (_, m), state in zip(plain_messages(path, S.TOPIC_METRICS), states):
        flat = state.positions.reshape(state.particles, -1)
        assert m.mean_cost == float(state.costs.mean())
        assert m.median_cost == float(np.median(state.costs))
        assert m.diversity == float(np.linalg.norm(flat - flat.mean(axis=0), axis=1).mean())
        assert m.mean_speed == float(np.linalg.norm(state.velocities, axis=-1).mean())
        assert m.feasible_fraction == float(state.terms.collision_free.mean())


def test_ctrl_c_between_iterations_is_raised_at_once_and_the_handler_is_put_back():
    import os
    import signal

    before = signal.getsignal(signal.SIGINT)
    held = interrupts.HeldInterrupts()
    held.install()
    try:
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)  # not holding: the usual KeyboardInterrupt
            signal.pthread_sigmask(signal.SIG_SETMASK, [])  # a no-op giving Python a chance to run the handler
        held.holding = True
        os.kill(os.getpid(), signal.SIGINT)
        signal.pthread_sigmask(signal.SIG_SETMASK, [])
        with pytest.raises(KeyboardInterrupt):
            held.release()  # held until here
    finally:
        held.uninstall()
    assert signal.getsignal(signal.SIGINT) is before


# --- reproducibility and thinning -------------------------------------------------------


def test_the_same_seed_twice_writes_byte_identical_files(tmp_path, optimum):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    psoviz.plan(small_scenario(), observers=[McapRecorder(a)], optimum=optimum)
    psoviz.plan(small_scenario(), observers=[McapRecorder(b)], optimum=optimum)
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize("compression", ["lz4", "zstd", "none"])
def test_both_compressions_read_back_the_same_records(tmp_path, optimum, compression):
    path = tmp_path / f"{compression}.mcap"
    psoviz.plan(small_scenario(iterations=5), observers=[McapRecorder(path, compression=compression)], optimum=optimum)
    assert mcap_info(path)["compression"] == [compression]
    assert len(list(iter_records(path, [S.TOPIC_SWARM]))) == 6


def test_record_every_keeps_the_first_and_the_last_iteration(tmp_path, optimum):
    path = tmp_path / "thin.mcap"
    psoviz.plan(small_scenario(), observers=[McapRecorder(path, record_every=7)], optimum=optimum)
    assert [r.iteration for r in iter_records(path, [S.TOPIC_SWARM])] == [0, 7, 14, 21, 28, 30]
    assert [r.iteration for r in iter_records(path, [S.TOPIC_POINTS])] == [0, 7, 14, 21, 28, 30]
    assert len(list(iter_records(path, [S.TOPIC_GBEST]))) == ITERATIONS + 1  # scalars stay complete
    assert mcap_info(path)["iterations_recorded"] == 6


def test_a_bad_record_every_is_an_input_error(tmp_path):
    with pytest.raises(psoviz.InputError, match="record_every"):
        McapRecorder(tmp_path / "x.mcap", record_every=0)


# --- how runs end --------------------------------------------------------------------------


def test_a_failed_run_leaves_no_file(tmp_path, optimum):
    path = tmp_path / "failed.mcap"

    def explode(state):
        if state.iteration == 3:
            raise RuntimeError("boom")

    with pytest.raises(RecordingError, match="boom"):  # plan() reports an observer's failure so
        psoviz.plan(small_scenario(), observers=[McapRecorder(path), explode], optimum=optimum)
    assert list(tmp_path.iterdir()) == []


def test_close_without_a_result_discards_the_partial_file_and_close_is_idempotent(tmp_path, optimum, recorded):
    path = tmp_path / "aborted.mcap"
    recorder = McapRecorder(path)
    _, states, result = recorded
    recorder.open(psoviz.RunInfo(result.scenario, result.seed, optimum, psoviz.cost.make_cost(result.scenario), psoviz.planner.versions()))
    recorder.write(states[0])
    assert recorder.partial.exists() and not path.exists()
    recorder.close(None)
    recorder.close(result)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("order", ["recorder first", "recorder last"])
def test_an_interrupted_run_leaves_a_readable_file_marked_incomplete(tmp_path, optimum, order):
    path = tmp_path / "interrupted.mcap"
    recorder, stop = McapRecorder(path, record_every=4), Interrupt(at=5)
    observers = [recorder, stop] if order == "recorder first" else [stop, recorder]
    result = psoviz.plan(small_scenario(), observers=observers, optimum=optimum)
    assert result.stop_reason == "interrupted" and result.iterations == 5
    info = mcap_info(path)
    assert info["complete"] is False and info["interrupted"] is True
    assert info["stop_reason"] == "interrupted" and info["iterations"] == 5
    assert read_metadata(path)["complete"] == "false"
    assert [r.iteration for r in iter_records(path, [S.TOPIC_SWARM])] == [0, 4, 5]  # the last state, at close
    [summary] = [r.data for r in iter_records(path, [S.TOPIC_SUMMARY])]
    assert summary["complete"] is False
    assert list(tmp_path.iterdir()) == [path]


def test_ctrl_c_during_a_write_waits_until_the_iteration_is_written():
    import os
    import signal

    reached_the_end = False
    with pytest.raises(KeyboardInterrupt):
        with interrupts.signals_deferred():
            os.kill(os.getpid(), signal.SIGINT)
            reached_the_end = True
    assert reached_the_end


def test_ctrl_c_in_the_middle_of_writing_an_iteration_still_leaves_a_whole_readable_file(tmp_path, optimum, monkeypatch):
    import os
    import signal

    original = McapRecorder._add

    def add(self, topic, iteration, data):
        if iteration == 3 and topic == S.TOPIC_SWARM:
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C between two records of iteration 3
        original(self, topic, iteration, data)

    monkeypatch.setattr(McapRecorder, "_add", add)
    path = tmp_path / "ctrl-c.mcap"
    result = psoviz.plan(small_scenario(), observers=[McapRecorder(path)], optimum=optimum)
    assert result.stop_reason == "interrupted" and result.iterations == 3
    with open_mcap(path) as recording:
        recording.verify()
        counts = recording.message_counts()
    assert counts[S.TOPIC_SWARM] == counts[S.TOPIC_GBEST] == counts[S.TOPIC_METRICS] == 4  # 0..3, once each
    assert mcap_info(path)["complete"] is False


# --- files that cannot be written or read -------------------------------------------------


@pytest.mark.parametrize("where", ["missing directory", "parent is a file"])
def test_an_unwritable_directory_is_a_recording_error_naming_the_path(tmp_path, optimum, where):
    parent = tmp_path / "missing" if where == "missing directory" else tmp_path / "file.txt"
    if where == "parent is a file":
        parent.write_text("not a directory")
    path = parent / "run.mcap"
    with pytest.raises(RecordingError, match=str(path)) as caught:
        psoviz.plan(small_scenario(), observers=[McapRecorder(path)], optimum=optimum)
    assert "\n" not in str(caught.value)
    assert not path.exists() and not Path(str(path) + ".partial").exists()


def test_a_full_disk_is_a_recording_error_and_leaves_no_file(tmp_path, optimum, monkeypatch):
    class FullDisk:
        def __init__(self, path):
            self.file, self.written = open(path, "wb"), 0

        def write(self, data):
            self.written += len(data)
            if self.written > 200_000:
                raise OSError(errno.ENOSPC, "No space left on device")
            return self.file.write(data)

        def __getattr__(self, name):
            return getattr(self.file, name)

    monkeypatch.setattr(mcap_sink, "_open_output", FullDisk)
    path = tmp_path / "full.mcap"
    with pytest.raises(RecordingError, match=f"cannot write recording {path}: No space left on device"):
        psoviz.plan(small_scenario(), observers=[McapRecorder(path)], optimum=optimum)
    assert list(tmp_path.iterdir()) == []


def test_a_truncated_file_is_a_recording_error(recorded, tmp_path):
    path, _, _ = recorded
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(RecordingError, match="truncated"):
        mcap_info(cut)
    with pytest.raises(RecordingError, match="truncated"):
        list(iter_records(cut))


def test_a_corrupted_chunk_is_a_recording_error_when_read(recorded, tmp_path):
    path, _, _ = recorded
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle : middle + 64] = bytes(64)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match="corrupt"):
        with open_mcap(bad) as recording:
            recording.verify()


def test_a_file_that_is_not_mcap_is_a_recording_error(tmp_path):
    text = tmp_path / "notes.mcap"
    text.write_text("hello, I am not a recording\n" * 10)
    with pytest.raises(RecordingError, match="not an MCAP file"):
        mcap_info(text)
    with pytest.raises(RecordingError, match="no such file"):
        mcap_info(tmp_path / "missing.mcap")


def test_an_mcap_file_that_psoviz_did_not_write_is_a_recording_error(tmp_path):
    from mcap.writer import Writer

    other = tmp_path / "other.mcap"
    with open(other, "wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2", library="someone else")
        channel = writer.register_channel("/chatter", "json", 0)
        writer.add_message(channel, log_time=0, publish_time=0, data=b"{}")
        writer.finish()
    with pytest.raises(RecordingError, match="not a psoviz recording"):
        mcap_info(other)


# --- staying light -----------------------------------------------------------------------------


def test_importing_psoviz_and_its_mcap_modules_does_not_import_mcap_or_protobuf():
    code = (
        "import sys, psoviz, psoviz.formats.mcap.recorder, psoviz.formats.mcap.reader; "
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('mcap', 'mcap_protobuf', 'google', 'foxglove_schemas_protobuf', 'zstandard', 'lz4')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == "[]"

