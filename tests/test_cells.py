"""Specifications of ``pso.mode: cells``: the paper's robot on cell midpoints (psoviz/cells.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import psoviz
from psoviz.cost.cells import CellPathCost
from psoviz.cost import make_cost
from psoviz.errors import ScenarioError
from psoviz.geometry import CONTACT_TOLERANCE, path_collision_length, polyline_length
from psoviz.grid import blocked_cells
from psoviz.reference import grid_optimum

from helpers import SCENARIOS
R2 = math.sqrt(2.0)


def paper(name: str, **pso) -> psoviz.Scenario:
    return psoviz.load_scenario(SCENARIOS / f"{name}.yaml").with_pso(mode="cells", **pso)


def particle(*points: tuple[float, float]) -> np.ndarray:
    """One particle ``(1, K, 2)``."""
    return np.array([points], dtype=float)


def reference_violations(blocked: np.ndarray, cells: np.ndarray) -> int:
    """The rule of the docs, step by step: diagonal steps first, then straight ones."""
    count = int(blocked[cells[0][1], cells[0][0]])
    for a, b in zip(cells[:-1], cells[1:]):
        x, y = int(a[0]), int(a[1])
        while (x, y) != (int(b[0]), int(b[1])):
            sx, sy = int(np.sign(b[0] - x)), int(np.sign(b[1] - y))
            if sx and sy and (blocked[y, x + sx] or blocked[y + sy, x]):
                count += 1  # the diagonal cuts a blocked side cell
            x, y = x + sx, y + sy
            count += int(blocked[y, x])
    return count


# --- hand-computed cases --------------------------------------------------------


def test_make_cost_gives_the_cell_cost_in_cells_mode():
    assert isinstance(make_cost(paper("one_obstacle")), CellPathCost)


def test_a_waypoint_snaps_to_the_cell_containing_it_and_the_far_border_to_the_last_cell():
    cost = CellPathCost(paper("no_obstacle"))
    points = np.array([[3.99, 0.0], [4.0, 7.5], [10.0, 10.0], [-0.2, 12.0]])
    assert cost.snap(points).tolist() == [[3, 0], [4, 7], [9, 9], [0, 9]]


def test_the_octile_route_goes_diagonal_first_and_costs_seven_diagonals_and_four_straights():
    cost = CellPathCost(paper("one_obstacle"))
    position = particle((4.2, 2.7))  # cell (4, 2): the paper's Table 1 turning point (4.5, 2.5)
    terms = cost(position)
    assert terms.length[0] == pytest.approx(7 * R2 + 4)  # 13.899, the grid optimum
    assert terms.collision[0] == 0 and terms.bounds[0] == 0
    expected = [(0, 0), (1, 1), (2, 2), (3, 2), (4, 2), (5, 3), (6, 4), (7, 5), (8, 6), (9, 7), (9, 8), (9, 9)]
    assert cost.route(position[0]).tolist() == [[x + 0.5, y + 0.5] for x, y in expected]


def test_a_diagonal_move_cutting_a_blocked_side_cell_is_penalized_although_it_only_touches_a_corner():
    scenario = paper("one_obstacle")
    cost = CellPathCost(scenario)
    # (3, 2) -> (4, 3) passes the corner (4, 3) of the obstacle cell (3, 3).
    position = particle((3.5, 2.5), (4.5, 3.5))
    terms = cost(position)
    assert terms.length[0] == pytest.approx(8 * R2 + 2)
    assert terms.collision[0] == pytest.approx(scenario.pso.penalty * 1 + scenario.pso.infeasible_offset)
    # The continuous checker allows corners: the cell model is the stricter one.
    inside, _ = path_collision_length(cost.route(position[0]), scenario.obstacle_bounds(), scenario.free_box())
    assert inside <= CONTACT_TOLERANCE


def test_a_route_through_an_obstacle_cell_is_penalized_and_the_checker_sees_it_inside():
    scenario = paper("one_obstacle")
    cost = CellPathCost(scenario)
    position = particle((3.5, 3.5))
    terms = cost(position)
    assert terms.length[0] == pytest.approx(9 * R2)
    assert terms.collision[0] == pytest.approx(scenario.pso.penalty + scenario.pso.infeasible_offset)
    inside, _ = path_collision_length(cost.route(position[0]), scenario.obstacle_bounds(), scenario.free_box())
    assert inside == pytest.approx(R2)


def test_the_penalty_counts_every_blocked_cell_visited():
    scenario = paper("three_obstacles")
    terms = CellPathCost(scenario)(particle((0.5, 0.5)))  # straight up the diagonal
    assert terms.collision[0] == pytest.approx(3 * scenario.pso.penalty + scenario.pso.infeasible_offset)


@pytest.mark.parametrize(
    ("name", "table", "length"),
    [
        # Tables 1-3, points 2..9 (points 1 and 10 are start and goal).
        ("one_obstacle", [(1.5025, 1.5016), (2.5009, 2.4999), (4.4976, 2.4991), (4.4972, 4.5001),
                          (5.5006, 5.4996), (6.5005, 6.5004), (7.5003, 7.4986), (8.5066, 8.4994)], 7 * R2 + 4),
        ("two_obstacles", [(1.5003, 1.5034), (2.4999, 2.4992), (4.5008, 2.5004), (4.5014, 4.5003),
                           (6.5005, 4.5031), (6.5007, 6.4963), (7.4996, 7.5034), (8.4995, 8.4977)], 5 * R2 + 8),
        ("three_obstacles", [(1.5002, 1.5030), (2.5031, 2.4970), (4.5024, 2.5024), (4.5003, 4.4972),
                             (6.5010, 4.5028), (7.5037, 5.4990), (7.5010, 7.5012), (8.4984, 8.5004)], 5 * R2 + 8),
    ],
)
def test_the_paper_table_paths_are_collision_free_and_their_cell_length_is_the_octile_sum(name, table, length):
    scenario = paper(name)
    cost = CellPathCost(scenario)
    terms = cost(particle(*table))
    assert terms.collision[0] == 0
    assert terms.length[0] == pytest.approx(length)
    assert terms.length[0] >= grid_optimum(scenario).length - 1e-9


def test_the_display_path_is_the_driven_polyline_with_one_bend_per_segment():
    cost = CellPathCost(paper("one_obstacle"))
    positions = np.random.default_rng(1).uniform(0, 10, size=(7, 5, 2))
    paths = cost.paths(positions)
    assert paths.shape == (7, 2 * 5 + 3, 2)
    np.testing.assert_allclose(paths[:, 0], 0.5)
    np.testing.assert_allclose(paths[:, -1], 9.5)
    np.testing.assert_allclose(polyline_length(paths), cost(positions).length)


def test_the_route_begins_at_the_start_cell_centre_when_the_start_is_off_centre():
    scenario = psoviz.parse_scenario(
        {"name": "off", "grid": 6, "start": [1.0, 0.2], "goal": [5.9, 5.0], "pso": {"mode": "cells"}}
    )
    route = CellPathCost(scenario).route(np.full((3, 2), 3.2))
    assert route[0].tolist() == [1.5, 0.5] and route[-1].tolist() == [5.5, 5.5]


# --- properties -----------------------------------------------------------------


def test_the_swarm_cost_equals_the_cost_of_each_particle_alone():
    scenario = paper("three_obstacles")
    cost = CellPathCost(scenario)
    positions = np.random.default_rng(7).uniform(0, 10, size=(60, 8, 2))
    swarm = cost(positions)
    paths = cost.paths(positions)
    for i in range(len(positions)):
        alone = cost(positions[i : i + 1])
        for name in swarm.names():
            assert getattr(alone, name)[0] == getattr(swarm, name)[i]
        np.testing.assert_array_equal(cost.paths(positions[i : i + 1])[0], paths[i])


@st.composite
def worlds(draw):
    """A random cells-mode scenario: 2-8 rectangles (not cell-aligned) and maybe a clearance."""
    w, h = draw(st.integers(3, 12)), draw(st.integers(3, 12))
    coordinate = st.floats(0, 1, allow_nan=False)
    obstacles = [
        {"center": [draw(coordinate) * w, draw(coordinate) * h],
         "size": [draw(st.floats(0.2, 3)), draw(st.floats(0.2, 3))]}
        for _ in range(draw(st.integers(0, 6)))
    ]
    data = {
        "name": "random", "grid": [w, h], "obstacles": obstacles,
        "start": [draw(coordinate) * w * 0.9 + 0.05 * w, draw(coordinate) * h * 0.9 + 0.05 * h],
        "goal": [draw(coordinate) * w * 0.9 + 0.05 * w, draw(coordinate) * h * 0.9 + 0.05 * h],
        "robot": {"clearance": draw(st.sampled_from([0.0, 0.0, 0.1, 0.3]))},
        "pso": {"mode": "cells"},
    }
    try:
        scenario = psoviz.parse_scenario(data)
    except ScenarioError:
        assume(False)
    k = draw(st.integers(1, 6))
    seed = draw(st.integers(0, 2**32 - 1))
    # Waypoints biased towards free cells, so that collision-free particles occur.
    free = np.argwhere(~blocked_cells(scenario))[:, ::-1]
    rng = np.random.default_rng(seed)
    if len(free):
        positions = free[rng.integers(len(free), size=(16, k))] + rng.uniform(0, 1, size=(16, k, 2))
    else:
        positions = rng.uniform(0, [w, h], size=(16, k, 2))
    return scenario, positions


FAST = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(worlds())
def test_route_points_are_8_neighbours_from_the_start_cell_to_the_goal_cell(world):
    scenario, positions = world
    cost = CellPathCost(scenario)
    for position in positions[:4]:
        route = cost.route(position)
        steps = np.abs(np.diff(route, axis=0))
        assert np.all(steps.max(axis=1) == 1) and np.all(steps <= 1)
        np.testing.assert_array_equal(route[0], cost.start_cell + 0.5)
        np.testing.assert_array_equal(route[-1], cost.goal_cell + 0.5)
        assert polyline_length(route) == pytest.approx(cost(position[None]).length[0])


@FAST
@given(worlds())
def test_the_collision_term_counts_the_violations_of_the_step_by_step_rule(world):
    scenario, positions = world
    cost = CellPathCost(scenario)
    terms = cost(positions)
    blocked = blocked_cells(scenario)
    for i, cells in enumerate(cost.cells(positions)):
        count = reference_violations(blocked, cells)
        expected = scenario.pso.penalty * count + scenario.pso.infeasible_offset if count else 0.0
        assert terms.collision[i] == pytest.approx(expected)
    assert np.all(terms.bounds == 0)


@FAST
@given(worlds())
def test_a_collision_free_cell_route_passes_the_exact_checker_and_is_never_shorter_than_the_grid_optimum(world):
    scenario, positions = world
    cost = CellPathCost(scenario)
    terms = cost(positions)
    optimum = grid_optimum(scenario)
    rects, box = scenario.obstacle_bounds(inflated=True), scenario.free_box()
    for i in np.flatnonzero(terms.collision_free):
        inside, outside = path_collision_length(cost.route(positions[i]), rects, box)
        assert inside <= CONTACT_TOLERANCE and outside <= CONTACT_TOLERANCE
        assert terms.length[i] >= optimum.length - 1e-9


# --- the planner in cells mode ----------------------------------------------------


@pytest.mark.parametrize("particles", [100, 10])
def test_plan_in_cells_mode_reaches_the_grid_optimum_on_one_obstacle_for_most_seeds(particles):
    scenario = paper("one_obstacle", particles=particles)
    optimum = grid_optimum(scenario)
    assert optimum.length == pytest.approx(13.899, abs=5e-4)
    results = [psoviz.plan(scenario, seed=seed, optimum=optimum) for seed in range(10)]
    assert all(r.collision_free for r in results)
    at_optimum = sum(abs(r.path_length - optimum.length) < 1e-9 for r in results)
    assert at_optimum >= 8, [round(r.path_length, 3) for r in results]
    for r in results:
        steps = np.abs(np.diff(r.path, axis=0))
        assert np.all(steps.max(axis=1) == 1)


@pytest.mark.parametrize("name", ["one_obstacle", "two_obstacles", "three_obstacles", "big_grid"])
@pytest.mark.parametrize("waypoints", [4, 8])
def test_encoding_the_grid_optimum_gives_waypoints_whose_route_is_that_optimum(name, waypoints):
    scenario = psoviz.load_scenario(SCENARIOS / f"{name}.yaml").with_pso(mode="cells")
    cost = CellPathCost(scenario)
    optimum = grid_optimum(scenario)
    position = cost.encode(optimum.path, waypoints)
    assert position.shape == (waypoints, 2)
    np.testing.assert_array_equal(cost.route(position), optimum.path)
    terms = cost(position[None])
    assert terms.collision[0] == 0
    assert terms.length[0] == pytest.approx(optimum.length)


def test_encoding_an_empty_path_or_no_waypoints_is_an_input_error():
    cost = CellPathCost(paper("one_obstacle"))
    with pytest.raises(psoviz.InputError, match="empty path"):
        cost.encode(np.zeros((0, 2)), 4)
    with pytest.raises(psoviz.InputError, match="at least one waypoint, got 0"):
        cost.encode(grid_optimum(paper("one_obstacle")).path, 0)
