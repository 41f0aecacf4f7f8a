"""Scenario files: what is accepted, and one clear line for everything that is not."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from psoviz import ScenarioError, load_scenario
from psoviz.scenario import PSOSettings

from helpers import SCENARIOS

VALID = {
    "name": "t",
    "grid": 10,
    "start": [0.5, 0.5],
    "goal": [9.5, 9.5],
    "obstacles": [{"center": [3.5, 3.5]}, {"center": [5.5, 5.5]}, {"center": [6.5, 6.5], "size": [1, 1]}],
}


def write(tmp_path: Path, data, name: str = "three.yaml") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
    return path


def with_change(path: str, value):
    data = yaml.safe_load(yaml.safe_dump(VALID))
    *parents, last = path.split(".")
    node = data
    for key in parents:
        node = node[int(key)] if isinstance(node, list) else node.setdefault(key, {})
    if value is KeyError:
        del node[last]
    else:
        node[last] = value
    return data


def test_the_issue_example_is_accepted_with_every_key(tmp_path):
    text = (SCENARIOS / "three_obstacles.yaml").read_text()
    s = load_scenario(write(tmp_path, text))
    assert s.name == "three_obstacles"
    assert (s.width, s.height) == (10, 10)
    assert [o.center for o in s.obstacles] == [(3.5, 3.5), (5.5, 5.5), (6.5, 6.5)]
    assert all(o.size == (1.0, 1.0) for o in s.obstacles)
    assert s.pso.particles == 100 and s.pso.waypoints == 8 and s.pso.gcpso


def test_only_name_grid_start_and_goal_are_required(tmp_path):
    s = load_scenario(write(tmp_path, {"name": "m", "grid": [20, 10], "start": [1, 1], "goal": [19, 9]}))
    assert (s.width, s.height) == (20, 10)
    assert s.obstacles == () and s.clearance == 0
    assert s.pso == PSOSettings()


def test_constant_and_decreasing_inertia_are_both_accepted(tmp_path):
    constant = load_scenario(write(tmp_path, with_change("pso.inertia", 0.729)))
    assert constant.pso.inertia(0) == constant.pso.inertia(299) == 0.729
    falling = load_scenario(write(tmp_path, with_change("pso.inertia", {"start": 0.9, "end": 0.4})))
    assert falling.pso.inertia(0) == 0.9
    assert falling.pso.inertia(falling.pso.iterations - 1) == pytest.approx(0.4)


BAD_INPUTS = [
    # (change, expected message after "three.yaml: ")
    (("obstacles.2.size", [1, -1]), "obstacles[2].size: expected two positive numbers, got [1, -1]"),
    (("obstacles.0.size", [0, 1]), "obstacles[0].size: expected two positive numbers, got [0, 1]"),
    (("obstacles.1.center", "middle"), "obstacles[1].center: expected two numbers [x, y], got 'middle'"),
    (("obstacels", []), "obstacels: unknown key (did you mean 'obstacles'?)"),
    (("pso.particle", 10), "pso.particle: unknown key (did you mean 'particles'?)"),
    (("name", KeyError), "name: missing required key"),
    (("goal", KeyError), "goal: missing required key"),
    (("grid", 0), "grid: expected a positive whole number N or [width, height], got 0"),
    (("grid", "ten"), "grid: expected a positive whole number N or [width, height], got 'ten'"),
    (("pso.particles", 0), "pso.particles: expected a whole number >= 1, got 0"),
    (("pso.iterations", 2.5), "pso.iterations: expected a whole number >= 1, got 2.5"),
    (("pso.gcpso", "yes"), "pso.gcpso: expected true or false, got 'yes'"),
    (("pso.mode", "grid"), "pso.mode: expected one of continuous, cells, got 'grid'"),
    (("pso.c1", -1), "pso.c1: expected a number >= 0, got -1"),
    (("pso.merge_fraction", 1.5), "pso.merge_fraction: expected a number between 0 and 1, got 1.5"),
    (("pso.inertia", {"start": 0.9}), "pso.inertia.end: missing required key"),
    (("robot.clearance", -0.1), "robot.clearance: expected a number >= 0, got -0.1"),
    (("start", [0.5]), "start: expected two numbers [x, y], got [0.5]"),
    (("start", [3.5, 3.5]), "start: expected a free point, but it lies inside obstacles[0], got [3.5, 3.5]"),
    (("goal", [10.5, 9.5]), "goal: expected a point inside the world [0, 10] x [0, 10], got [10.5, 9.5]"),
    (("obstacles", {"center": [1, 1]}), "obstacles: expected a list of obstacles"),
]


@pytest.mark.parametrize("change, message", BAD_INPUTS, ids=[c[0][0] + "=" + repr(c[0][1]) for c in BAD_INPUTS])
def test_bad_input_gets_one_line_naming_file_field_and_expectation(tmp_path, change, message):
    path = write(tmp_path, with_change(*change))
    with pytest.raises(ScenarioError) as error:
        load_scenario(path)
    assert str(error.value).startswith(f"three.yaml: {message}")
    assert "\n" not in str(error.value)


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "three.yaml: the file is empty"),
        ("name: [unclosed\n", "three.yaml: line 2: not valid YAML"),
        ("- just\n- a list\n", "three.yaml: (top level): expected a mapping"),
        ("!!python/object:os.system {}\n", "three.yaml: line 1: not valid YAML"),
    ],
)
def test_files_that_are_not_scenarios_are_refused(tmp_path, text, message):
    with pytest.raises(ScenarioError, match="^" + message.replace("(", r"\(").replace(")", r"\)")):
        load_scenario(write(tmp_path, text))


def test_a_missing_file_is_named(tmp_path):
    with pytest.raises(ScenarioError, match="nope.yaml: no such file"):
        load_scenario(tmp_path / "nope.yaml")


def test_clearance_inflates_obstacles_and_shrinks_the_world(tmp_path):
    s = load_scenario(write(tmp_path, with_change("robot.clearance", 0.25)))
    assert s.obstacle_bounds()[0].tolist() == [2.75, 2.75, 4.25, 4.25]
    assert s.obstacle_bounds(inflated=False)[0].tolist() == [3, 3, 4, 4]
    assert s.free_box().tolist() == [0.25, 0.25, 9.75, 9.75]


def test_a_start_closer_to_the_border_than_the_clearance_is_refused(tmp_path):
    data = with_change("robot.clearance", 0.6)
    with pytest.raises(ScenarioError, match="start: expected a point at least 0.6 from the border"):
        load_scenario(write(tmp_path, data))


def test_every_shipped_scenario_is_valid():
    for path in sorted(SCENARIOS.glob("*.yaml")):
        assert load_scenario(path).name == path.stem


def test_a_start_closer_to_an_obstacle_than_the_clearance_is_refused(tmp_path):
    data = with_change("robot.clearance", 0.3)
    data["start"] = [2.8, 3.5]  # 0.2 left of the cell at (3.5, 3.5)
    with pytest.raises(ScenarioError, match=r"start: expected a free point, but it lies inside obstacles\[0\]"):
        load_scenario(write(tmp_path, data))


def test_a_goal_at_the_start_is_refused(tmp_path):
    data = with_change("goal", [0.5, 0.5])
    with pytest.raises(ScenarioError, match="goal: expected a point other than the start"):
        load_scenario(write(tmp_path, data))


def test_a_number_too_large_for_a_float_is_a_clear_error(tmp_path):
    with pytest.raises(ScenarioError, match="start: expected two numbers"):
        load_scenario(write(tmp_path, with_change("start", [10**400, 1])))
