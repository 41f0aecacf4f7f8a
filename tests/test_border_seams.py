"""The outside of the world is one more obstacle: no path slips through the seam between it and
an obstacle flush with the border (trust issue 1). Checked by hand and against an independent
referee (tests/referee.py: shapely and networkx)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import psoviz
from psoviz.cost import make_cost
from psoviz.geometry import path_collision_length
from referee import forbidden, interior_length, is_free, visibility_optimum as referee_optimum

WORLD = np.array([0.0, 0.0, 12.0, 12.0])
WALL = [0.0, 2.0, 9.0, 3.0]  # x in [0, 9], y in [2, 3]: flush with the left border
# Walls flush with alternate borders; the only way is the serpentine between them.
SERPENTINE = [[0.0, 3.0, 9.0, 4.0], [3.0, 5.0, 12.0, 6.0], [0.0, 7.0, 9.0, 8.0]]


def scenario(rects, start, goal, size=12, **pso) -> psoviz.Scenario:
    return psoviz.parse_scenario({
        "name": "seams", "grid": size, "start": list(start), "goal": list(goal),
        "obstacles": [{"center": [(r[0] + r[2]) / 2, (r[1] + r[3]) / 2], "size": [r[2] - r[0], r[3] - r[1]]}
                      for r in rects],
        "pso": {"waypoints": 1, **pso},
    })


def test_a_path_between_the_border_and_a_flush_wall_collides_for_the_verdict() -> None:
    inside, outside = path_collision_length(np.array([[0.0, 2.0], [0.0, 3.0]]), np.array([WALL]), WORLD)
    assert (inside, outside) == (1.0, 0.0)


def test_a_path_along_the_border_beside_free_space_stays_free() -> None:
    path = np.array([[0.0, 0.0], [0.0, 2.0], [9.0, 2.0]])  # up the border, then along the wall's edge
    assert path_collision_length(path, np.array([WALL]), WORLD) == (0.0, 0.0)
    assert is_free(path, forbidden(np.array([WALL]), WORLD))


def test_a_particle_between_the_border_and_a_flush_wall_is_charged_by_the_cost() -> None:
    cost = make_cost(scenario([WALL], (0, 2), (0, 3)))
    terms = cost(np.array([[[0.0, 2.5]]]))
    assert terms.collision[0] > 0 and not terms.collision_free[0]
    assert terms.total[0] > 1000


def test_the_exact_optimum_goes_round_a_wall_flush_with_the_border() -> None:
    optimum = psoviz.visibility_optimum(scenario([WALL], (0, 2), (0, 3)))
    assert optimum.length == pytest.approx(19.0, abs=1e-12)  # along the wall, round its end, back
    assert referee_optimum((0, 2), (0, 3), np.array([WALL]), WORLD) == pytest.approx(19.0, abs=1e-12)


def test_the_exact_optimum_of_the_serpentine_takes_every_bend() -> None:
    optimum = psoviz.visibility_optimum(scenario(SERPENTINE, (12, 0), (1, 11)))
    # (12,0) -> (9,4) -> (3,5) -> (3,6) -> (9,7) -> (9,8) -> (1,11), by hand
    by_hand = 5.0 + 2 * math.sqrt(37.0) + 2.0 + math.sqrt(73.0)
    assert by_hand == pytest.approx(27.7095, abs=1e-4)
    assert optimum.length == pytest.approx(by_hand, rel=1e-12)
    assert referee_optimum((12, 0), (1, 11), np.array(SERPENTINE), WORLD) == pytest.approx(by_hand, rel=1e-12)
    assert path_collision_length(optimum.path, np.array(SERPENTINE), WORLD) == (0.0, 0.0)


# --- property tests over seeded random worlds --------------------------------------------------


def random_world(rng: np.random.Generator, size: int = 8) -> np.ndarray:
    """Obstacles on a half-unit lattice: many touch, overlap or sit flush with the border."""
    count = int(rng.integers(2, 7))
    lo = rng.integers(0, 2 * size - 1, size=(count, 2)) / 2
    extent = rng.integers(1, 9, size=(count, 2)) / 2
    hi = np.minimum(lo + extent, size)
    flush = rng.random(count) < 0.4  # pushed against a border
    lo[flush, 0] = 0.0
    return np.concatenate([lo, hi], axis=1)


def free_point(rng: np.random.Generator, rects: np.ndarray, size: int) -> np.ndarray:
    while True:
        p = rng.integers(0, 2 * size + 1, size=2) / 2
        if not ((rects[:, 0] < p[0]) & (p[0] < rects[:, 2]) & (rects[:, 1] < p[1]) & (p[1] < rects[:, 3])).any():
            return p


def random_problem(rng: np.random.Generator, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A random world with a free start and a free goal apart from it."""
    rects = random_world(rng, size)
    start = free_point(rng, rects, size)
    goal = free_point(rng, rects, size)
    while np.array_equal(goal, start):
        goal = free_point(rng, rects, size)
    return rects, start, goal


@pytest.mark.parametrize("seed", range(40))
def test_every_path_psoviz_calls_collision_free_is_free_for_the_referee(seed: int) -> None:
    rng = np.random.default_rng(seed)
    size = 8
    rects = random_world(rng, size)
    world = np.array([0.0, 0.0, size, size])
    region = forbidden(rects, world)
    judged_free = 0
    for _ in range(60):
        # Lattice vertices, one coordinate kept half of the time: paths run along edges and seams.
        points = [rng.integers(0, 2 * size + 1, size=2) / 2]
        for _ in range(int(rng.integers(1, 4))):
            nxt = rng.integers(0, 2 * size + 1, size=2) / 2
            if rng.random() < 0.5:
                axis = int(rng.integers(2))
                nxt[axis] = points[-1][axis]  # axis-parallel
            points.append(nxt)
        path = np.array(points)
        inside, outside = path_collision_length(path, rects, world)
        length = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
        referee = interior_length(path, region)
        if inside <= 1e-9 and outside <= 1e-9:
            judged_free += 1
            assert referee <= 1e-9 * max(length, 1.0), (rects.tolist(), path.tolist(), referee)
        else:  # no false alarm, and nothing left out (overlapping obstacles count their overlap twice)
            assert 0 < referee <= inside + outside + 1e-9, (rects.tolist(), path.tolist(), referee)
    assert judged_free > 0


@pytest.mark.parametrize("seed", range(40))
def test_the_cost_calls_a_path_free_exactly_when_the_verdict_does(seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    size = 8
    rects, start, goal = random_problem(rng, size)
    cost = make_cost(scenario(rects.tolist(), start, goal, size=size, waypoints=3))
    positions = rng.integers(0, 2 * size + 1, size=(50, 3, 2)) / 2
    terms = cost(positions)
    for particle, free in zip(positions, terms.collision_free):
        path = np.concatenate([[start], particle, [goal]])
        inside, outside = path_collision_length(path, rects, np.array([0.0, 0.0, size, size]))
        assert bool(free) == (inside <= 1e-9 and outside <= 1e-9), (rects.tolist(), path.tolist())


@pytest.mark.parametrize("seed", range(25))
def test_the_exact_optimum_equals_the_referees_visibility_graph_optimum(seed: int) -> None:
    rng = np.random.default_rng(2000 + seed)
    size = 8
    rects, start, goal = random_problem(rng, size)
    ours = psoviz.visibility_optimum(scenario(rects.tolist(), start, goal, size=size)).length
    theirs = referee_optimum(start, goal, rects, np.array([0.0, 0.0, size, size]))
    if math.isinf(theirs):
        assert math.isinf(ours)
    else:
        assert ours == pytest.approx(theirs, rel=1e-9, abs=1e-9), (rects.tolist(), start, goal)
