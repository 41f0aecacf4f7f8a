"""psoviz diff: MCAP and .rrd recordings compared with tolerances, as specifications."""

from __future__ import annotations

import functools
import json
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest
from click.testing import CliRunner

import helpers
import psoviz
from psoviz.cli import main
from psoviz.formats import diff_recordings
from psoviz.formats.compare import DEFAULT_ATOL, DEFAULT_RTOL
from psoviz.errors import InputError, RecordingError
from psoviz.formats.mcap import schema as S
from psoviz.formats.rrd import schema as R
from psoviz.formats.mcap.recorder import McapRecorder
from psoviz.testing import assert_recordings_match, record_mcap

PARTICLES, ITERATIONS = 16, 40
AT, PARTICLE, WAYPOINT, AXIS = 37, 12, 3, 1  # the one velocity element a test changes: velocities[12, 3, 1] at 37


small_scenario = functools.partial(helpers.small_scenario, PARTICLES, ITERATIONS)


class Nudged:
    """An McapRecorder that records one velocity element of one iteration changed by ``change``."""

    def __init__(self, path: Path, change: Callable[[float], float], index: tuple[int, int, int] = (PARTICLE, WAYPOINT, AXIS),
                 at: int = AT):
        self.recorder = McapRecorder(path)
        self.change, self.index, self.at = change, index, at

    def open(self, run: Any) -> None:
        self.recorder.open(run)

    def write(self, state: psoviz.SwarmState) -> None:
        if state.iteration == self.at:
            velocities = state.velocities.copy()
            velocities[self.index] = self.change(float(velocities[self.index]))
            state = replace(state, velocities=velocities)
        self.recorder.write(state)

    def close(self, result: Any) -> None:
        self.recorder.close(result)


@pytest.fixture(scope="module")
def optimum() -> psoviz.Optimum:
    return psoviz.optimum_for(small_scenario())


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory, optimum: psoviz.Optimum) -> dict[str, Any]:
    """A baseline recording, a second identical run, and the baseline's states."""
    folder = tmp_path_factory.mktemp("diff")
    states: list[psoviz.SwarmState] = []
    psoviz.plan(small_scenario(), observers=[McapRecorder(folder / "base.mcap"), states.append], optimum=optimum)
    psoviz.plan(small_scenario(), observers=[McapRecorder(folder / "again.mcap")], optimum=optimum)
    return {"folder": folder, "base": folder / "base.mcap", "again": folder / "again.mcap", "states": states}


@pytest.fixture(scope="module")
def four_ulps(runs: dict[str, Any], optimum: psoviz.Optimum) -> Path:
    """The baseline with one velocity 4 ulps larger at iteration AT."""
    return nudged(runs, optimum, "four_ulps", ulps(4))


def nudged(runs: dict[str, Any], optimum: psoviz.Optimum, name: str, change: Callable[[float], float],
           index: tuple[int, int, int] = (PARTICLE, WAYPOINT, AXIS)) -> Path:
    path = runs["folder"] / f"{name}.mcap"
    psoviz.plan(small_scenario(), observers=[Nudged(path, change, index)], optimum=optimum)
    return path


def fastest(runs: dict[str, Any]) -> tuple[int, int, int]:
    """The velocity element of largest magnitude at iteration AT (a relative change of it is visible)."""
    v = np.abs(runs["states"][AT].velocities)
    return tuple(int(i) for i in np.unravel_index(np.argmax(v), v.shape))


def ulps(k: int) -> Callable[[float], float]:
    def change(x: float) -> float:
        for _ in range(k):
            x = float(np.nextafter(x, np.inf))
        return x
    return change


def cli(*args: Any) -> Any:
    return CliRunner().invoke(main, ["diff", *map(str, args)])


# --- what the diff finds -------------------------------------------------------------------


def test_identical_runs_compare_equal_and_byte_identical(runs: dict[str, Any]) -> None:
    report = diff_recordings(runs["base"], runs["again"], rtol=0.0, atol=0.0)
    assert report.equal and report.first is None and not report.fields
    assert report.messages_compared > ITERATIONS and report.messages_identical == report.messages_compared
    assert report.iterations_compared == ITERATIONS + 1
    assert "equal within rtol=0, atol=0" in report.text()
    result = cli(runs["base"], runs["again"])
    assert result.exit_code == 0, result.output


def test_the_diff_finds_one_changed_float_in_one_particle_at_one_iteration_and_names_it(runs, four_ulps) -> None:
    report = diff_recordings(runs["base"], four_ulps, rtol=0.0, atol=0.0)
    first = report.first
    assert not report.equal and first is not None
    assert (first.topic, first.iteration, first.particle, first.field) == (S.TOPIC_SWARM, AT, PARTICLE, f"velocities[{WAYPOINT}].y")
    assert first.b == float(np.nextafter(np.nextafter(np.nextafter(np.nextafter(first.a, np.inf), np.inf), np.inf), np.inf))
    text = report.text()
    assert f"first divergence: iteration {AT}, particle {PARTICLE}, {S.TOPIC_SWARM} velocities[{WAYPOINT}].y" in text
    stats = report.fields[f"{S.TOPIC_SWARM} velocities"]
    assert (stats.iterations_differing, stats.first, stats.last) == (1, AT, AT)
    # Only that message changed: the positions are as recorded, at most a derived metric moved.
    assert set(report.fields) <= {f"{S.TOPIC_SWARM} velocities", f"{S.TOPIC_METRICS} mean_speed"}


def test_a_few_ulps_are_inside_the_default_tolerances(runs, four_ulps) -> None:
    report = diff_recordings(runs["base"], four_ulps)
    assert report.equal, report.text()
    assert report.messages_identical < report.messages_compared  # decoded and compared, not skipped


def test_a_visible_change_is_reported_with_both_values_and_its_relative_size(runs, optimum) -> None:
    index = fastest(runs)
    path = nudged(runs, optimum, "one_permille", lambda x: x * 1.001, index)
    report = diff_recordings(runs["base"], path)
    assert report.first.particle == index[0] and report.first.iteration == AT
    assert "rel 0.0999%" in report.first.describe()
    a, b = report.first.a, report.first.b
    assert b == pytest.approx(a * 1.001, rel=1e-12)


def test_different_seeds_report_the_first_divergent_iteration(runs, optimum) -> None:
    other = runs["folder"] / "seed1.mcap"
    psoviz.plan(small_scenario(seed=1), observers=[McapRecorder(other)], optimum=optimum)
    report = diff_recordings(runs["base"], other)
    assert not report.equal
    assert report.first.iteration == 0 and report.first.topic == S.TOPIC_SWARM  # the initial swarms differ
    assert report.metadata["seed"] == (0, 1)
    text = report.text()
    assert "first divergence: iteration 0, particle 0, /psoviz/swarm positions[0].x" in text
    assert "seed: 0 vs 1" in text and "shown, not compared" in text
    assert f"final gbest cost: {report.final_gbest[0]:.10g} vs {report.final_gbest[1]:.10g}" in text
    result = cli(runs["base"], other)
    assert result.exit_code == 1 and "first divergence: iteration 0" in result.output


def test_a_changed_c1_first_diverges_at_iteration_2_because_c1_weighs_pbest_minus_position_zero_at_first(
        tmp_path, runs, optimum) -> None:
    changed = record_mcap(small_scenario(c1=1.6), tmp_path / "c1.mcap")
    assert changed.iterations == ITERATIONS
    report = diff_recordings(runs["base"], tmp_path / "c1.mcap")
    assert report.first.iteration == 2 and report.first.field.startswith("positions")
    assert report.metadata["scenario.pso.c1"] == (1.49445, 1.6)
    stats = report.fields[f"{S.TOPIC_SWARM} velocities"]
    assert stats.first == 2 and stats.last == ITERATIONS and stats.iterations_differing == ITERATIONS - 1


def test_json_output_is_one_object_with_the_first_divergence_and_the_field_statistics(runs, four_ulps) -> None:
    result = cli("--json", runs["base"], four_ulps, "--rtol", "0", "--atol", "0")
    assert result.exit_code == 1
    data = json.loads(result.output)
    assert data["equal"] is False and data["kind"] == "mcap"
    assert data["first_divergence"]["iteration"] == AT and data["first_divergence"]["particle"] == PARTICLE
    assert data["first_divergence"]["text"].startswith(f"iteration {AT}, particle {PARTICLE}")
    assert data["fields"][f"{S.TOPIC_SWARM} velocities"]["first_iteration"] == AT
    assert data["rtol"] == 0 and data["atol"] == 0


def test_metadata_differences_are_shown_but_fail_only_with_strict(tmp_path, runs, optimum) -> None:
    described = replace(small_scenario(), description="the same problem, described differently")
    psoviz.plan(described, observers=[McapRecorder(tmp_path / "described.mcap")], optimum=optimum)
    report = diff_recordings(runs["base"], tmp_path / "described.mcap")
    assert report.equal and "scenario.description" in report.metadata
    assert "scenario.description" in report.text()
    assert not diff_recordings(runs["base"], tmp_path / "described.mcap", strict=True).equal
    assert cli("--strict", runs["base"], tmp_path / "described.mcap").exit_code == 1


def test_recordings_with_different_record_every_are_compared_where_both_have_the_swarm(tmp_path, runs, optimum) -> None:
    psoviz.plan(small_scenario(), observers=[McapRecorder(tmp_path / "every5.mcap", record_every=5)], optimum=optimum)
    report = diff_recordings(runs["base"], tmp_path / "every5.mcap")
    assert not report.equal and report.first is None  # the values agree; the structure does not
    text = report.text()
    assert "record_every differs (1 vs 5)" in text
    assert f"{S.TOPIC_SWARM} compared at the 9 iterations both recorded" in text  # 0, 5, ..., 40
    assert "(message)" not in text
    assert report.counts[S.TOPIC_SWARM] == (ITERATIONS + 1, 9)


@pytest.mark.parametrize("topics", [
    [S.TOPIC_SWARM, S.TOPIC_GBEST, S.TOPIC_METRICS, S.TOPIC_EVENTS, S.TOPIC_SUMMARY],
    None,  # every topic: the run, the Foxglove point clouds and scenes too
], ids=["compared topics", "every topic"])
def test_the_fast_decoder_reads_what_the_standard_protobuf_decoder_reads(runs, topics) -> None:
    from psoviz.formats.compare import flatten
    from psoviz.formats.mcap.reader import iter_records

    from mcap_reference import standard_records

    fast = [(r.topic, r.iteration, dict(flatten(r.data))) for r in iter_records(runs["base"], topics)]
    standard = [(t, i, dict(flatten(data))) for t, i, data in standard_records(runs["base"], topics)]
    assert [(t, i, list(d)) for t, i, d in fast] == [(t, i, list(d)) for t, i, d in standard]
    for (_, _, x), (_, _, y) in zip(fast, standard):
        for name in x:
            if isinstance(x[name], np.ndarray):
                assert x[name].dtype == y[name].dtype and np.array_equal(x[name], y[name], equal_nan=True), name
            else:
                assert type(x[name]) is type(y[name]) and (x[name] == y[name] or (x[name] != x[name] and y[name] != y[name])), name


# --- tolerances at their boundaries --------------------------------------------------------


@pytest.mark.parametrize(("rtol", "atol", "change", "equal"), [
    (1e-6, 0.0, lambda x: x * (1 + 0.9e-6), True),
    (1e-6, 0.0, lambda x: x * (1 + 1.1e-6), False),
    (0.0, 1e-6, lambda x: x + 0.9e-6, True),
    (0.0, 1e-6, lambda x: x + 1.1e-6, False),
    (DEFAULT_RTOL, DEFAULT_ATOL, lambda x: x * (1 + 0.9 * DEFAULT_RTOL), True),
    (DEFAULT_RTOL, DEFAULT_ATOL, lambda x: x * (1 + 1.1 * DEFAULT_RTOL) + np.copysign(DEFAULT_ATOL, x), False),
], ids=["just inside rtol", "just outside rtol", "just inside atol", "just outside atol",
        "just inside the defaults", "just outside the defaults"])
def test_tolerances_behave_as_documented_at_their_boundaries(runs, optimum, rtol, atol, change, equal) -> None:
    """|a - b| <= atol + rtol * max(|a|, |b|), in either order."""
    index = fastest(runs)
    path = nudged(runs, optimum, f"boundary_{rtol}_{atol}_{equal}", change, index)
    forward = diff_recordings(runs["base"], path, rtol=rtol, atol=atol)
    backward = diff_recordings(path, runs["base"], rtol=rtol, atol=atol)
    assert forward.equal is equal and backward.equal is equal, forward.text()
    if not equal:
        assert forward.first.iteration == AT and forward.first.particle == index[0]


def test_negative_tolerances_are_refused(runs) -> None:
    with pytest.raises(InputError, match="non-negative"):
        diff_recordings(runs["base"], runs["again"], rtol=-1.0)
    assert cli("--atol", "-1", runs["base"], runs["again"]).exit_code == 2


# --- errors: exit code 2 and one clear line -------------------------------------------------


def without_topic(source: Path, target: Path, topic: str) -> None:
    """A copy of an MCAP file without one channel (and its messages)."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with open(source, "rb") as f, open(target, "wb") as out:
        reader = make_reader(f)
        header, summary = reader.get_header(), reader.get_summary()
        writer = Writer(out)
        writer.start(profile=header.profile, library=header.library)
        schemas = {i: writer.register_schema(s.name, s.encoding, s.data) for i, s in summary.schemas.items()}
        channels = {i: writer.register_channel(c.topic, c.message_encoding, schemas[c.schema_id])
                    for i, c in summary.channels.items() if c.topic != topic}
        for _, channel, message in reader.iter_messages(log_time_order=False):
            if channel.id in channels:
                writer.add_message(channels[channel.id], message.log_time, message.data, message.publish_time, message.sequence)
        writer.finish()


def test_a_missing_channel_is_an_error_not_a_difference(tmp_path, runs) -> None:
    without_topic(runs["base"], tmp_path / "no_swarm.mcap", S.TOPIC_SWARM)
    result = cli(runs["base"], tmp_path / "no_swarm.mcap")
    assert result.exit_code == 2
    assert f"not a complete psoviz recording: it has no {S.TOPIC_SWARM} channel" in result.output


def test_a_truncated_file_is_an_error(tmp_path, runs) -> None:
    data = runs["base"].read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    result = cli(tmp_path / "cut.mcap", runs["base"])
    assert result.exit_code == 2 and "cut.mcap: truncated" in result.output


def test_a_file_that_is_not_mcap_is_an_error(tmp_path, runs) -> None:
    (tmp_path / "notes.mcap").write_text("not a recording\n")
    result = cli(runs["base"], tmp_path / "notes.mcap")
    assert result.exit_code == 2 and "notes.mcap: not an MCAP file" in result.output


def test_a_missing_file_is_an_error(tmp_path, runs) -> None:
    result = cli(runs["base"], tmp_path / "nowhere.mcap")
    assert result.exit_code == 2 and "nowhere.mcap: no such file" in result.output


def test_a_corrupt_chunk_is_an_error_found_while_streaming(tmp_path, runs) -> None:
    data = bytearray(runs["base"].read_bytes())
    middle = len(data) // 2
    data[middle : middle + 64] = bytes(64)  # inside a chunk: its CRC no longer matches
    (tmp_path / "corrupt.mcap").write_bytes(bytes(data))
    with pytest.raises(RecordingError, match="corrupt"):
        diff_recordings(runs["base"], tmp_path / "corrupt.mcap")
    assert cli(runs["base"], tmp_path / "corrupt.mcap").exit_code == 2


def test_an_mcap_of_another_tool_is_an_error(tmp_path, runs) -> None:
    from mcap.writer import Writer

    with open(tmp_path / "other.mcap", "wb") as out:
        writer = Writer(out)
        writer.start(profile="ros2", library="test")
        writer.finish()
    result = cli(runs["base"], tmp_path / "other.mcap")
    assert result.exit_code == 2 and "not a psoviz recording" in result.output


def test_an_mcap_and_an_rrd_cannot_be_compared(tmp_path, runs) -> None:
    result = cli(runs["base"], tmp_path / "run.rrd")
    assert result.exit_code == 2 and "two .mcap or two .rrd" in result.output


# --- the pytest helper ---------------------------------------------------------------------


def test_assert_recordings_match_fails_with_the_diff_report_as_its_message(runs, four_ulps) -> None:
    assert assert_recordings_match(runs["base"], runs["again"]).equal
    with pytest.raises(AssertionError) as failure:
        assert_recordings_match(runs["base"], four_ulps, rtol=0, atol=0, hint="regenerate: make it")
    message = str(failure.value)
    assert "first divergence: iteration 37, particle 12" in message and message.endswith("regenerate: make it")


# --- .rrd -----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def rrd_runs(tmp_path_factory: pytest.TempPathFactory, optimum: psoviz.Optimum) -> dict[str, Path]:
    from psoviz.formats.rrd.recorder import RerunRecorder

    folder = tmp_path_factory.mktemp("rrd")
    paths = {"base": folder / "base.rrd", "again": folder / "again.rrd", "seed1": folder / "seed1.rrd",
             "c1": folder / "c1.rrd"}
    for name, scenario in (("base", small_scenario()), ("again", small_scenario()), ("seed1", small_scenario(seed=1)),
                           ("c1", small_scenario(c1=1.6))):
        psoviz.plan(scenario, observers=[RerunRecorder(paths[name])], optimum=optimum)
    return paths


def test_identical_rrd_runs_compare_equal(rrd_runs) -> None:
    report = diff_recordings(rrd_runs["base"], rrd_runs["again"], rtol=0, atol=0)
    assert report.equal, report.text()
    assert report.kind == "rrd" and report.iterations_compared == ITERATIONS + 1
    assert cli(rrd_runs["base"], rrd_runs["again"]).exit_code == 0


def test_rrd_runs_with_different_seeds_differ_from_the_initial_swarm(rrd_runs) -> None:
    report = diff_recordings(rrd_runs["base"], rrd_runs["seed1"])
    assert not report.equal
    assert (report.first.iteration, report.first.topic, report.first.particle) == (0, R.SWARM_PATHS, 0)
    assert report.metadata["seed"] == (0, 1)
    assert "first divergence: iteration 0, particle 0, world/swarm/paths strips[1].x" in report.text()  # [0] is the start
    assert cli(rrd_runs["base"], rrd_runs["seed1"]).exit_code == 1


def test_rrd_runs_with_a_changed_c1_first_differ_at_iteration_2(rrd_runs) -> None:
    report = diff_recordings(rrd_runs["base"], rrd_runs["c1"])
    assert report.first.iteration == 2 and report.first.topic == R.SWARM_PATHS
    assert report.fields[f"{R.SWARM_VELOCITIES} Arrows2D:vectors"].first == 2


def test_an_rrd_that_is_not_a_recording_is_an_error(tmp_path, rrd_runs) -> None:
    (tmp_path / "junk.rrd").write_bytes(b"\x00" * 100)
    result = cli(rrd_runs["base"], tmp_path / "junk.rrd")
    assert result.exit_code == 2 and "junk.rrd: not a readable Rerun recording" in result.output


def test_an_rrd_of_another_application_is_an_error(tmp_path, rrd_runs) -> None:
    import rerun as rr

    recording = rr.RecordingStream("someone_else", recording_id="other")
    recording.save(tmp_path / "other.rrd")
    recording.set_time("frame", sequence=0)
    recording.log("points", rr.Points2D([[0.0, 0.0]]))
    recording.flush()
    recording.disconnect()
    result = cli(tmp_path / "other.rrd", rrd_runs["base"])
    assert result.exit_code == 2 and "other.rrd: a Rerun recording, but not a psoviz one" in result.output


def test_rrd_runs_with_different_record_every_are_compared_where_both_have_the_swarm(tmp_path, rrd_runs, optimum) -> None:
    from psoviz.formats.rrd.recorder import RerunRecorder

    psoviz.plan(small_scenario(), observers=[RerunRecorder(tmp_path / "every5.rrd", record_every=5)], optimum=optimum)
    report = diff_recordings(rrd_runs["base"], tmp_path / "every5.rrd")
    assert not report.equal and report.first is None, report.text()
    assert "record_every differs (1 vs 5)" in report.text()
    assert report.counts[R.SWARM_PATHS] == (ITERATIONS + 1, 9)
