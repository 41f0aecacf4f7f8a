"""The compiled path cost (psoviz.cost._continuous_numba) against its numpy oracle: every term,
bit for bit, on random swarms in random worlds (touching, overlapping and flush-with-the-border
obstacles, waypoints on their edges and seams, outside the world, repeated)."""

from __future__ import annotations

import hashlib
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

import psoviz
from psoviz import pso
from psoviz.cost import PathCost, continuous
from psoviz.geometry import interior_length, seam_length
from helpers import small_scenario


def world(rng: np.random.Generator, size: int, count: int, clearance: float) -> psoviz.Scenario:
    """Integer rectangles (so edges meet, flush with the border or each other), some overlapping."""
    lo = rng.integers(0, size, size=(count, 2))
    extent = rng.integers(1, 4, size=(count, 2))
    hi = np.minimum(lo + extent, size)
    rects = np.concatenate([lo, hi], axis=1).astype(float)
    start, goal = free_point(rng, size, rects, clearance), free_point(rng, size, rects, clearance)
    return psoviz.parse_scenario({
        "name": "random", "grid": size, "start": start.tolist(), "goal": goal.tolist(),
        "obstacles": [{"center": [(r[0] + r[2]) / 2, (r[1] + r[3]) / 2], "size": [r[2] - r[0], r[3] - r[1]]}
                      for r in rects],
        "robot": {"clearance": clearance},
        "pso": {"waypoints": int(rng.integers(1, 10)), "particles": 10},
    })


def free_point(rng: np.random.Generator, size: int, rects: np.ndarray, clearance: float) -> np.ndarray:
    while True:
        p = rng.uniform(clearance, size - clearance, 2)
        if not ((rects[:, :2] - clearance <= p) & (p <= rects[:, 2:] + clearance)).all(axis=1).any():
            return p


def swarm(rng: np.random.Generator, n: int, k: int, size: int) -> np.ndarray:
    """Waypoints on the integer grid (along edges and seams), halves, anywhere, and out of the world."""
    kind = rng.integers(0, 4, size=(n, k, 1))
    points = np.where(kind == 0, rng.integers(-1, size + 2, size=(n, k, 2)).astype(float),
                      np.where(kind == 1, rng.integers(-2, 2 * size + 3, size=(n, k, 2)) / 2,
                               rng.uniform(-1.0, size + 1.0, size=(n, k, 2))))
    # Axis-parallel runs: a waypoint that repeats one coordinate of the one before (or both).
    copy = rng.integers(0, 4, size=(n, k))
    for axis in (0, 1):
        take = (copy[:, 1:] == axis) | (copy[:, 1:] == 2)
        points[:, 1:, axis] = np.where(take, points[:, :-1, axis], points[:, 1:, axis])
    return points


def assert_same_terms(cost: PathCost, positions: np.ndarray) -> None:
    ours, oracle = cost.compiled(positions), cost.numpy(positions)
    for name in ("length", "collision", "bounds", "collision_free"):
        np.testing.assert_array_equal(getattr(ours, name), getattr(oracle, name), err_msg=name)
    np.testing.assert_allclose(ours.total, oracle.total, rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", range(40))
def test_the_compiled_cost_gives_the_numpy_bits_in_random_worlds(seed: int) -> None:
    rng = np.random.default_rng(seed)
    size = int(rng.integers(4, 13))
    scenario = world(rng, size, int(rng.integers(0, 9)), clearance=[0.0, 0.25][seed % 2])
    cost = PathCost(scenario)
    assert_same_terms(cost, swarm(rng, 200, scenario.pso.waypoints, size))


def test_some_random_worlds_have_seams_and_the_swarms_run_along_them() -> None:
    worlds = segments = 0
    for seed in range(40):  # the draws of the test above
        rng = np.random.default_rng(seed)
        size = int(rng.integers(4, 13))
        scenario = world(rng, size, int(rng.integers(0, 9)), clearance=[0.0, 0.25][seed % 2])
        cost = PathCost(scenario)
        paths = cost.paths(swarm(rng, 200, scenario.pso.waypoints, size))
        on = seam_length(paths[:, :-1], paths[:, 1:], cost.walls) > 0
        worlds, segments = worlds + on.any(), segments + on.sum()
    assert worlds >= 10 and segments >= 100


def test_many_obstacles_take_numpy_s_blocked_pairwise_sum() -> None:
    rng = np.random.default_rng(7)
    scenario = world(rng, 30, 60, clearance=0.0)  # 60 obstacles x up to 10 segments: over 128 a particle
    cost = PathCost(scenario.with_pso(waypoints=9))
    assert len(cost.rects) * 10 > 128
    assert_same_terms(cost, swarm(rng, 300, 9, 30))


def test_the_shipped_scenarios_get_the_numpy_bits() -> None:
    rng = np.random.default_rng(0)
    for name in ("three_obstacles", "narrow_gap", "trap", "scattered", "no_obstacle"):
        scenario = small_scenario(10, 10, name)
        box = scenario.free_box()
        assert_same_terms(PathCost(scenario), rng.uniform(box[:2] - 1, box[2:] + 1, (500, scenario.pso.waypoints, 2)))


def states(scenario: psoviz.Scenario) -> str:
    digest = hashlib.sha256()

    def observe(state) -> None:
        for array in (state.positions, state.velocities, state.costs, state.pbest_positions, state.pbest_costs):
            digest.update(np.ascontiguousarray(array).tobytes())

    psoviz.plan(scenario, seed=3, observers=[observe])
    return digest.hexdigest()


@pytest.mark.parametrize("scenario", [
    small_scenario(60, 80, "trap"),
    # Islands of five still colliding every five iterations: steps that restart some of them.
    small_scenario(40, 40, "narrow_gap", subswarms=8, merge_fraction=0.9, restart_every=5),
], ids=["trap", "restarts"])
def test_a_run_is_the_same_with_the_compiled_cost_and_with_numpy(monkeypatch: pytest.MonkeyPatch,
                                                                 scenario: psoviz.Scenario) -> None:
    monkeypatch.setattr(continuous, "COMPILED_FROM", 0)
    compiled = states(scenario)
    monkeypatch.setattr(continuous, "COMPILED_FROM", 10**30)
    monkeypatch.setattr(continuous, "_KERNELS", "psoviz.cost.not_loaded")
    monkeypatch.setattr(pso, "_COST_KERNELS", "not loaded")  # the move in numpy too (the kernels are loaded)
    assert states(scenario) == compiled


def test_the_cost_picks_by_problem_size() -> None:
    assert PathCost(small_scenario(100, 300)).tests < continuous.COMPILED_FROM
    assert PathCost(small_scenario(10_000, 300)).tests >= continuous.COMPILED_FROM


@pytest.mark.slow
@pytest.mark.parametrize(("particles", "loaded"), [(100, False), (10_000, True)])
def test_a_new_process_loads_numba_only_for_a_large_problem(particles: int, loaded: bool) -> None:
    code = ("import sys, psoviz; from psoviz.cost import make_cost; import numpy as np\n"
            "s = psoviz.load_scenario(sys.argv[1]).with_pso(particles=int(sys.argv[2]))\n"
            "c = make_cost(s); c(np.zeros((3, s.pso.waypoints, 2)))\n"
            "print('numba' in sys.modules, 'psoviz.cost._continuous_numba' in sys.modules)\n")
    from helpers import SCENARIOS

    out = subprocess.run([sys.executable, "-c", code, str(SCENARIOS / "three_obstacles.yaml"), str(particles)],
                         check=True, timeout=120, capture_output=True, text=True).stdout
    assert out.split() == [str(loaded)] * 2


@pytest.mark.parametrize(("gcpso", "subswarms"), [(True, 1), (False, 1), (True, 4), (False, 3)])
def test_the_compiled_move_gives_numpy_s_bits(monkeypatch: pytest.MonkeyPatch, gcpso: bool, subswarms: int) -> None:


    scenario = small_scenario(300, 50, "trap", gcpso=gcpso, subswarms=subswarms)
    settings, box = scenario.pso, scenario.free_box()
    cost = PathCost(scenario, compiled=False)
    state = pso.initialize(settings, cost, box, scenario.start, scenario.goal, np.random.default_rng(5))
    rng = np.random.default_rng(6)
    # Wild velocities and positions too: clamped at v_max and at the border, waypoints stopped.
    state = replace(state, velocities=rng.normal(0, 5, state.positions.shape),
                        pbest_positions=rng.uniform(box[:2] - 3, box[2:] + 3, state.positions.shape))
    limits = pso.SwarmLimits.of(settings, box, state.positions.shape)
    moves = []
    for loaded in (False, True):
        monkeypatch.setattr(pso, "_COST_KERNELS", "psoviz.cost._continuous_numba" if loaded else "not loaded")
        moves.append(pso.move(state, settings, 0.7, limits, np.random.default_rng(7), subswarms))
    for numpy_array, compiled_array in zip(*moves):
        np.testing.assert_array_equal(compiled_array, numpy_array)
    assert (moves[0][1] == 0).any() and (np.abs(moves[0][1]) == limits.velocity_high).any()


def test_segments_a_few_ulps_short_of_an_obstacle_get_the_numpy_bits() -> None:
    # Measured: a segment from far away that stops 1-3 ulps short of an edge is, in numpy's
    # rounding, inside the obstacle by ~1e-15 about one time in nine. The kernel skips rectangles
    # away from a segment's bounding box, so only beyond a margin (skipping from 0 fails here).
    rng = np.random.default_rng(11)
    cost = PathCost(small_scenario(10, 10, "three_obstacles").with_pso(waypoints=2))
    n = 4000
    x0, y0, x1, y1 = cost.rects[rng.integers(0, len(cost.rects), n)].T
    short = rng.integers(1, 4, n) * np.spacing(np.abs(cost.rects).max())
    side = rng.integers(0, 4, n)  # the edge approached: left, right, bottom, top
    far = rng.uniform(-40, 0, n)

    def across(lo, hi):
        return lo + rng.uniform(0.1, 0.9, n) * (hi - lo)

    near = np.stack([np.select([side == 0, side == 1], [x0 - short, x1 + short], across(x0, x1)),
                     np.select([side == 2, side == 3], [y0 - short, y1 + short], across(y0, y1))], axis=1)
    away = np.stack([np.select([side == 0, side == 1], [x0 + far, x1 - far], across(x0, x1)),
                     np.select([side == 2, side == 3], [y0 + far, y1 - far], across(y0, y1))], axis=1)
    positions = np.stack([away, near], axis=1)  # the segment between the two waypoints
    assert (interior_length(away[:, None], near[:, None], cost.rects, np.hypot(*(near - away).T)[:, None]) > 0).any()
    assert_same_terms(cost, positions)


@pytest.mark.parametrize(("gcpso", "subswarms"), [(True, 1), (False, 1), (True, 4), (False, 3)])
def test_the_compiled_iteration_gives_numpy_s_state(gcpso: bool, subswarms: int,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    scenario = small_scenario(300, 50, "trap", gcpso=gcpso, subswarms=subswarms)
    settings, box = scenario.pso, scenario.free_box()
    numpy_cost, compiled_cost = PathCost(scenario, compiled=False), PathCost(scenario, compiled=True)
    state = pso.initialize(settings, numpy_cost, box, scenario.start, scenario.goal, np.random.default_rng(5))
    rng = np.random.default_rng(6)
    # Wild velocities and personal bests (clamps, stopped waypoints), ties among the best costs.
    state = replace(state, velocities=rng.normal(0, 5, state.positions.shape),
                    pbest_positions=rng.uniform(box[:2] - 3, box[2:] + 3, state.positions.shape),
                    pbest_costs=np.where(rng.random(300) < 0.3, state.pbest_costs.min(), state.pbest_costs))
    for _ in range(3):
        with monkeypatch.context() as numpy_only:  # the move in numpy too (compiled_cost loaded the kernels)
            numpy_only.setattr(pso, "_COST_KERNELS", "not loaded")
            states = [pso.step(state, settings, numpy_cost, box, np.random.default_rng(state.iteration))]
        states.append(pso.step(state, settings, compiled_cost, box, np.random.default_rng(state.iteration)))
        for field in ("positions", "velocities", "costs", "pbest_positions", "pbest_costs", "pbest_lengths",
                      "pbest_collision_free", "subswarm"):
            np.testing.assert_array_equal(getattr(states[1], field), getattr(states[0], field), err_msg=field)
        for name in ("length", "collision", "bounds", "collision_free"):
            np.testing.assert_array_equal(getattr(states[1].terms, name), getattr(states[0].terms, name))
        assert states[1].gbest_index == states[0].gbest_index and states[1].events == states[0].events
        assert not states[1].positions.flags.writeable and not states[1].terms.length.flags.writeable
        state = states[0]


def test_without_a_writable_cache_the_kernels_go_uncached_with_a_warning(monkeypatch: pytest.MonkeyPatch) -> None:
    from psoviz import _numba_support

    def no_locator(**options):  # what numba's njit(cache=True) does with no writable cache directory
        def decorate(function):
            raise RuntimeError(f"cannot cache function {function.__name__!r}: no locator available for file")
        return decorate

    monkeypatch.setattr(_numba_support, "njit", no_locator)
    with pytest.warns(RuntimeWarning, match="numba cannot cache its kernels.*NUMBA_CACHE_DIR"):
        assert _numba_support._cache_found() is False
    monkeypatch.setattr(_numba_support, "CACHED", False)
    monkeypatch.setattr(continuous, "_KERNELS", "psoviz.cost.not_loaded")
    big = PathCost(small_scenario(10_000, 300))
    assert big.tests >= continuous.COMPILED_FROM and not big.use_compiled and big.compiled_world is None
