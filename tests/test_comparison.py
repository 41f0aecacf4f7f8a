"""Comparison recordings: optimizers (or a parent and its fork) side by side in one .rrd.

Read back with Rerun's own reader and the mcap reader; the `rerun` CLI verifies the files.
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import datafusion  # noqa: F401  (reading .rrd back needs it; a missing one must fail, not skip)

import helpers
from helpers import SCENARIOS
import psoviz
from psoviz.cli import main
from psoviz.comparison import compare_optimizers, compare_recordings, summarize
from psoviz.cost import make_cost
from psoviz.errors import InputError
from psoviz.formats.mcap.reader import iter_records
from psoviz.formats.mcap.recorder import McapRecorder
from psoviz.formats.mcap.replay import replay
from psoviz.formats.mcap import schema as mcap_schema
from psoviz.formats.rrd import schema
from psoviz.formats.rrd.comparison import ComparisonRecorder, contender_name
from psoviz.formats.rrd.reader import recorded_iterations, scalar_series, swarm_paths
from psoviz.formats.rrd.recording_info import read_recording_info
from psoviz.planner import RunInfo, versions
from psoviz.reference import optimum_for
from test_record_rerun import rerun_cli

THREE = SCENARIOS / "three_obstacles.yaml"


def scene_of(scenario: psoviz.Scenario) -> RunInfo:
    return RunInfo(scenario=scenario, seed=scenario.pso.seed, optimum=optimum_for(scenario),
                   cost=make_cost(scenario), versions=versions())


def contender_entity(name: str, path: str) -> str:
    return f"{schema.contender_root(name)}/{path}"


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """Two runs of different lengths (seed 0: 12 iterations, seed 1: 8) in one comparison recording."""
    out = tmp_path_factory.mktemp("comparison") / "two.rrd"
    scenario = helpers.small_scenario(10, 12)
    scene = scene_of(scenario)
    results = {}
    with ComparisonRecorder(out, scene) as comparison:
        results["first"] = psoviz.plan(scenario, seed=0, observers=[comparison.contender("first")],
                                       optimum=scene.optimum)
        results["second"] = psoviz.plan(scenario.with_pso(iterations=8), seed=1,
                                        observers=[comparison.contender("second")], optimum=scene.optimum)
    return out, results


def test_each_contender_has_its_own_subtree_with_its_own_iterations(two_runs):
    path, results = two_runs
    for name, iterations in (("first", 12), ("second", 8)):
        assert recorded_iterations(path, contender_entity(name, schema.SWARM_PATHS)) == list(range(iterations + 1))
        costs = scalar_series(path, contender_entity(name, schema.metric_path("gbest_cost")))
        assert sorted(costs) == list(range(iterations + 1))
        assert costs[iterations] == results[name].cost  # float64, exactly the run's
        assert swarm_paths(path, iterations, contender_entity(name, schema.SWARM_PATHS)).shape == (10, 10, 2)


def test_the_shared_map_and_the_contenders_are_what_the_render_reads(two_runs):
    path, _ = two_runs
    info = read_recording_info(path)
    assert info.comparison is not None
    assert info.comparison.contenders == ("first", "second")  # recorded order: the colours' order
    assert (info.width, info.height) == (10.0, 10.0)
    assert f"/{schema.MAP_OBSTACLES}" in info.entities and f"/{schema.MAP_OPTIMUM}" in info.entities
    low, high = info.comparison.cost_range
    assert low <= min(r.cost for r in two_runs[1].values()) and high > low
    assert info.comparison.fork_iteration is None


@pytest.mark.slow
def test_rerun_verifies_a_comparison_recording(two_runs):
    done = rerun_cli("rrd", "verify", str(two_runs[0]))
    assert done.returncode == 0, done.stderr


def test_a_failed_comparison_leaves_no_file(tmp_path):
    out = tmp_path / "failed.rrd"
    scenario = helpers.small_scenario(5, 3)
    with pytest.raises(RuntimeError):
        with ComparisonRecorder(out, scene_of(scenario)) as comparison:
            psoviz.plan(scenario, observers=[comparison.contender("only")])
            raise RuntimeError("the second run failed")
    assert list(tmp_path.iterdir()) == []


def test_a_contender_name_is_one_entity_name_and_used_once(tmp_path):
    assert contender_name("pyswarms-global") == "pyswarms-global"
    assert contender_name("my run/2") == "my_run_2"
    scenario = helpers.small_scenario(5, 3)
    with ComparisonRecorder(tmp_path / "c.rrd", scene_of(scenario)) as comparison:
        comparison.contender("a")
        with pytest.raises(InputError, match="given twice"):
            comparison.contender("a")


# --- replaying a recorded run -------------------------------------------------------


def test_a_replayed_mcap_hands_observers_the_states_the_planner_handed_out(tmp_path):
    scenario = helpers.small_scenario(12, 25)
    planned: list = []
    result = psoviz.plan(scenario, observers=[McapRecorder(tmp_path / "run.mcap"), planned.append])
    replayed: list = []
    again = replay(tmp_path / "run.mcap", [replayed.append])
    assert [s.iteration for s in replayed] == [s.iteration for s in planned]
    for a, b in zip(planned, replayed):
        for name in ("positions", "velocities", "costs", "pbest_positions", "pbest_costs", "pbest_lengths",
                     "pbest_collision_free"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=f"{name} at {a.iteration}")
        np.testing.assert_array_equal(a.terms.collision_free, b.terms.collision_free)
        assert (a.gbest_index, a.rho, a.inertia, a.successes, a.failures, a.stall) == \
            (b.gbest_index, b.rho, b.inertia, b.successes, b.failures, b.stall)
        assert [str(e) for e in a.events] == [str(e) for e in b.events]
        assert [e.kind for e in a.events] == [e.kind for e in b.events]
        np.testing.assert_array_equal(a.subswarm, b.subswarm)  # the islands, from /psoviz/state
        assert a.refinements == b.refinements
    assert replayed[-1].stop_reason == planned[-1].stop_reason == "iteration limit"
    assert (again.path_length, again.iterations, again.collision_free) == \
        (result.path_length, result.iterations, result.collision_free)


# --- psoviz compare -------------------------------------------------------------------


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    result = CliRunner().invoke(main, ["compare", str(THREE), "--optimizers", "psoviz", "--seeds", "0-2",
                                       "--particles", "10", "--iterations", "15", "--out", str(out), "--json"])
    assert result.exit_code == 0, result.output
    return out, json.loads(result.stdout)


def test_compare_writes_one_rrd_for_the_first_seed_and_one_mcap_per_optimizer_and_seed(compared):
    out, report = compared
    assert sorted(p.name for p in out.iterdir()) == [
        "three_obstacles-compare.rrd", "three_obstacles-psoviz-seed0.mcap", "three_obstacles-psoviz-seed1.mcap",
        "three_obstacles-psoviz-seed2.mcap"]
    info = read_recording_info(out / "three_obstacles-compare.rrd")
    assert info.comparison.contenders == ("psoviz",)
    assert report["recording"] == str(out / "three_obstacles-compare.rrd")
    assert [r["seed"] for r in report["runs"]] == [0, 1, 2]


def test_the_json_summary_is_the_medians_of_the_recorded_runs(compared):
    out, report = compared
    summaries = []
    for seed in (0, 1, 2):
        found = [r.data for r in iter_records(out / f"three_obstacles-psoviz-seed{seed}.mcap",
                                               [mcap_schema.TOPIC_SUMMARY])]
        summaries.append(found[0])
    free = [s for s in summaries if s["collision_free"]]
    row = report["summary"][0]
    assert row["optimizer"] == "psoviz" and row["runs"] == 3
    assert row["collision_free"] == len(free)
    assert row["median_gap_percent"] == pytest.approx(statistics.median(s["gap_percent"] for s in free), abs=1e-12)
    firsts = [s["first_feasible_iteration"] for s in summaries if s["first_feasible_iteration"] >= 0]
    assert row["median_first_feasible_iteration"] == statistics.median(firsts)
    per_iteration = [r["seconds_per_iteration"] for r in report["runs"]]
    assert row["median_seconds_per_iteration"] == pytest.approx(statistics.median(per_iteration))


def test_the_table_shows_the_summary(tmp_path):
    result = CliRunner().invoke(main, ["compare", str(THREE), "--seeds", "0,1", "--particles", "8",
                                       "--iterations", "6", "--out", str(tmp_path), "-q"])
    assert result.exit_code == 0, result.output
    outcome = compare_optimizers(THREE, ["psoviz"], [0, 1], tmp_path / "again",
                                 overrides={"particles": 8, "iterations": 6})
    row = outcome.rows[0]
    line = next(line for line in result.stdout.splitlines() if line.startswith("psoviz"))
    assert f"{row['collision_free']}/2" in line
    assert f"{row['median_gap_percent']:.3f}" in line if row["median_gap_percent"] is not None else "n/a" in line


def test_compare_runs_are_the_runs_of_psoviz_run(tmp_path):
    """The same seed gives the same MCAP bytes, compared or run alone."""
    CliRunner().invoke(main, ["compare", str(THREE), "--seeds", "1", "--particles", "8", "--iterations", "5",
                              "--out", str(tmp_path / "c"), "-q"])
    CliRunner().invoke(main, ["run", str(THREE), "--seed", "1", "--particles", "8", "--iterations", "5",
                              "--out", str(tmp_path / "r"), "--no-rrd", "-q"])
    assert (tmp_path / "c" / "three_obstacles-psoviz-seed1.mcap").read_bytes() == \
        (tmp_path / "r" / "three_obstacles.mcap").read_bytes()


def test_summarize_counts_only_collision_free_runs_in_the_gap():
    class Fake:
        def __init__(self, free, gap, first):
            self.collision_free, self.gap_percent, self.first_feasible_iteration = free, gap, first
            self.path_length, self.seconds, self.iterations = 13.0, 1.0, 10

    from psoviz.comparison import ContenderRun

    runs = [ContenderRun("x", i, Fake(*args), None) for i, args in
            enumerate([(True, 1.0, 3), (True, 3.0, 5), (False, float("nan"), None)])]
    row = summarize(runs, ["x"])[0]
    assert (row["runs"], row["collision_free"], row["median_gap_percent"]) == (3, 2, 2.0)
    assert row["median_first_feasible_iteration"] == 4.0
    assert row["median_seconds_per_iteration"] == 0.1


@pytest.mark.parametrize("args, words", [
    (["--optimizers", "psoviz,nope"], "unknown optimizer 'nope'"),
    (["--optimizers", "psoviz,"], "--optimizers: expected names"),
    (["--optimizers", "psoviz,psoviz"], "given twice"),
    (["--seeds", "3-x"], "--seeds: expected a range"),
    (["--seeds", "-1"], "--seeds"),
    (["--seeds", "0,1,0"], "--seeds: seed 0 given twice"),
])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, args, words):
    result = CliRunner().invoke(main, ["compare", str(THREE), "--out", str(tmp_path / "out"), *args])
    assert result.exit_code == 2
    assert words in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


# --- a parent and its fork ------------------------------------------------------------


@pytest.fixture(scope="module")
def parent_and_fork(tmp_path_factory):
    """Two runs of one seed that differ from iteration 1 on (c2 changed)."""
    out = tmp_path_factory.mktemp("fork")
    scenario = helpers.small_scenario(10, 20)
    psoviz.plan(scenario, observers=[McapRecorder(out / "parent.mcap")])
    psoviz.plan(scenario.with_pso(c2=2.2), observers=[McapRecorder(out / "fork.mcap")])
    return out


def fork_rows(path: Path) -> dict[int, float]:
    """The fork line's rows: iteration -> value (its two values share one iteration)."""
    return scalar_series(path, schema.COMPARISON_FORK)


def test_diff_view_marks_the_first_divergence(parent_and_fork):
    out = parent_and_fork
    result = CliRunner().invoke(main, ["diff", str(out / "parent.mcap"), str(out / "fork.mcap"),
                                       "--view", str(out / "view.rrd"), "--json"])
    assert result.exit_code == 1, result.output  # they differ
    first = json.loads(result.stdout)["first_divergence"]["iteration"]
    assert first >= 1  # the same initial swarm: c2 acts from the first step on
    info = read_recording_info(out / "view.rrd")
    assert info.comparison.contenders == ("parent", "fork")
    assert info.comparison.fork_iteration == first
    assert list(fork_rows(out / "view.rrd")) == [first]  # the line stands at N
    for name in ("parent", "fork"):
        costs = scalar_series(out / "view.rrd", contender_entity(name, schema.metric_path("gbest_cost")))
        assert sorted(costs) == list(range(21))


def test_fork_at_marks_the_iteration_given(parent_and_fork, tmp_path):
    out = parent_and_fork
    compare_recordings(out / "parent.mcap", out / "fork.mcap", tmp_path / "at7.rrd", fork_at=7)
    assert read_recording_info(tmp_path / "at7.rrd").comparison.fork_iteration == 7
    assert list(fork_rows(tmp_path / "at7.rrd")) == [7]


def test_diff_view_needs_two_mcaps_and_an_rrd_to_write(parent_and_fork, tmp_path):
    out = parent_and_fork
    result = CliRunner().invoke(main, ["diff", str(out / "parent.mcap"), str(out / "fork.mcap"),
                                       "--view", str(tmp_path / "view.png")])
    assert result.exit_code == 2 and "--view: expected a .rrd" in result.stderr
    result = CliRunner().invoke(main, ["diff", str(out / "parent.mcap"), str(out / "fork.mcap"), "--fork-at", "3"])
    assert result.exit_code == 2 and "--fork-at needs --view" in result.stderr
    assert list(tmp_path.iterdir()) == []


# --- figures --------------------------------------------------------------------------


def test_a_comparison_renders_its_paths_costs_and_swarms(two_runs, tmp_path, renderer):
    from PIL import Image

    from psoviz.render import render

    written = render(two_runs[0], tmp_path, size=(640, 360))
    assert [p.name for p in written] == ["two-paths.png", "two-costs.png", "two-swarms.png"]
    for png in written:
        assert Image.open(png).size == (640, 360)
    colours = np.asarray(Image.open(tmp_path / "two-paths.png").convert("RGB")).reshape(-1, 3)
    for rgb in ((240, 80, 0), (120, 60, 200)):  # each contender's global best, in its colour
        assert (np.abs(colours.astype(int) - rgb).sum(axis=1) < 40).sum() > 100, rgb


def test_the_fork_line_stands_across_the_cost_plot(parent_and_fork, tmp_path, renderer):
    from PIL import Image

    from psoviz.render import render

    out = parent_and_fork
    compare_recordings(out / "parent.mcap", out / "fork.mcap", tmp_path / "fork-view.rrd", fork_at=10)
    (png,) = render(tmp_path / "fork-view.rrd", tmp_path, views=["costs"], size=(640, 360))
    pixels = np.asarray(Image.open(png).convert("RGB")).astype(int)
    red = np.abs(pixels - (220, 30, 30)).sum(axis=2) < 60
    column = red.sum(axis=0).argmax()
    assert red[:, column].sum() > 0.6 * pixels.shape[0]  # a vertical line, most of the plot's height
    assert 0.3 * pixels.shape[1] < column < 0.7 * pixels.shape[1]  # at iteration 10 of 0..20


def test_info_on_a_comparison_says_what_to_do_in_one_line(two_runs):
    result = CliRunner().invoke(main, ["info", str(two_runs[0])])
    assert result.exit_code == 2
    assert "a comparison of several runs" in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_ctrl_c_stops_the_comparison_with_whole_files_and_exit_130(tmp_path, monkeypatch):
    import psoviz.comparison as comparison

    def ctrl_c_at_3(state):
        if state.iteration == 3:
            raise KeyboardInterrupt

    planner = comparison.plan
    monkeypatch.setattr(comparison, "plan", lambda *a, observers, **k: planner(*a, observers=[*observers, ctrl_c_at_3],
                                                                              **k))
    result = CliRunner().invoke(main, ["compare", str(THREE), "--seeds", "0-2", "--particles", "8",
                                       "--iterations", "10", "--out", str(tmp_path), "-q"])
    assert result.exit_code == 130
    assert sorted(p.name for p in tmp_path.iterdir()) == ["three_obstacles-compare.rrd",
                                                          "three_obstacles-psoviz-seed0.mcap"]
    summary = next(iter_records(tmp_path / "three_obstacles-psoviz-seed0.mcap", [mcap_schema.TOPIC_SUMMARY])).data
    assert summary["stop_reason"] == "interrupted" and summary["iteration"] == 3
    assert recorded_iterations(tmp_path / "three_obstacles-compare.rrd",
                               contender_entity("psoviz", schema.SWARM_PATHS)) == [0, 1, 2, 3]


# --- several optimizers (psoviz.optimizers' registry) ----------------------------------------------
@pytest.fixture(scope="module")
def three_optimizers(tmp_path_factory):
    import pyswarms  # noqa: F401  (in the test extra: a missing one must fail, not skip)

    out = tmp_path_factory.mktemp("optimizers")
    result = CliRunner().invoke(main, ["compare", str(THREE), "--optimizers", "psoviz,paper,pyswarms-global",
                                       "--seeds", "0,1", "--particles", "10", "--iterations", "12", "--out", str(out),
                                       "--json", "-q"])
    assert result.exit_code == 0, result.output
    return out, json.loads(result.stdout)


def test_each_optimizer_has_its_subtree_and_its_mcaps(three_optimizers):
    out, report = three_optimizers
    rrd = out / "three_obstacles-compare.rrd"
    assert read_recording_info(rrd).comparison.contenders == ("psoviz", "paper", "pyswarms-global")
    for name in ("psoviz", "paper", "pyswarms-global"):
        assert recorded_iterations(rrd, contender_entity(name, schema.SWARM_PATHS)) == list(range(13))
        for seed in (0, 1):
            run = next(iter_records(out / f"three_obstacles-{name}-seed{seed}.mcap", [mcap_schema.TOPIC_RUN])).data
            assert (run["optimizer"], run["seed"]) == (name, seed)
    assert [row["optimizer"] for row in report["summary"]] == ["psoviz", "paper", "pyswarms-global"]


def test_each_row_is_the_medians_of_its_optimizers_runs(three_optimizers):
    out, report = three_optimizers
    for row in report["summary"]:
        summaries = [next(iter_records(out / f"three_obstacles-{row['optimizer']}-seed{seed}.mcap",
                                       [mcap_schema.TOPIC_SUMMARY])).data for seed in (0, 1)]
        free = [s for s in summaries if s["collision_free"]]
        assert row["collision_free"] == len(free)
        gaps = [s["gap_percent"] for s in free]
        assert row["median_gap_percent"] == (pytest.approx(statistics.median(gaps), abs=1e-12) if gaps else None)


def test_an_optimizer_whose_extra_is_missing_is_one_line_exit_2(tmp_path, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "pyswarms" else real(name, *a))
    result = CliRunner().invoke(main, ["compare", str(THREE), "--optimizers", "psoviz,pyswarms-local",
                                       "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert "pip install 'psoviz[pyswarms]'" in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_a_resumed_fork_is_marked_where_it_was_resumed_and_only_beside_its_parent(parent_and_fork, tmp_path):
    from psoviz.comparison import fork_point
    from psoviz.resumption import resume_run

    out = parent_and_fork
    fork = resume_run(out / "parent.mcap", 5, changes={"c2": 2.5}, out_dir=tmp_path, rrd=False).recordings[0]
    assert fork_point(out / "parent.mcap", fork) == (5, 'resumed at 5 with {"c2": 2.5}')
    # Beside a run it was not resumed from, its lineage says nothing: the first divergence does.
    at, why = fork_point(out / "fork.mcap", fork)
    assert why.startswith("first divergence") and at is not None
