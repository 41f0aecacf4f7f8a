"""The command line: exit codes, one-line errors, the JSON contract."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from click.testing import CliRunner

from psoviz import __version__
from psoviz.cli import main

from helpers import ROOT, SCENARIOS

FAST = ["--particles", "20", "--iterations", "15", "--no-rrd", "--no-mcap"]


def invoke(*args: str):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_run_prints_a_summary_with_the_optimum_and_gap(tmp_path):
    out = invoke("run", SCENARIOS / "one_obstacle.yaml", *FAST, "--out", tmp_path)
    assert out.exit_code == 0, out.output
    assert "exact optimum   12.8159 (visibility graph)" in out.output
    assert "gap" in out.output and "collision-free  yes" in out.output


def test_run_json_is_exactly_one_object_with_the_contract_fields(tmp_path):
    out = invoke("run", SCENARIOS / "three_obstacles.yaml", *FAST, "--json", "--seed", "3", "--out", tmp_path)
    assert out.exit_code == 0, out.output
    data = json.loads(out.stdout)
    for key in ("scenario", "seed", "particles", "iterations", "path_length", "optimal_length",
                "gap_percent", "collision_free", "path", "seconds"):
        assert key in data
    assert data["scenario"] == "three_obstacles" and data["seed"] == 3 and data["particles"] == 20
    assert data["path"][0] == [0.5, 0.5] and data["path"][-1] == [9.5, 9.5]


@pytest.mark.parametrize(
    "contents, message",
    [
        ("name: x\ngrid: 0\nstart: [0.5, 0.5]\ngoal: [1, 1]\n", "bad.yaml: grid: expected a positive whole number"),
        ("", "bad.yaml: the file is empty"),
        (": : :\n", "bad.yaml: line 1: not valid YAML"),
    ],
)
def test_bad_scenarios_exit_2_with_one_line_and_no_traceback(tmp_path, contents, message):
    bad = tmp_path / "bad.yaml"
    bad.write_text(contents)
    out = invoke("run", bad, *FAST)
    assert out.exit_code == 2
    assert out.stderr.strip().splitlines() == [out.stderr.strip()]
    assert message in out.stderr and "Traceback" not in out.output


def test_a_missing_file_exits_2():
    out = invoke("run", "no/such/file.yaml")
    assert out.exit_code == 2 and "no/such/file.yaml: no such file" in out.stderr


def test_an_enclosed_goal_exits_3_and_says_so():
    out = invoke("run", ROOT / "tests" / "data" / "enclosed.yaml", *FAST)
    assert out.exit_code == 3
    assert "the goal cannot be reached" in out.stderr


def test_no_collision_free_path_found_exits_3(tmp_path):
    # One particle, one iteration, one waypoint: the swarm cannot get round the wall.
    wall = tmp_path / "wall.yaml"
    wall.write_text(
        "name: wall\ngrid: [20, 10]\nstart: [1, 5]\ngoal: [19, 5]\n"
        "obstacles:\n  - center: [10, 4.7]\n    size: [1, 9.4]\n"
        "pso: {particles: 1, iterations: 1, waypoints: 1, init: random}\n"
    )
    out = invoke("run", wall, "--no-rrd", "--no-mcap", "--seed", "1")
    assert out.exit_code == 3, out.output
    assert "PSO found no collision-free path" in out.stderr


def test_validate_checks_every_file_and_fails_on_a_bad_one(tmp_path):
    good = invoke("validate", *sorted(SCENARIOS.glob("*.yaml")))
    assert good.exit_code == 0 and good.output.count(": ok") == len(list(SCENARIOS.glob("*.yaml")))
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\n")
    out = invoke("validate", SCENARIOS / "trap.yaml", bad)
    assert out.exit_code == 2 and "bad.yaml: grid: missing required key" in out.stderr


def test_version_and_help():
    assert invoke("--version").output.strip() == f"psoviz, version {__version__}"
    help_text = invoke("run", "--help").output
    for option in ("--seed", "--particles", "--iterations", "--out", "--json", "--quiet"):
        assert option in help_text


@pytest.mark.slow
def test_python_dash_m_psoviz_runs_as_a_real_process(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "psoviz", "run", str(SCENARIOS / "two_obstacles.yaml"), *FAST, "--json"],
        capture_output=True, text=True, timeout=120, cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["collision_free"] is True
    bad = subprocess.run([sys.executable, "-m", "psoviz", "run", "missing.yaml"], capture_output=True, text=True,
                         timeout=60, cwd=tmp_path)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr


def test_cells_mode_from_the_command_line_checks_start_and_goal_as_the_file_would(tmp_path):
    scenario = tmp_path / "same_cell.yaml"
    scenario.write_text("name: same_cell\ngrid: 10\nstart: [0.2, 0.2]\ngoal: [0.8, 0.7]\n")
    out = invoke("run", str(scenario), "--mode", "cells", "--no-rrd", "--no-mcap")
    assert out.exit_code == 2
    assert "same_cell.yaml: goal: expected a cell other than the start's (pso.mode: cells)" in out.stderr
