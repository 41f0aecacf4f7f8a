"""Exact segment geometry against hand-computed cases.

An obstacle blocks its open interior only: touching an edge, running along
it, or passing through a corner is free.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from psoviz.geometry import (
    escape_depth,
    interior_length,
    outside_length,
    path_clearance,
    path_collision_length,
    path_smoothness,
    polyline_length,
    seam_length,
)

CELL = np.array([[3.0, 3.0, 4.0, 4.0]])  # the paper's obstacle at (3.5, 3.5)
WORLD = np.array([0.0, 0.0, 10.0, 10.0])


def inside(a, b, rects=CELL) -> float:
    return float(interior_length(np.array(a, float), np.array(b, float), rects).sum())


def test_a_segment_through_a_cell_centre_is_inside_for_the_cell_width():
    assert inside([2.0, 3.5], [5.0, 3.5]) == pytest.approx(1.0)


def test_the_diagonal_through_a_cell_is_inside_for_the_cell_diagonal():
    assert inside([0.5, 0.5], [9.5, 9.5]) == pytest.approx(math.sqrt(2))


def test_a_segment_along_an_edge_is_free():
    assert inside([2.0, 3.0], [5.0, 3.0]) == 0.0
    assert inside([4.0, 0.0], [4.0, 9.0]) == 0.0


def test_a_segment_through_a_corner_is_free():
    assert inside([3.0, 5.0], [5.0, 3.0]) == pytest.approx(0.0, abs=1e-12)  # the anti-diagonal through (4, 4)


def test_a_segment_between_two_diagonal_cells_through_their_shared_corner_is_free():
    cells = np.array([[5.0, 5.0, 6.0, 6.0], [6.0, 6.0, 7.0, 7.0]])  # paper cells (5.5, 5.5) and (6.5, 6.5)
    assert inside([5.0, 7.0], [7.0, 5.0], cells) == pytest.approx(0.0, abs=1e-12)


def test_a_segment_that_ends_inside_counts_only_its_part_inside():
    assert inside([2.0, 3.5], [3.25, 3.5]) == pytest.approx(0.25)


def test_a_segment_that_misses_is_free():
    assert inside([0.0, 0.0], [2.0, 9.0]) == 0.0


def test_lengths_are_computed_per_segment_and_obstacle_over_whole_swarms():
    a = np.zeros((5, 7, 2)) + [2.0, 3.5]
    b = np.zeros((5, 7, 2)) + [5.0, 3.5]
    rects = np.array([[3.0, 3.0, 4.0, 4.0], [4.5, 3.0, 5.0, 4.0]])
    out = interior_length(a, b, rects)
    assert out.shape == (5, 7, 2)
    assert np.allclose(out[..., 0], 1.0) and np.allclose(out[..., 1], 0.5)


def test_a_seam_between_touching_obstacles_is_a_collision():
    stacked = np.array([[4.0, 0.0, 5.0, 1.0], [4.0, 1.0, 5.0, 2.0]])  # a wall two cells high
    a, b = np.array([[3.0, 1.0]]), np.array([[6.0, 1.0]])
    assert interior_length(a, b, stacked).sum() == 0.0  # in neither open interior...
    assert seam_length(a, b, stacked)[0] == pytest.approx(1.0)  # ...but through the wall
    inside_len, _ = path_collision_length(np.array([[3.0, 1.0], [6.0, 1.0]]), stacked, WORLD)
    assert inside_len == pytest.approx(1.0)


def test_the_outer_edge_of_touching_obstacles_is_not_a_seam():
    stacked = np.array([[4.0, 0.0, 5.0, 1.0], [4.0, 1.0, 5.0, 2.0]])
    assert seam_length(np.array([[4.0, -1.0]]), np.array([[4.0, 3.0]]), stacked)[0] == 0.0


def test_length_outside_the_world_is_measured_exactly():
    assert float(outside_length(np.array([8.0, 5.0]), np.array([12.0, 5.0]), WORLD)) == pytest.approx(2.0)
    assert float(outside_length(np.array([0.0, 0.0]), np.array([0.0, 10.0]), WORLD)) == 0.0  # along the border


def test_escape_depth_points_to_the_nearer_end_of_a_wall():
    wall = np.array([[9.5, 0.0, 10.5, 9.4]])
    a, b = np.array([[5.0, 5.0], [5.0, 8.0]]), np.array([[15.0, 5.0], [15.0, 8.0]])
    depth = escape_depth(a, b, wall, interior_length(a, b, wall) > 0)[:, 0]
    assert depth[0] == pytest.approx(4.4) and depth[1] == pytest.approx(1.4)


def test_polyline_length_sums_segments():
    assert float(polyline_length(np.array([[0, 0], [3, 4], [3, 10.0]]))) == pytest.approx(11.0)


def test_a_straight_path_is_perfectly_smooth_and_a_right_angle_is_not():
    assert path_smoothness(np.array([[0, 0], [1, 1], [2, 2.0]])) == 0.0
    # OMPL: (2 (pi - angle) / (a + b))^2 with angle pi/2 and a = b = 1
    assert path_smoothness(np.array([[0, 0], [1, 0], [1, 1.0]])) == pytest.approx((math.pi / 2) ** 2)


def test_clearance_is_the_distance_to_the_nearest_obstacle_or_border():
    path = np.array([[1.0, 2.0], [9.0, 2.0]])  # passes 1 below the cell, 2 above the border
    assert path_clearance(path, CELL, WORLD) == pytest.approx(1.0)
    assert path_clearance(np.array([[1.0, 1.0], [5.0, 5.0]]), CELL, WORLD) == 0.0


def test_the_fast_interior_length_agrees_with_plain_liang_barsky_clipping():
    """Random segments on a half-unit lattice: many run along edges, through corners or have zero length."""
    from psoviz.geometry import clipped_fraction

    rng = np.random.default_rng(4)
    a = rng.integers(0, 16, size=(4000, 2)) / 2.0
    b = np.where(rng.random((4000, 1)) < 0.4, a, rng.integers(0, 16, size=(4000, 2)) / 2.0)
    b[:1000, 1] = a[:1000, 1]  # horizontal
    rects = np.array([[1.0, 1.0, 3.0, 2.0], [4.0, 4.0, 5.0, 7.5], [2.0, 5.0, 2.5, 5.5]])
    expected = clipped_fraction(a, b, rects, open_interior=True) * np.linalg.norm(b - a, axis=-1)[:, None]
    assert np.allclose(interior_length(a, b, rects), expected, atol=1e-12)
    assert not np.isnan(interior_length(a, b, rects)).any()


def test_integer_points_and_one_shared_start_give_what_floats_give():
    starts, ends = np.array([[0, 0]]), np.array([[10, 10], [3, 5], [0, 10]])  # one start, broadcast
    floats = np.broadcast_to(starts.astype(float), ends.shape), ends.astype(float)
    assert np.array_equal(interior_length(starts, ends, CELL.astype(int)), interior_length(*floats, CELL))
    assert np.array_equal(outside_length(starts, ends, WORLD), outside_length(*floats, WORLD))
    crossing = interior_length(*floats, CELL) > 0
    assert np.array_equal(escape_depth(starts, ends, CELL, crossing), escape_depth(*floats, CELL, crossing))
    inside, outside = path_collision_length(np.array([[0, 0], [5, 5], [9, 9]]), CELL, WORLD)
    assert inside == pytest.approx(math.sqrt(2)) and outside == 0.0


def test_polyline_lengths_count_every_coordinate():
    assert polyline_length(np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 2.0]])) == 3.0
    assert polyline_length(np.array([[0, 0], [3, 4]])) == 5.0
