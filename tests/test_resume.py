"""psoviz resume: a recorded run continued from any iteration is the same run; with --set it forks there."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import psoviz
from helpers import ROOT, small_scenario
from psoviz.cli import main
from psoviz.formats import diff_recordings
from psoviz.formats.mcap import schema as S
from psoviz.formats.mcap.reader import open_mcap
from psoviz.formats.mcap.recorder import McapRecorder
from psoviz.errors import RecordingError
from psoviz.resumption import FIXED_SETTINGS, MID_RUN_SETTINGS, resume_run
from psoviz.validation import pso_keys

PARTICLES, ITERATIONS = 24, 60
MERGE = 24  # merge_fraction 0.4 of 60 iterations: the sub-swarms join at iteration 24


def _record(path: Path, record_every: int = 1, observers: tuple = ()) -> psoviz.Result:
    scenario = small_scenario(PARTICLES, ITERATIONS)
    assert scenario.pso.merge_iteration == MERGE
    return psoviz.plan(scenario, observers=[McapRecorder(path, record_every=record_every), *observers])


@pytest.fixture(scope="module")
def parents(tmp_path_factory: pytest.TempPathFactory) -> dict[int, Path]:
    """The same run recorded whole and with --record-every 5."""
    folder = tmp_path_factory.mktemp("parents")
    found = {}
    for every in (1, 5):
        found[every] = folder / f"every{every}" / "three_obstacles.mcap"
        found[every].parent.mkdir()
        _record(found[every], every)
    return found


def _same_run(a: Path, b: Path) -> None:
    report = diff_recordings(a, b, rtol=0, atol=0, strict=True)
    assert report.equal, report.text()
    assert report.messages_identical == report.messages_compared  # byte for byte, every message


@pytest.mark.parametrize("at", [1, MERGE, ITERATIONS - 1, ITERATIONS], ids=["early", "at the merge", "near the end", "last"])
def test_resumed_unchanged_at_any_iteration_it_is_the_same_run(parents, tmp_path, at) -> None:
    outcome = resume_run(parents[1], at, out_dir=tmp_path, rrd=False)
    assert outcome.recordings == [tmp_path / f"three_obstacles-at{at}.mcap"]
    _same_run(parents[1], outcome.recordings[0])


@pytest.mark.parametrize("at", [0, 7, MERGE, 58])
def test_with_record_every_5_an_iteration_between_recorded_ones_is_replayed_from_the_one_before(parents, tmp_path, at):
    outcome = resume_run(parents[5], at, out_dir=tmp_path, rrd=False)
    _same_run(parents[5], outcome.recordings[0])
    restored = at - at % 5
    assert f"from the state recorded at {restored}" in outcome.notes[0]
    assert (f"iterations {restored + 1} to {at} replayed" in outcome.notes[0]) == (restored < at)


def test_a_fork_with_another_c2_differs_first_after_the_iteration_it_resumed_at(parents, tmp_path) -> None:
    parent_bytes = parents[1].read_bytes()
    outcome = resume_run(parents[1], MERGE, changes={"c2": 2.0}, out_dir=tmp_path, rrd=False)
    fork = outcome.recordings[0]
    assert fork.name.startswith(f"three_obstacles-at{MERGE}-") and len(fork.stem.rsplit("-", 1)[1]) == 8
    report = diff_recordings(parents[1], fork)
    assert not report.equal and report.first.iteration == MERGE + 1, report.text()
    assert report.metadata["scenario.pso.c2"] == (1.49445, 2.0)
    assert f"{fork.name} resumed {parents[1].name} (the other file) at iteration {MERGE}, with {{\"c2\": 2.0}}" in report.text()
    with open_mcap(fork) as recording:
        lineage = recording.metadata(S.MCAP_RESUME_METADATA)
    history = json.loads(lineage.pop("history"))
    assert lineage == {
        "parent": os.path.relpath(parents[1], tmp_path), "parent_file": "three_obstacles.mcap",
        "parent_scenario": "three_obstacles", "parent_seed": "0", "iteration": str(MERGE),
        "restored_from": str(MERGE), "changes": '{"c2": 2.0}', "forked": "true",
    }
    # Iterations 1..MERGE were made with the parent's settings: what a resume of the fork replays them with.
    assert history == [[MERGE, dataclasses.asdict(small_scenario(PARTICLES, ITERATIONS).pso)]]
    assert parents[1].read_bytes() == parent_bytes


def test_the_python_api_returns_the_result_plan_gave(parents) -> None:
    original = psoviz.plan(small_scenario(PARTICLES, ITERATIONS))
    resumed = psoviz.resume(parents[1], at=30)
    assert np.array_equal(resumed.path, original.path) and resumed.cost == original.cost
    assert (resumed.iterations, resumed.stop_reason, resumed.first_feasible_iteration) == (
        original.iterations, original.stop_reason, original.first_feasible_iteration)
    forked = psoviz.resume(parents[1], at=30, iterations=80, inertia={"start": 0.9, "end": 0.2})
    assert forked.iterations == 80 and forked.final_state.inertia == pytest.approx(0.2)


def test_every_pso_setting_either_changes_mid_run_or_says_why_it_cannot() -> None:
    keys = set(pso_keys(dataclasses.fields(psoviz.PSOSettings)))
    assert keys == set(MID_RUN_SETTINGS) | set(FIXED_SETTINGS), "a new setting: say whether it may change mid-run"
    assert not set(MID_RUN_SETTINGS) & set(FIXED_SETTINGS)


# A value other than the default for each setting that may change mid-run, spelled as in a file.
MID_RUN_VALUES = {"iterations": 70, "inertia": {"start": 0.8, "end": 0.3}, "c1": 1.7, "c2": 2.0, "gcpso": False,
                  "rho": 0.3, "success_threshold": 3, "failure_threshold": 2, "velocity_clamp": 0.1,
                  "epsilon": 0.5, "patience": 5, "merge_fraction": 0.2, "merge_share": False,
                  "restart_every": 3, "refine_every": 1}


@pytest.fixture(scope="module")
def original() -> list[psoviz.SwarmState]:
    """Every state of the parents' run."""
    states: list[psoviz.SwarmState] = []
    psoviz.plan(small_scenario(PARTICLES, ITERATIONS), observers=[states.append])
    return states


@pytest.mark.parametrize("key", MID_RUN_SETTINGS)
def test_each_setting_that_may_change_mid_run_forks_the_run(parents, original, key) -> None:
    assert set(MID_RUN_VALUES) == set(MID_RUN_SETTINGS)
    at = 10
    seen: list[psoviz.SwarmState] = []
    result = psoviz.resume(parents[1], at=at, observers=[seen.append], **{key: MID_RUN_VALUES[key]})
    assert result.scenario.pso == small_scenario(PARTICLES, ITERATIONS).with_pso(**{key: MID_RUN_VALUES[key]}).pso
    assert all(np.array_equal(a.positions, b.positions) for a, b in zip(seen[: at + 1], original[: at + 1]))
    differs = [a.iteration for a, b in zip(seen, original)
               if not (np.array_equal(a.positions, b.positions) and a.rho == b.rho and a.inertia == b.inertia
                       and a.stall == b.stall and len(a.events) == len(b.events))]
    # This run's global best never improves twice in a row: s_c (success_threshold) never comes into play;
    # its refinement (refine_every) leaves no island colliding after iteration 10: none restarts
    # (restart_every), whatever the value; tests/test_swarm_search.py pins the restarts.
    assert differs or len(seen) != len(original) or key in ("success_threshold", "restart_every"), \
        f"{key} changed nothing"
    assert min(differs or [len(original)]) >= at


def test_changing_rho_restarts_the_gcpso_radius_at_the_iteration_resumed(parents) -> None:
    seen: list[psoviz.SwarmState] = []
    psoviz.resume(parents[1], at=10, observers=[seen.append], rho=0.3)
    assert seen[10].rho == 0.3 * 10  # three_obstacles is 10 x 10, no clearance


def test_an_interrupted_recording_resumes_from_its_last_iteration_into_the_whole_run(parents, tmp_path) -> None:
    def stop_at_30(state: psoviz.SwarmState) -> None:
        if state.iteration == 30:
            raise KeyboardInterrupt

    interrupted = tmp_path / "cut" / "three_obstacles.mcap"
    interrupted.parent.mkdir()
    assert _record(interrupted, 5, observers=(stop_at_30,)).interrupted
    with pytest.raises(psoviz.InputError, match="iterations 0 to 30 \\(an interrupted recording"):
        resume_run(interrupted, 31, out_dir=tmp_path)
    outcome = resume_run(interrupted, 30, out_dir=tmp_path, rrd=False)
    _same_run(parents[5], outcome.recordings[0])


def _cli(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(main, ["resume", *args])
    return result.exit_code, result.output


def test_the_command_resumes_and_diff_finds_no_difference(parents, tmp_path) -> None:
    code, output = _cli(str(parents[1]), "--at", "12", "--out", str(tmp_path), "--no-rrd", "--json")
    assert code == 0, output
    data = json.loads(output.splitlines()[-1])
    assert data["recordings"] == [str(tmp_path / "three_obstacles-at12.mcap")]
    same = CliRunner().invoke(main, ["diff", str(parents[1]), data["recordings"][0]])
    assert same.exit_code == 0, same.output
    code, output = _cli(str(parents[1]), "--at", "12", "--set", "pso.c2=2.0", "--out", str(tmp_path), "-q")
    fork = next(tmp_path.glob("three_obstacles-at12-*.mcap"))
    differs = CliRunner().invoke(main, ["diff", str(parents[1]), str(fork)])
    assert (code, differs.exit_code) == (0, 1) and "first divergence: iteration 13," in differs.output


def _without_state(source: Path, target: Path) -> None:
    """``source`` rewritten without its /psoviz/state channel: a recording of an older psoviz."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with open(source, "rb") as f, open(target, "wb") as out:
        reader = make_reader(f)
        writer = Writer(out)
        writer.start(profile=S.MCAP_PROFILE, library=S.MCAP_LIBRARY)
        schemas, channels = {}, {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.topic == S.TOPIC_STATE:
                continue
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(channel.topic, channel.message_encoding,
                                                               schemas[schema.id])
            writer.add_message(channels[channel.id], message.log_time, message.data, message.publish_time)
        for record in reader.iter_metadata():
            writer.add_metadata(record.name, record.metadata)
        writer.finish()


def _damaged(source: Path, target: Path) -> None:
    data = bytearray(source.read_bytes())
    data[len(data) // 2] ^= 0xFF  # inside a chunk in the middle: its CRC no longer matches
    target.write_bytes(bytes(data))


@pytest.mark.parametrize("case, message", [
    ("at 61", "three_obstacles.mcap: --at: iteration 61 is not in the recording, which holds iterations 0 to 60"),
    ("particles", "three_obstacles.mcap: pso.particles cannot change mid-run: the swarm's size is the recorded state's"),
    ("mode", "three_obstacles.mcap: pso.mode cannot change mid-run: the cost model judged every recorded cost"),
    ("seed", "pso.seed cannot change mid-run: the seed made the initial swarm; the generator's state is restored"),
    ("unknown", "three_obstacles.mcap: pso.c22: unknown key (did you mean 'c2'?)"),
    ("robot", "--set 'robot.clearance': resume changes PSO settings only (pso.KEY=VALUE)"),
    ("too few iterations", "pso.iterations: expected at least 40, the iteration resumed at, got 30"),
    ("no state", "old.mcap: the recording has no /psoviz/state channel (the optimizer's state), so it cannot be resumed"),
    ("not mcap", "notes.mcap: not an MCAP file"),
    ("rrd", "run.rrd: psoviz resume reads a run's .mcap recording"),
    ("truncated", "cut.mcap: truncated or unfinished MCAP file"),
    ("damaged", "damaged.mcap: the file is damaged"),
])
def test_refused_in_one_line_with_exit_2_and_nothing_written(parents, tmp_path, case, message) -> None:
    parent = parents[1]
    args = {
        "at 61": [str(parent), "--at", "61"],
        "particles": [str(parent), "--at", "5", "--set", "pso.particles=10"],
        "mode": [str(parent), "--at", "5", "--set", "pso.mode=cells"],
        "seed": [str(parent), "--at", "5", "--set", "pso.seed=3"],
        "unknown": [str(parent), "--at", "5", "--set", "pso.c22=3"],
        "robot": [str(parent), "--at", "5", "--set", "robot.clearance=0.1"],
        "too few iterations": [str(parent), "--at", "40", "--iterations", "30"],
    }.get(case)
    if args is None:
        target = tmp_path / {"no state": "old.mcap", "not mcap": "notes.mcap", "rrd": "run.rrd",
                             "truncated": "cut.mcap", "damaged": "damaged.mcap"}[case]
        if case == "no state":
            _without_state(parent, target)
        elif case == "truncated":
            target.write_bytes(parent.read_bytes()[:5000])
        elif case == "damaged":
            _damaged(parent, target)
        else:
            target.write_text("not a recording\n")
        args = [str(target), "--at", "55"]
    out = tmp_path / "out"
    code, output = _cli(*args, "--out", str(out), "-q")
    assert code == 2 and message in output and len(output.strip().splitlines()) == 1, output
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.slow
def test_the_resumed_rerun_recording_is_the_parent_s_too(tmp_path) -> None:
    from psoviz.formats.rrd.recorder import RerunRecorder

    parent = tmp_path / "parent" / "three_obstacles.mcap"
    parent.parent.mkdir()
    _record(parent, 5, observers=(RerunRecorder(parent.with_suffix(".rrd"), record_every=5),))
    outcome = resume_run(parent, 32, out_dir=tmp_path)
    rrd = next(p for p in outcome.recordings if p.suffix == ".rrd")
    report = diff_recordings(parent.with_suffix(".rrd"), rrd)
    assert report.equal, report.text()


def test_a_loop_recorded_by_the_user_is_refused_naming_its_optimizer(tmp_path: Path) -> None:
    # psoviz cannot make a user's own loop step again, so it cannot continue one.
    scenario = small_scenario(4, 3)
    with psoviz.Recording(scenario, tmp_path / "mine", rrd=False) as recording:
        positions = np.full((4, scenario.pso.waypoints, 2), 2.0)
        for iteration in range(3):
            recording.log(iteration=iteration, positions=positions + 0.1 * iteration)
    with pytest.raises(RecordingError, match="recorded by optimizer 'own-loop', which psoviz cannot continue"):
        psoviz.resume(tmp_path / "mine.mcap", at=1)


@pytest.mark.parametrize("optimizer", ["paper", "pyswarms-global", "pyswarms-local"])
def test_a_run_resumes_with_the_optimizer_that_recorded_it(tmp_path: Path, optimizer: str) -> None:
    # The paper's optimizer runs one swarm whatever the scenario's subswarms say: continued by
    # psoviz's own step, the resumed run would split into islands and differ; pyswarms' steps
    # draw from the run's generator too, so they continue bit for bit.
    from psoviz.formats import build_recorders

    scenario = small_scenario(12, 20, subswarms=3)
    parent = psoviz.plan(scenario, optimizer=optimizer, observers=build_recorders(tmp_path, "parent", rrd=False))
    resumed = psoviz.resume(tmp_path / "parent.mcap", at=5,
                            observers=build_recorders(tmp_path, "resumed", rrd=False))
    assert resumed.optimizer["name"] == optimizer
    assert resumed.path_length == parent.path_length
    _same_run(tmp_path / "parent.mcap", tmp_path / "resumed.mcap")


@pytest.mark.parametrize("change", ["pso.c2=2.5", "pso.rho=0.3"])
def test_a_thinned_fork_resumes_as_it_ran_before_and_after_its_fork(tmp_path: Path, change: str) -> None:
    # Iterations between recorded ones are stepped again: up to the fork with the parent's
    # settings, after it with the fork's (a rho change restarts the radius at the fork).
    runner = CliRunner()
    scenario = ROOT / "scenarios" / "three_obstacles.yaml"
    assert runner.invoke(main, ["run", str(scenario), "--iterations", "30", "--particles", "20", "--record-every", "5",
                                "--no-rrd", "--out", str(tmp_path), "-q"]).exit_code == 0
    parent = tmp_path / "three_obstacles.mcap"
    assert runner.invoke(main, ["resume", str(parent), "--at", "7", "--set", change, "--no-rrd", "-q"]).exit_code == 0
    (fork,) = tmp_path.glob("three_obstacles-at7-*.mcap")
    for at in (3, 8, 13):  # before the fork, just after it, and later
        assert runner.invoke(main, ["resume", str(fork), "--at", str(at), "--no-rrd", "-q"]).exit_code == 0
        (again,) = tmp_path.glob(f"{fork.stem}-at{at}.mcap")
        _same_run(fork, again)
    # A fork of the fork before the first fork: up to 3 as the parent ran, then its own settings.
    assert runner.invoke(main, ["resume", str(fork), "--at", "3", "--set", "pso.c1=1.7", "--no-rrd", "-q"]).exit_code == 0
    (second,) = tmp_path.glob(f"{fork.stem}-at3-*.mcap")
    assert runner.invoke(main, ["resume", str(second), "--at", "9", "--no-rrd", "-q"]).exit_code == 0
    _same_run(second, tmp_path / f"{second.stem}-at9.mcap")
