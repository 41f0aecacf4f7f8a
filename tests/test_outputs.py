"""Where `psoviz run` puts its files: inside --out whatever the scenario name, never through a planted link."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from psoviz.cli import main
from psoviz.outputs import file_stem
from psoviz.text import printable
from psoviz.formats.info import recording_info

from helpers import SCENARIOS

FAST = ["--particles", "15", "--iterations", "12"]


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def scenario_named(tmp_path: Path, name: str) -> Path:
    """one_obstacle.yaml under another name; ``name`` is written as a YAML double-quoted string."""
    text = (SCENARIOS / "one_obstacle.yaml").read_text().replace("name: one_obstacle", f"name: {json.dumps(name)}")
    path = tmp_path / "named.yaml"
    path.write_text(text)
    return path


def every_file(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


@pytest.mark.parametrize(
    "name, stem",
    [
        ("three_obstacles", "three_obstacles"),
        ("my run", "my run"),
        ("../x", "_x"),
        ("..", "scenario"),
        ("/abs/path", "_abs_path"),
        ("a\\b", "a_b"),
        ("line\nbreak\x00nul\x1b[31m", "line_break_nul_[31m"),
        (".hidden", "hidden"),
        ("é" * 200, "é" * 80),
    ],
)
def test_a_file_stem_is_one_plain_name_and_a_safe_name_is_kept(name, stem):
    assert file_stem(name) == stem


def test_printable_escapes_control_characters_only():
    assert printable("three obstacles é") == "three obstacles é"
    assert printable("a\nb\x1b[31m\x00") == "a\\nb\\x1b[31m\\x00"


@pytest.mark.parametrize("name", ["../escape", "../../escape", "sub/dir/escape"])
def test_a_name_with_separators_writes_inside_out_and_says_so(tmp_path, name):
    scenario = scenario_named(tmp_path, name)
    out = tmp_path / "deep" / "out"
    done = invoke("run", scenario, *FAST, "--out", out, "-q")
    assert done.exit_code == 0, done.output
    stem = file_stem(name)
    assert sorted(p.name for p in out.iterdir()) == [f"{stem}.mcap", f"{stem}.rrd"]
    assert every_file(tmp_path) == sorted(["named.yaml", "deep", "deep/out", f"deep/out/{stem}.mcap", f"deep/out/{stem}.rrd"])
    assert "not a plain file name" in done.stderr and done.stderr.count("\n") == 1
    assert recording_info(out / f"{stem}.mcap")["scenario"] == name  # the label itself is kept in the recording


def test_an_absolute_name_writes_inside_out(tmp_path):
    outside = tmp_path / "outside" / "target"
    outside.parent.mkdir()
    done = invoke("run", scenario_named(tmp_path, str(outside)), *FAST, "--out", tmp_path / "out", "-q")
    assert done.exit_code == 0, done.output
    assert list(outside.parent.iterdir()) == []
    assert len(list((tmp_path / "out").iterdir())) == 2


@pytest.mark.slow
def test_control_characters_in_a_name_reach_neither_file_names_nor_the_terminal(tmp_path):
    name = "evil\n\x1b]0;title\x07\x00"
    done = invoke("run", scenario_named(tmp_path, name), *FAST, "--out", tmp_path / "out", "--render")
    assert done.exit_code == 0, done.output
    for text in (done.stdout, done.stderr):
        assert not any(ch in text for ch in "\x1b\x07\x00"), repr(text)
    assert done.stdout.startswith("evil\\n\\x1b]0;title\\x07\\x00: seed")
    names = [p.name for p in (tmp_path / "out").rglob("*")]
    assert names and not any(ch in n for n in names for ch in "\n\x1b\x07\x00")
    assert (tmp_path / "out" / f"{file_stem(name)}-figures").is_dir()  # --render's folder is named the same way
    info = invoke("info", tmp_path / "out" / f"{file_stem(name)}.mcap")
    assert info.exit_code == 0 and "\x1b" not in info.stdout and "evil\\n" in info.stdout


def test_a_planted_link_at_the_old_temporary_names_is_not_followed(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    victims = []
    for suffix in ("mcap", "rrd"):
        victim = tmp_path / f"victim.{suffix}"
        victim.write_text("precious")
        (out / f"one_obstacle.{suffix}.partial").symlink_to(victim)
        victims.append(victim)
    done = invoke("run", SCENARIOS / "one_obstacle.yaml", *FAST, "--out", out, "-q")
    assert done.exit_code == 0, done.output
    assert [v.read_text() for v in victims] == ["precious", "precious"]
    assert recording_info(out / "one_obstacle.mcap")["complete"]
    assert recording_info(out / "one_obstacle.rrd")["complete"]


def test_an_output_path_that_is_a_directory_is_refused_before_the_run(tmp_path):
    out = tmp_path / "out"
    (out / "one_obstacle.rrd").mkdir(parents=True)
    done = invoke("run", SCENARIOS / "one_obstacle.yaml", *FAST, "--out", out)
    assert done.exit_code == 2, done.output
    assert done.stderr == f"psoviz: error: cannot write recording {out / 'one_obstacle.rrd'}: it is a directory\n"
    assert done.stdout == ""  # refused before the run: no summary
    assert sorted(p.name for p in out.iterdir()) == ["one_obstacle.rrd"]  # and no .mcap left beside it


@pytest.mark.slow
def test_two_runs_with_the_same_name_at_once_each_leave_whole_files(tmp_path):
    out = tmp_path / "out"
    env = dict(os.environ, RERUN_TELEMETRY_ENABLED="false")
    for trial in range(3):
        runs = [
            subprocess.Popen(
                [sys.executable, "-m", "psoviz", "run", str(SCENARIOS / "three_obstacles.yaml"), "--particles", "40",
                 "--iterations", "150", "--seed", str(seed), "--out", str(out), "-q"],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
            )
            for seed in (1, 2)
        ]
        for run in runs:
            _, stderr = run.communicate(timeout=120)
            assert run.returncode == 0, stderr
        assert sorted(p.name for p in out.iterdir()) == ["three_obstacles.mcap", "three_obstacles.rrd"], trial
        for name in ("three_obstacles.mcap", "three_obstacles.rrd"):
            info = recording_info(out / name)
            assert info["complete"] and info["seed"] in (1, 2), (trial, name, info)
            assert info["iterations_recorded"] == info["iterations"] + 1


def test_validate_and_diff_print_a_name_with_control_characters_escaped(tmp_path):
    runs = []
    for i, name in enumerate(["evil\x1b[2J", "other\r\x07"]):
        folder = tmp_path / str(i)
        folder.mkdir()
        scenario = scenario_named(folder, name)
        checked = invoke("validate", scenario)
        assert checked.exit_code == 0 and "\x1b" not in checked.stdout and "\x07" not in checked.stdout
        assert invoke("run", scenario, *FAST, "--out", folder, "--no-rrd", "-q").exit_code == 0
        runs.append(folder / f"{file_stem(name)}.mcap")
    done = invoke("diff", *runs)
    assert done.exit_code == 0, done.output  # the names differ: metadata, shown but not compared
    assert "evil\\x1b[2J" in done.stdout and not any(ch in done.stdout for ch in "\x1b\r\x07")


@pytest.mark.parametrize("kind", ["rrd", "mcap"])
def test_a_temporary_file_swapped_for_a_link_mid_run_is_not_renamed_into_place(tmp_path, kind):
    import psoviz
    from psoviz.errors import RecordingError
    from psoviz.formats.mcap.recorder import McapRecorder
    from psoviz.formats.rrd.recorder import RerunRecorder

    victim = tmp_path / "victim"
    victim.write_text("precious")
    target = tmp_path / f"run.{kind}"
    recorder = RerunRecorder(target) if kind == "rrd" else McapRecorder(target)

    def swap(state):
        if state.iteration == 2:
            temporary = recorder.partial_path if kind == "rrd" else recorder.partial
            temporary.unlink()
            temporary.symlink_to(victim)

    scenario = psoviz.load_scenario(SCENARIOS / "one_obstacle.yaml").with_pso(particles=8, iterations=5)
    with pytest.raises(RecordingError, match="was removed or replaced"):
        psoviz.plan(scenario, observers=[recorder, swap])
    assert victim.read_text() == "precious"
    assert not target.exists() and not target.is_symlink()


def test_figures_and_tables_are_written_like_recordings_never_through_a_planted_link(tmp_path):
    from psoviz.outputs import write_atomically

    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    (tmp_path / "out.png").symlink_to(victim)
    write_atomically(tmp_path / "out.png", b"\x89PNG figure")
    assert victim.read_text() == "keep me"  # the link was replaced, its target never opened
    assert (tmp_path / "out.png").read_bytes() == b"\x89PNG figure" and not (tmp_path / "out.png").is_symlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.png", "victim.txt"]
