"""The compiled exact optimum (psoviz.visibility) against the numpy oracle and an independent referee.

The oracle is the numpy visibility graph (``reference.numpy_visibility_optimum``); the referee
(tests/referee.py) shares no code with psoviz: shapely for the forbidden region, networkx for
Dijkstra.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from psoviz import reference
from psoviz.geometry import CONTACT_TOLERANCE, path_collision_length, polyline_length
from psoviz.visibility import shortest_path, visibility_graph
from referee import visibility_optimum as referee_optimum

TOLERANCE = 1e-9


def oracle(rects, box, start, goal) -> float:
    """reference.visibility_optimum on a bare scenario (it reads only these four things)."""
    scenario = SimpleNamespace(
        obstacle_bounds=lambda inflated=True: np.asarray(rects, float).reshape(-1, 4),
        free_box=lambda: np.asarray(box, float), start=tuple(start), goal=tuple(goal),
    )
    return reference.numpy_visibility_optimum(scenario).length


def referee(rects, box, start, goal) -> float:
    return referee_optimum(start, goal, np.asarray(rects, float).reshape(-1, 4), np.asarray(box, float))


def same(a: float, b: float) -> bool:
    return a == b or abs(a - b) <= TOLERANCE


def random_world(rng: np.random.Generator, style: str):
    """A small world of random rectangles: integer corners (touching, flush with the border),
    fractional ones, or a mix; start and goal free, sometimes enclosed."""
    w = h = 12.0
    m = int(rng.integers(1, 16))
    if style == "integer":
        lo = rng.integers(0, 12, (m, 2)).astype(float)
        rects = np.concatenate([lo, lo + rng.integers(1, 5, (m, 2))], axis=1)
    elif style == "fraction":
        lo = rng.uniform(-1, 12, (m, 2)).round(1)
        rects = np.concatenate([lo, lo + rng.uniform(0.3, 5, (m, 2)).round(1)], axis=1)
    else:  # touching cells and long walls flush with a border
        lo = rng.integers(0, 12, (m, 2)).astype(float)
        size = rng.integers(1, 3, (m, 2)).astype(float)
        walls = rng.random(m) < 0.4
        size[walls, 0] = rng.integers(4, 10, walls.sum())
        right = walls & (rng.random(m) < 0.5)
        lo[walls, 0] = 0.0
        lo[right, 0] = w - size[right, 0]
        rects = np.concatenate([lo, lo + size], axis=1)
    start, goal = (0.5, 0.5), (w - 0.5, h - 0.5)
    free = [not ((r[0] <= p[0] <= r[2]) and (r[1] <= p[1] <= r[3])) for r in rects for p in (start, goal)]
    rects = rects[np.array(free).reshape(-1, 2).all(axis=1)]
    return rects, np.array([0.0, 0.0, w, h]), start, goal


@pytest.mark.parametrize("style", ["integer", "fraction", "walls"])
def test_random_worlds_agree_with_the_referee_and_with_the_oracle(style):
    rng = np.random.default_rng({"integer": 1, "fraction": 2, "walls": 3}[style])
    for _ in range(25):
        rects, box, start, goal = random_world(rng, style)
        length, path = shortest_path(rects, box, start, goal)
        truth = referee(rects, box, start, goal)
        assert same(length, truth), (rects.tolist(), length, truth)
        assert same(length, oracle(rects, box, start, goal)), rects.tolist()
        if np.isfinite(length):
            _check_path(path, length, rects, box, start, goal)
        else:
            assert path.shape == (0, 2)


def _check_path(path, length, rects, box, start, goal):
    inside, outside = path_collision_length(path, rects, box)
    assert inside <= CONTACT_TOLERANCE and outside <= CONTACT_TOLERANCE
    assert length == pytest.approx(float(polyline_length(path)), abs=1e-9)
    assert path[0].tolist() == list(start) and path[-1].tolist() == list(goal)


def test_worlds_away_from_the_border_match_the_oracle_exactly():
    """No obstacle reaches the border: the oracle is right, and equal to 1e-9 (often bitwise)."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        m = int(rng.integers(5, 40))
        lo = rng.uniform(1, 40, (m, 2)).round(1)
        rects = np.concatenate([lo, np.minimum(lo + rng.uniform(0.5, 6, (m, 2)).round(1), 49)], axis=1)
        rects = rects[~((rects[:, 0] <= 2) & (rects[:, 1] <= 2)) & ~((rects[:, 2] >= 47) & (rects[:, 3] >= 47))]
        box = np.array([0.0, 0.0, 50.0, 50.0])
        length, path = shortest_path(rects, box, (1.0, 1.0), (48.0, 48.0))
        assert same(length, oracle(rects, box, (1.0, 1.0), (48.0, 48.0)))
        _check_path(path, length, rects, box, (1.0, 1.0), (48.0, 48.0))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_occlusion_cull_keeps_every_edge(seed):
    """Large cluttered worlds (too big for the oracle): with and without the cull, the same edges."""
    rng = np.random.default_rng(seed)
    m, side = 1200, 150.0
    centres = rng.uniform(0, side, (m, 2))
    sizes = rng.uniform(0.5, 5, (m, 2)) if seed != 1 else rng.integers(1, 4, (m, 2)).astype(float)
    rects = np.concatenate([centres - sizes / 2, centres + sizes / 2], axis=1).round(seed)
    box = np.array([0.0, 0.0, side, side])
    _, i, j = visibility_graph(rects, box, (0.0, 0.0), (side, side))
    _, i0, j0 = visibility_graph(rects, box, (0.0, 0.0), (side, side), cull=False)
    assert len(i) > 1000
    assert sorted(zip(i.tolist(), j.tolist())) == sorted(zip(i0.tolist(), j0.tolist()))


def test_the_occlusion_cull_keeps_every_edge_on_a_lattice_of_unit_cells():
    """Touching cells: nodes on other cells' edges, merged strips, collinear rows of nodes."""
    rng = np.random.default_rng(5)
    cells = np.argwhere(rng.random((30, 30)) < 0.3).astype(float)
    rects = np.concatenate([cells, cells + 1], axis=1)
    box = np.array([0.0, 0.0, 30.0, 30.0])
    _, i, j = visibility_graph(rects, box, (0.5, 0.5), (29.5, 29.5))
    _, i0, j0 = visibility_graph(rects, box, (0.5, 0.5), (29.5, 29.5), cull=False)
    assert len(i) > 1000
    assert sorted(zip(i.tolist(), j.tolist())) == sorted(zip(i0.tolist(), j0.tolist()))


def serpentine(n_walls: int = 4, size: float = 12.0):
    """Walls flush with the left and right border in turn: a corridor winding up the world."""
    gap = size / (n_walls + 1)
    rects = []
    for k in range(n_walls):
        y = gap * (k + 1) - 0.5
        if k % 2 == 0:
            rects.append([0.0, y, size - 3.0, y + 1.0])  # flush left, open on the right
        else:
            rects.append([3.0, y, size, y + 1.0])  # flush right, open on the left
    return np.array(rects), np.array([0.0, 0.0, size, size]), (1.0, 0.5), (1.0, size - 0.5)


def test_the_serpentine_is_walked_through_not_leaked_along_the_border():
    rects, box, start, goal = serpentine()
    length, path = shortest_path(rects, box, start, goal)
    assert same(length, referee(rects, box, start, goal))
    assert same(length, oracle(rects, box, start, goal))  # (which leaked up x = 0 before it was fixed)
    # The true path rounds every wall at its free end: x = 9 for the left walls, 3 for the right.
    for wall in rects:
        end = wall[2] if wall[0] == box[0] else wall[0]
        assert any(p[0] == end and wall[1] <= p[1] <= wall[3] for p in path)
    _check_path(path, length, rects, box, start, goal)


def test_a_wall_flush_with_the_border_cannot_be_passed_along_it():
    # The example: wall x in [0, 9], y in [2, 3] in a 12 x 12 world.
    rects, box = np.array([[0.0, 2.0, 9.0, 3.0]]), np.array([0.0, 0.0, 12.0, 12.0])
    length, path = shortest_path(rects, box, (0.0, 1.0), (0.0, 4.0))
    assert same(length, referee(rects, box, (0.0, 1.0), (0.0, 4.0)))
    assert same(length, 2 * np.hypot(9.0, 1.0) + 1.0)  # round the wall's free end
    assert path[1].tolist() == [9.0, 2.0] and path[2].tolist() == [9.0, 3.0]
    # Along the free border (no obstacle flush) the path may run.
    assert same(shortest_path(np.zeros((0, 4)), box, (0.0, 1.0), (0.0, 4.0))[0], 3.0)


def test_an_enclosed_goal_has_no_path():
    ring = np.array([[4, 4, 8, 5], [4, 7, 8, 8], [4, 5, 5, 7], [7, 5, 8, 7]], float)  # touching walls
    box = np.array([0.0, 0.0, 12.0, 12.0])
    length, path = shortest_path(ring, box, (1.0, 1.0), (6.0, 6.0))
    assert length == float("inf") and path.shape == (0, 2)
    assert referee(ring, box, (1.0, 1.0), (6.0, 6.0)) == float("inf")
    # Enclosed by the border and a wall flush at both ends: no way round along x = 0.
    wall = np.array([[0.0, 6.0, 12.0, 7.0]])
    assert shortest_path(wall, box, (1.0, 1.0), (1.0, 11.0))[0] == float("inf")
    assert referee(wall, box, (1.0, 1.0), (1.0, 11.0)) == float("inf")
    assert oracle(wall, box, (1.0, 1.0), (1.0, 11.0)) == float("inf")


def test_a_seam_between_touching_obstacles_is_not_a_way_through():
    wall = np.array([[5.0, y, 6.0, y + 1.0] for y in range(9)])  # tests/test_reference.py's wall
    box = np.array([0.0, 0.0, 10.0, 10.0])
    length, path = shortest_path(wall, box, (0.5, 5.0), (9.5, 5.0))
    assert path.tolist() == [[0.5, 5.0], [5.0, 9.0], [6.0, 9.0], [9.5, 5.0]]
    assert same(length, np.hypot(4.5, 4) + 1 + np.hypot(3.5, 4))


def test_no_obstacles_and_overlapping_ones():
    box = np.array([0.0, 0.0, 10.0, 10.0])
    assert shortest_path(np.zeros((0, 4)), box, (1, 1), (9, 9))[0] == pytest.approx(np.hypot(8, 8))
    blob = np.array([[3, 3, 6, 6], [4, 4, 7, 7], [5, 2, 6, 8]], float)
    length, _ = shortest_path(blob, box, (1, 1), (9, 9))
    assert same(length, referee(blob, box, (1, 1), (9, 9)))
    assert same(length, oracle(blob, box, (1, 1), (9, 9)))


def test_importing_the_module_does_not_import_numba():
    import subprocess
    import sys

    code = "import sys, psoviz.visibility; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_start_inside_an_obstacle_or_out_of_the_world_has_no_path_and_on_an_edge_has_one():
    rects, box = np.array([[2.0, 2.0, 4.0, 4.0]]), np.array([0.0, 0.0, 10.0, 10.0])
    assert shortest_path(rects, box, (3.0, 3.0), (9.0, 9.0))[0] == float("inf")
    assert oracle(rects, box, (3.0, 3.0), (9.0, 9.0)) == float("inf")
    assert shortest_path(rects, box, (-1.0, 5.0), (9.0, 9.0))[0] == float("inf")
    assert oracle(rects, box, (-1.0, 5.0), (9.0, 9.0)) == float("inf")
    length, path = shortest_path(rects, box, (3.0, 2.0), (9.0, 9.0))  # on the bottom edge
    assert same(length, referee(rects, box, (3.0, 2.0), (9.0, 9.0)))
    assert same(length, oracle(rects, box, (3.0, 2.0), (9.0, 9.0)))
