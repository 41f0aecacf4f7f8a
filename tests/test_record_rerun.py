"""The Rerun recorder, read back with Rerun's own reader and checked with the `rerun` CLI."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import datafusion  # noqa: F401  (reading .rrd back needs it; a missing one must fail, not skip)
import rerun  # noqa: F401

import helpers
from helpers import ROOT
import psoviz
from psoviz.cost import make_cost
from psoviz.errors import InputError, RecordingError
from psoviz.formats.rrd import schema
from psoviz.formats.rrd.recorder import RerunRecorder, cost_height, recording_id
from psoviz.formats.rrd.reader import (
    gbest_cost_series,
    recorded_iterations,
    rrd_info,
    rrd_scenario,
    run_status,
    scalar_series,
    swarm_paths,
)

RERUN_CLI = Path(sys.executable).with_name("rerun")
# Rerun 0.41 has no variable that turns analytics off except CI (re_analytics checks `CI`);
# RERUN_TELEMETRY_ENABLED only concerns OpenTelemetry tracing. Set both for the CLI we start.
CLI_ENV = {**os.environ, "CI": "1", "RERUN_TELEMETRY_ENABLED": "false", "RUST_LOG": "error"}


def small_scenario(**changes):
    return helpers.small_scenario(**{"particles": 20, "iterations": 30, **changes})


def record(path: Path, scenario=None, **options):
    """Run and record; return the result and every state the planner produced."""
    states: list = []
    result = psoviz.plan(scenario or small_scenario(), observers=[RerunRecorder(path, **options), states.append])
    return result, states


def rerun_cli(*args: str) -> subprocess.CompletedProcess:
    command = [str(RERUN_CLI)] if RERUN_CLI.exists() else [sys.executable, "-m", "rerun_cli"]
    return subprocess.run([*command, *args], capture_output=True, text=True, env=CLI_ENV, timeout=60)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("rrd") / "run.rrd"
    result, states = record(path)
    return path, result, states


def test_a_recording_holds_every_iteration_with_every_particle(recorded):
    path, result, states = recorded
    info = rrd_info(path)
    assert info["iterations"] == result.iterations == 30
    assert info["iterations_recorded"] == len(states) == 31
    assert recorded_iterations(path) == list(range(31))
    assert info["particles"] == 20
    for iteration in (0, 17, 30):
        assert swarm_paths(path, iteration).shape == (20, 10, 2)
    assert info["entities"][schema.SWARM_PATHS]["rows"] == 31
    assert info["entities"][schema.metric_path("gbest_cost")]["rows"] == 31


def test_rrd_info_names_the_run_and_its_final_global_best(recorded):
    path, result, _ = recorded
    info = rrd_info(path)
    assert info["scenario"] == "three_obstacles"
    assert info["seed"] == 0
    assert info["status"] == schema.STATUS_COMPLETE and info["complete"] is True
    assert info["stop_reason"] == result.stop_reason
    assert info["gbest_cost"] == result.cost
    assert info["gbest_length"] == pytest.approx(result.final_state.gbest_length, abs=0)
    assert info["optimal_length"] == result.optimal_length
    assert info["bytes"] == path.stat().st_size > 0
    assert {schema.RUN_SCENARIO, schema.RUN_STATUS, schema.WORLD_3D, schema.SCENE_OBSTACLES} <= set(info["entities"])


def test_the_gbest_cost_series_equals_the_run_exactly(recorded):
    path, _, states = recorded
    assert gbest_cost_series(path) == {s.iteration: s.gbest_cost for s in states}
    assert scalar_series(path, "median_cost") == {s.iteration: s.metrics["median_cost"] for s in states}


def test_particle_paths_match_the_run_within_float32_precision(recorded):
    path, result, states = recorded
    cost = make_cost(result.scenario)
    for state in (states[0], states[11], states[-1]):
        expected = cost.paths(state.positions)
        np.testing.assert_allclose(swarm_paths(path, state.iteration), expected, rtol=1e-6, atol=1e-6)
    # instance i is particle i in every row: the pbest of the leading particle is the gbest
    last = states[-1]
    pbest = swarm_paths(path, last.iteration, schema.SWARM_PBEST)
    np.testing.assert_allclose(pbest[last.gbest_index], cost.paths(last.gbest_position[None])[0], atol=1e-6)


def test_rerun_rrd_verify_accepts_the_file(recorded):
    path, _, _ = recorded
    done = rerun_cli("rrd", "verify", str(path))
    assert done.returncode == 0, done.stderr


def test_the_scenario_travels_in_the_recording(recorded):
    path, result, _ = recorded
    assert rrd_scenario(path) == result.scenario.to_dict()


def test_record_every_keeps_the_first_and_the_last_iteration(tmp_path):
    path = tmp_path / "thin.rrd"
    result, states = record(path, record_every=7)
    assert result.iterations == 30
    assert recorded_iterations(path) == [0, 7, 14, 21, 28, 30]
    info = rrd_info(path)
    assert info["iterations_recorded"] == 6 and info["record_every"] == 7
    # the time series and the global best stay at full resolution
    assert gbest_cost_series(path) == {s.iteration: s.gbest_cost for s in states}


def test_a_swarm_too_big_for_a_block_is_sent_one_iteration_at_a_time(tmp_path, monkeypatch):
    from psoviz.formats.rrd import recorder as rerun_sink

    monkeypatch.setattr(rerun_sink, "SWARM_BLOCK_BYTES", 1)  # every snapshot is over budget
    path = tmp_path / "huge.rrd"
    result, states = record(path, small_scenario(iterations=6))
    assert recorded_iterations(path) == list(range(7))
    cost = make_cost(result.scenario)
    np.testing.assert_allclose(swarm_paths(path, 4), cost.paths(states[4].positions), rtol=1e-6, atol=1e-6)
    assert gbest_cost_series(path) == {s.iteration: s.gbest_cost for s in states}


def test_a_failed_run_leaves_no_file(tmp_path):
    path = tmp_path / "failed.rrd"

    def explode(state):
        if state.iteration == 3:
            raise ValueError("boom")

    with pytest.raises(RecordingError, match="boom"):
        psoviz.plan(small_scenario(), observers=[RerunRecorder(path), explode])
    assert list(tmp_path.iterdir()) == []


def test_a_file_cut_off_by_a_killed_process_can_still_be_inspected_and_rendered(tmp_path):
    # What a SIGKILL leaves: the temporary file of an open stream, written so far, with no footer.
    from psoviz.formats.rrd.recording_info import read_recording_info

    class CopyMidRun:
        def __init__(self, recorder):
            self.recorder = recorder

        def open(self, run):
            pass

        def write(self, state):
            if state.iteration == 10:
                self.recorder.flush()
                (tmp_path / "killed.rrd").write_bytes(self.recorder.partial_path.read_bytes())

        def close(self, result):
            pass

    recorder = RerunRecorder(tmp_path / "run.rrd")
    psoviz.plan(small_scenario(), observers=[recorder, CopyMidRun(recorder)])
    info = read_recording_info(tmp_path / "killed.rrd")
    assert info.first_iteration == 0 and 0 < info.last_iteration <= 10
    assert rrd_info(tmp_path / "killed.rrd")["status"] == schema.STATUS_INCOMPLETE


def test_an_interrupted_run_leaves_a_readable_file_marked_interrupted(tmp_path):
    path = tmp_path / "stopped.rrd"
    states: list = []

    def ctrl_c(state):
        states.append(state)
        if state.iteration == 4:
            raise KeyboardInterrupt

    result = psoviz.plan(small_scenario(), observers=[RerunRecorder(path, record_every=3), ctrl_c])
    assert result.stop_reason == "interrupted"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["stopped.rrd"]
    info = rrd_info(path)
    assert info["status"] == schema.STATUS_INTERRUPTED and info["complete"] is False
    assert info["iterations"] == 4
    assert recorded_iterations(path) == [0, 3, 4]  # the final state is always recorded
    assert gbest_cost_series(path) == {s.iteration: s.gbest_cost for s in states}
    assert rerun_cli("rrd", "verify", str(path)).returncode == 0


def test_the_status_is_incomplete_until_the_run_closes(tmp_path):
    path = tmp_path / "live.rrd"
    recorder = RerunRecorder(path)
    seen = {}

    def peek(state):
        if state.iteration == 2:
            recorder.flush()
            seen["status"] = run_status(recorder.partial_path)["status"]
            seen["final_exists"] = path.exists()

    psoviz.plan(small_scenario(iterations=5), observers=[recorder, peek])
    assert seen == {"status": schema.STATUS_INCOMPLETE, "final_exists": False}
    assert run_status(path)["status"] == schema.STATUS_COMPLETE


def test_the_same_seed_twice_gives_recordings_rerun_compare_calls_equal(tmp_path):
    first, second, other = tmp_path / "a.rrd", tmp_path / "b.rrd", tmp_path / "c.rrd"
    record(first)
    record(second)
    psoviz.plan(small_scenario(), seed=1, observers=[RerunRecorder(other)])
    assert rerun_cli("rrd", "compare", str(first), str(second)).returncode == 0
    assert rerun_cli("rrd", "compare", str(first), str(other)).returncode != 0
    assert rrd_info(first)["recording_id"] == rrd_info(second)["recording_id"] != rrd_info(other)["recording_id"]


def test_an_unwritable_directory_raises_a_recording_error_naming_the_path(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):  # root ignores permissions
            target = Path("/proc/run.rrd")
        else:
            target = locked / "run.rrd"
        with pytest.raises(RecordingError, match=re.escape(f"cannot write recording {target}")):
            psoviz.plan(small_scenario(), observers=[RerunRecorder(target)])
    finally:
        locked.chmod(0o700)
    with pytest.raises(RecordingError, match="does not exist"):
        psoviz.plan(small_scenario(), observers=[RerunRecorder(tmp_path / "missing" / "run.rrd")])
    assert str(RecordingError("x")).count("\n") == 0


@pytest.mark.parametrize(
    "content, reason",
    [
        (b"", "too small"),
        (b"not a recording at all, just some text that is long enough\n" * 4, "not a readable"),
        (None, "no such file"),
    ],
)
def test_a_corrupt_or_foreign_file_raises_a_one_line_recording_error(tmp_path, content, reason):
    path = tmp_path / "bad.rrd"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(RecordingError, match=reason) as caught:
        rrd_info(path)
    assert "\n" not in str(caught.value) and str(path) in str(caught.value)


def test_a_truncated_recording_raises_a_recording_error(recorded, tmp_path):
    path, _, _ = recorded
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(RecordingError, match=r"cut\.rrd: is damaged: cut short"):
        rrd_info(cut)


def test_close_is_idempotent_and_a_recorder_needs_a_destination(tmp_path):
    recorder = RerunRecorder(tmp_path / "never.rrd")
    recorder.close(None)
    recorder.close(None)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(InputError):
        RerunRecorder(None)
    with pytest.raises(InputError, match="record_every"):
        RerunRecorder(tmp_path / "x.rrd", record_every=0)


def test_recording_ids_depend_on_scenario_and_seed_only():
    s = small_scenario()
    assert recording_id(s, 0) == recording_id(small_scenario(), 0)
    assert recording_id(s, 0) != recording_id(s, 1)
    assert recording_id(s, 0) != recording_id(s.with_pso(particles=21), 0)


def test_the_swarm_sinks_onto_the_floor_as_its_cost_nears_the_optimum():
    optimum, extent = 10.0, 20.0
    heights = cost_height(np.array([10.0, 10.1, 11.0, 1010.0, 1e9, 5.0]), optimum, extent)
    assert heights[0] == 0.0 and heights[-1] == 0.0  # at (or below) the optimum: on the floor
    assert np.all(np.diff(heights[:5]) > 0)
    assert heights[1] == pytest.approx(extent / 20 * np.log1p(1.0))
    assert heights.max() <= extent / 2


def test_importing_psoviz_does_not_import_rerun():
    code = "import sys, psoviz, psoviz.formats.rrd.recorder, psoviz.formats.rrd.reader; print('rerun' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=CLI_ENV, timeout=60)
    assert done.stdout.strip() == "False", done.stderr


def test_a_cells_mode_run_records_the_driven_polylines(tmp_path):
    path = tmp_path / "cells.rrd"
    result, states = record(path, small_scenario(mode="cells", iterations=5))
    cost = make_cost(result.scenario)
    expected = cost.paths(states[-1].positions)
    np.testing.assert_allclose(swarm_paths(path, 5), expected, atol=1e-5)
    assert rrd_info(path)["complete"] is True


def test_an_unreachable_goal_is_recorded_without_an_optimum(tmp_path):
    path = tmp_path / "enclosed.rrd"
    scenario = psoviz.load_scenario(ROOT / "tests" / "data" / "enclosed.yaml").with_pso(particles=10, iterations=3)
    record(path, scenario)
    info = rrd_info(path)
    assert info["optimal_length"] is None and info["complete"] is True
    assert schema.MAP_OPTIMUM not in info["entities"]


def test_a_process_that_dies_leaves_a_partial_file_readable_and_marked_incomplete(tmp_path):
    target = tmp_path / "crash.rrd"
    code = f"""
import os, sys
sys.path.insert(0, {str(ROOT)!r})
import psoviz
from psoviz.formats.rrd.recorder import RerunRecorder
s = psoviz.load_scenario({str(ROOT / "scenarios" / "three_obstacles.yaml")!r}).with_pso(particles=10, iterations=100)
def die(state):
    if state.iteration == 70:
        os._exit(1)
psoviz.plan(s, observers=[RerunRecorder({str(target)!r}, block=32), die])
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=CLI_ENV, timeout=60)
    assert done.returncode == 1, done.stderr
    assert not target.exists()
    (partial,) = tmp_path.glob("crash.rrd.*.partial")
    info = rrd_info(partial)
    assert info["status"] == schema.STATUS_INCOMPLETE and info["complete"] is False
    assert info["scenario"] == "three_obstacles" and info["particles"] == 10
    # whole blocks sent before the process died (the last may still have been in flight)
    assert info["iterations_recorded"] in (32, 64)


def test_rrd_info_describes_a_foreign_recording_without_failing(tmp_path):
    import rerun as rr

    path = tmp_path / "foreign.rrd"
    rec = rr.RecordingStream("someone_else", recording_id="x", send_properties=False)
    rec.set_sinks(rr.FileSink(str(path)))
    rec.log("points", rr.Points2D([[0, 0], [1, 1]]), static=True)
    rec.flush()
    rec.disconnect()
    info = rrd_info(path)
    assert info["psoviz"] is False and info["status"] is None and info["iterations_recorded"] == 0
    assert info["application_id"] == "someone_else" and "points" in info["entities"]


@pytest.mark.parametrize("particles", [1, 7, 300])
def test_the_particle_annotation_context_is_what_annotation_infos_give(particles):
    import rerun as rr

    from psoviz.formats.rrd.scene import _particle_colors, _particle_context

    colors = _particle_colors(particles)
    expected = rr.AnnotationContext(
        [rr.AnnotationInfo(id=i, label=f"particle {i}", color=colors[i].tolist()) for i in range(particles)])
    assert _particle_context(particles).context.as_arrow_array().equals(expected.context.as_arrow_array())
