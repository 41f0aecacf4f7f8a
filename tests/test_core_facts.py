"""Facts the core stores rather than infers: the cost's collision verdict, the run's limits."""

from __future__ import annotations

import numpy as np

from psoviz import parse_scenario, pso
from psoviz.cost import make_cost


def test_a_colliding_global_best_is_not_collision_free_even_when_its_penalty_vanishes_in_the_total() -> None:
    scenario = parse_scenario({
        "name": "faint", "grid": 10, "start": [0.5, 5], "goal": [9.5, 5],
        "obstacles": [{"center": [5, 5], "size": [1, 1]}],
        "pso": {"particles": 1, "waypoints": 1, "penalty": 1e-300, "infeasible_offset": 0},
    })
    cost = make_cost(scenario)
    through = np.array([[[5.0, 5.0]]])  # straight through the obstacle
    state = pso.initialize(scenario.pso, cost, scenario.free_box(), scenario.start, scenario.goal,
                           np.random.default_rng(0), seed_positions=through)
    assert state.gbest_cost == state.gbest_length  # the penalty is below the total's last bit
    assert not state.gbest_collision_free and not state.terms.collision_free[0]


def test_the_limits_are_built_once_and_step_gives_the_same_state_with_or_without_them() -> None:
    scenario = parse_scenario({"name": "l", "grid": 10, "start": [0.5, 0.5], "goal": [9.5, 9.5],
                               "pso": {"particles": 12, "waypoints": 3}})
    cost, box, settings = make_cost(scenario), scenario.free_box(), scenario.pso
    state = pso.initialize(settings, cost, box, scenario.start, scenario.goal, np.random.default_rng(3))
    limits = pso.SwarmLimits.of(settings, box, state.positions.shape)
    given = pso.step(state, settings, cost, box, np.random.default_rng(4), limits)
    built = pso.step(state, settings, cost, box, np.random.default_rng(4))
    assert np.array_equal(given.positions, built.positions) and np.array_equal(given.velocities, built.velocities)
    assert not limits.upper.flags.writeable and limits.upper.shape == state.positions.shape
