"""The exact optimum: a visibility graph in the continuous world, and the 8-connected grid."""

from __future__ import annotations

import numpy as np
import pytest

from psoviz import grid_optimum, load_scenario, parse_scenario, visibility_optimum
from psoviz.geometry import CONTACT_TOLERANCE, path_collision_length, polyline_length

from helpers import ROOT, SCENARIOS

EXACT = {"no_obstacle": 12.728, "one_obstacle": 12.816, "two_obstacles": 12.830, "three_obstacles": 12.845}
GRID = {"no_obstacle": 12.728, "one_obstacle": 13.899, "two_obstacles": 13.899, "three_obstacles": 13.899}


@pytest.mark.parametrize("name", EXACT)
def test_the_exact_optima_of_the_paper_environments(name):
    optimum = visibility_optimum(load_scenario(SCENARIOS / f"{name}.yaml"))
    assert optimum.length == pytest.approx(EXACT[name], abs=5e-4)


@pytest.mark.parametrize("name", GRID)
def test_the_8_connected_grid_optima_of_the_paper_environments(name):
    assert grid_optimum(load_scenario(SCENARIOS / f"{name}.yaml")).length == pytest.approx(GRID[name], abs=5e-4)


def test_one_obstacle_is_passed_at_its_corner():
    optimum = visibility_optimum(load_scenario(SCENARIOS / "one_obstacle.yaml"))
    assert optimum.path.tolist() in ([[0.5, 0.5], [4, 3], [9.5, 9.5]], [[0.5, 0.5], [3, 4], [9.5, 9.5]])


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.yaml")), ids=lambda p: p.stem)
def test_every_optimum_is_collision_free_and_as_long_as_it_says(path):
    s = load_scenario(path)
    optimum = visibility_optimum(s)
    inside, outside = path_collision_length(optimum.path, s.obstacle_bounds(), s.free_box())
    assert inside <= CONTACT_TOLERANCE and outside <= CONTACT_TOLERANCE
    assert optimum.length == pytest.approx(float(polyline_length(optimum.path)))
    assert optimum.path[0].tolist() == list(s.start) and optimum.path[-1].tolist() == list(s.goal)


def test_the_grid_optimum_is_never_shorter_than_the_exact_one():
    for path in SCENARIOS.glob("*.yaml"):
        s = load_scenario(path)
        if s.width <= 20:
            assert grid_optimum(s).length >= visibility_optimum(s).length - 1e-9


def test_an_enclosed_goal_has_no_optimum():
    s = load_scenario(ROOT / "tests" / "data" / "enclosed.yaml")
    assert not visibility_optimum(s).reachable
    assert not grid_optimum(s).reachable


def test_a_wall_of_touching_cells_cannot_be_crossed_along_its_seams():
    wall = [{"center": [5.5, y + 0.5]} for y in range(9)]  # nine unit cells, a gap at the top
    s = parse_scenario({"name": "w", "grid": 10, "start": [0.5, 5.0], "goal": [9.5, 5.0], "obstacles": wall})
    optimum = visibility_optimum(s)
    assert optimum.path.tolist() == [[0.5, 5.0], [5.0, 9.0], [6.0, 9.0], [9.5, 5.0]]
    assert optimum.length == pytest.approx(np.hypot(4.5, 4) + 1 + np.hypot(3.5, 4))


def test_the_world_border_is_respected():
    # The block reaches out of the world at the bottom, so the way round is over its top.
    s = parse_scenario({
        "name": "b", "grid": 10, "start": [1, 1], "goal": [9, 1],
        "obstacles": [{"center": [5, 3], "size": [2, 8]}],
    })
    optimum = visibility_optimum(s)
    assert optimum.length == pytest.approx(2 * np.hypot(3, 6) + 2)
