"""--set KEY=VALUE overrides any scenario field by its path, checked exactly as the file is."""

from __future__ import annotations

import dataclasses
import json

import pytest
from click.testing import CliRunner

import psoviz
from helpers import SCENARIOS
from psoviz.cli import main
from psoviz.scenario_yaml import load_scenario

THREE = SCENARIOS / "three_obstacles.yaml"

# A valid value, other than the default, for every PSO setting, spelled as in a file.
VALUES = {"particles": "37", "iterations": "12", "waypoints": "5", "inertia": "{start: 0.8, end: 0.2}", "c1": "1.7",
          "c2": "1.3", "gcpso": "false", "rho": "0.2", "success_threshold": "7", "failure_threshold": "3",
          "velocity_clamp": "0.15", "epsilon": "1.0e-6", "patience": "9", "penalty": "50", "infeasible_offset": "10",
          "subswarms": "4", "merge_fraction": "0.5", "merge_share": "false", "restart_every": "0", "refine_every": "0", "mode": "cells", "init": "expert",
          "seed": "4"}


def test_every_pso_setting_can_be_set_by_its_path():
    keys = {f.metadata.get("key", f.name) for f in dataclasses.fields(psoviz.PSOSettings)}
    assert keys == set(VALUES), "a new setting needs a value here"
    changed = load_scenario(THREE, [f"pso.{key}={value}" for key, value in VALUES.items()]).pso
    default = psoviz.PSOSettings()
    for f in dataclasses.fields(psoviz.PSOSettings):
        assert getattr(changed, f.name) != getattr(default, f.name), f.name


def test_fields_outside_pso_by_their_paths():
    s = load_scenario(THREE, ["robot.clearance=0.1", "obstacles[2].size=[1, 2]", "name=renamed", "goal=[9, 9]"])
    assert (s.clearance, s.obstacles[2].size, s.name, s.goal) == (0.1, (1.0, 2.0), "renamed", (9.0, 9.0))


@pytest.mark.parametrize("assignment, message", [
    ("pso.c11=2", "three_obstacles.yaml: pso.c11: unknown key (did you mean 'c1'?)"),
    ("pso.c1=-1", "three_obstacles.yaml: pso.c1: expected a number >= 0, got -1"),
    ("pso.c1", "--set 'pso.c1': expected KEY=VALUE, e.g. pso.c1=1.7"),
    ("obstacles[9].size=[1, 1]", "three_obstacles.yaml: --set 'obstacles[9].size': there is no item 9 to set"),
    ("name.first=x", "three_obstacles.yaml: --set 'name.first': first is not inside a mapping"),
    ("pso.c1=[1,", "--set 'pso.c1=[1,': the value is not valid YAML"),
    ("pso.seed=9223372036854775808",  # 2**63: the recordings store seeds in 64 bits
     "three_obstacles.yaml: pso.seed: expected a whole number <= 9223372036854775807, got 9223372036854775808"),
    ("pso.iterations=2147483648", "three_obstacles.yaml: pso.iterations: expected a whole number <= 2147483647, "
                                  "got 2147483648"),
])
def test_a_wrong_assignment_is_refused_as_the_file_would_be(assignment, message):
    with pytest.raises(psoviz.ScenarioError) as refused:
        load_scenario(THREE, [assignment])
    assert str(refused.value) == message


def test_run_takes_set_and_refuses_an_unknown_key_with_exit_2(tmp_path):
    ok = CliRunner().invoke(main, ["run", str(THREE), "--set", "pso.c1=1.7", "--set", "pso.iterations=3",
                                   "--no-rrd", "--no-mcap", "--json"])
    assert ok.exit_code == 0, ok.output
    assert json.loads(ok.stdout)["iterations"] == 3
    bad = CliRunner().invoke(main, ["run", str(THREE), "--set", "pso.particels=3", "--no-rrd", "--no-mcap"])
    assert bad.exit_code == 2
    assert bad.stderr == "psoviz: error: three_obstacles.yaml: pso.particels: unknown key (did you mean 'particles'?)\n"
