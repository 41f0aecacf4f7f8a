"""The PSO core: invariants that hold for any scenario, determinism, and the paper's equations."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dataclasses import replace

from psoviz import load_scenario, parse_scenario, plan, pso
from psoviz.cost import PathCost
from psoviz.events import EventKind
from psoviz.geometry import CONTACT_TOLERANCE, path_collision_length

from helpers import SCENARIOS


@st.composite
def scenarios(draw):
    """Small random worlds: a few cells, start and goal in free corners, a short run."""
    size = draw(st.integers(6, 12))
    cells = draw(st.lists(st.tuples(st.integers(1, size - 2), st.integers(1, size - 2)), max_size=6, unique=True))
    return parse_scenario({
        "name": "random",
        "grid": size,
        "start": [0.5, 0.5],
        "goal": [size - 0.5, size - 0.5],
        "obstacles": [{"center": [x + 0.5, y + 0.5]} for x, y in cells],
        "pso": {
            "particles": draw(st.integers(2, 12)),
            "iterations": draw(st.integers(1, 25)),
            "waypoints": draw(st.integers(1, 6)),
            "gcpso": draw(st.booleans()),
            "restart_every": draw(st.integers(0, 8)),
            "seed": draw(st.integers(0, 2**31)),
        },
    })


def run_states(scenario, **kwargs):
    states = []
    result = plan(scenario, observers=[states.append], **kwargs)
    return result, states


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios())
def test_personal_bests_never_get_worse_but_by_a_restart_and_the_global_best_is_the_best_of_them(scenario):
    _, states = run_states(scenario)
    restarted = False
    for before, after in zip(states, states[1:]):
        worse = after.pbest_costs > before.pbest_costs
        if worse.any():  # only a restarted island forgets: its pbests are its fresh positions
            assert any(e.kind is EventKind.RESTART for e in after.events)
            assert np.array_equal(after.pbest_positions[worse], after.positions[worse])
            restarted = True
        assert after.gbest_cost <= before.gbest_cost
    for state in states:
        assert state.gbest_cost == state.pbest_costs.min()
        if not restarted:
            # a personal best is no worse than the best position the particle has visited
            visited_best = np.minimum.accumulate([s.costs for s in states[: state.iteration + 1]], axis=0)[-1]
            assert np.all(state.pbest_costs <= visited_best)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios())
def test_a_path_reported_collision_free_is_and_is_never_shorter_than_the_optimum(scenario):
    result, _ = run_states(scenario)
    inside, outside = path_collision_length(result.path, scenario.obstacle_bounds(), scenario.free_box())
    assert result.collision_free == (inside <= CONTACT_TOLERANCE and outside <= CONTACT_TOLERANCE)
    if result.collision_free:
        assert result.path_length >= result.optimal_length - 1e-9
    assert result.path[0].tolist() == list(scenario.start) and result.path[-1].tolist() == list(scenario.goal)


@settings(max_examples=15, deadline=None)
@given(scenarios())
def test_particles_stay_in_the_world_and_velocities_within_the_clamp(scenario):
    _, states = run_states(scenario)
    box = scenario.free_box()
    v_max = scenario.pso.velocity_clamp * (box[2:] - box[:2])
    for state in states:
        assert np.all(state.positions >= box[:2]) and np.all(state.positions <= box[2:])
        assert np.all(np.abs(state.velocities) <= v_max + 1e-12)


def test_the_same_seed_gives_the_same_run_and_another_seed_another():
    scenario = load_scenario(SCENARIOS / "three_obstacles.yaml").with_pso(particles=30, iterations=40)
    first, a = run_states(scenario, seed=7)
    second, b = run_states(scenario, seed=7)
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert np.array_equal(x.positions, y.positions) and np.array_equal(x.velocities, y.velocities)
    assert np.array_equal(first.path, second.path)
    _, c = run_states(scenario, seed=8)
    assert not np.array_equal(a[1].positions, c[1].positions)


def test_snapshots_are_immutable():
    _, states = run_states(load_scenario(SCENARIOS / "one_obstacle.yaml").with_pso(particles=5, iterations=2))
    with pytest.raises(ValueError):
        states[0].positions[0, 0, 0] = 1.0
    with pytest.raises(AttributeError):
        states[0].iteration = 5


def test_the_cost_of_a_free_path_is_its_length_and_a_collision_costs_more():
    scenario = load_scenario(SCENARIOS / "one_obstacle.yaml")
    cost = PathCost(scenario)
    below = np.array([[[4.0, 3.0]]])  # the optimum's corner
    through = np.array([[[3.5, 3.5]]])  # the obstacle's centre
    free, hit = cost(below), cost(through)
    assert free.total[0] == pytest.approx(12.816, abs=5e-4) and free.collision_free[0]
    assert hit.collision[0] > scenario.pso.infeasible_offset and not hit.collision_free[0]
    assert hit.total[0] > free.total[0]


def test_the_global_best_particle_is_perturbed_around_the_global_best_eq_5():
    """eq. (5): from rest, the gbest particle lands within rho of gbest (per coordinate), whatever its position."""
    scenario = load_scenario(SCENARIOS / "no_obstacle.yaml").with_pso(particles=10)
    settings, bounds = scenario.pso, scenario.free_box()
    cost, rng = PathCost(scenario), np.random.default_rng(0)
    state = pso.initialize(settings, cost, bounds, scenario.start, scenario.goal, rng)
    state = replace(state, velocities=np.zeros_like(state.velocities), rho=0.25)
    tau = state.gbest_index
    moved = pso.step(state, settings, cost, bounds, rng)
    assert np.all(np.abs(moved.positions[tau] - state.gbest_position) <= 0.25)
    assert np.any(moved.positions[tau] != state.gbest_position)
    without = pso.step(state, replace(settings, gcpso=False), cost, bounds, np.random.default_rng(1))
    assert np.array_equal(without.positions[tau], state.positions[tau])  # at its pbest, at rest: stays


def test_rho_halves_after_repeated_failures_of_the_perturbation():
    scenario = load_scenario(SCENARIOS / "no_obstacle.yaml").with_pso(particles=20, iterations=200)
    _, states = run_states(scenario)
    events = " ".join(e for s in states for e in s.events)
    assert "rho halved" in events
    rhos = [s.rho for s in states]
    assert min(rhos) < rhos[0]


def test_a_converged_swarm_stops_early_with_the_reason():
    scenario = load_scenario(SCENARIOS / "no_obstacle.yaml").with_pso(iterations=1000, patience=20, epsilon=1e-6)
    result = plan(scenario)
    assert result.stop_reason == "converged" and result.iterations < 1000


def test_expert_input_seeds_the_swarm_with_the_exact_optimum():
    scenario = load_scenario(SCENARIOS / "big_grid.yaml").with_pso(init="expert", particles=10, iterations=5)
    result = plan(scenario)
    assert result.collision_free
    assert result.path_length == pytest.approx(result.optimal_length, rel=1e-9)


def test_the_default_initialization_uses_no_planner():
    """A random start: the initial global best is not already the optimum on a hard map."""
    scenario = load_scenario(SCENARIOS / "big_grid.yaml").with_pso(particles=20, iterations=1)
    _, states = run_states(scenario)
    assert states[0].gbest_length > 1.01 * plan(scenario).optimal_length


def test_sub_swarms_follow_their_own_best_then_merge_into_one_gbest_swarm():
    scenario = load_scenario(SCENARIOS / "two_obstacles.yaml").with_pso(
        particles=12, iterations=20, subswarms=4, merge_fraction=0.5
    )
    _, states = run_states(scenario)
    assert states[0].subswarm.tolist() == [0, 1, 2, 3] * 3
    merged = [s.iteration for s in states if any(e.startswith("merge:") for e in s.events)]
    assert merged == [10]
    assert all(s.subswarm.any() for s in states[:10]) and not any(s.subswarm.any() for s in states[10:])
    assert states[10].metrics["subswarms"] == 1 and states[0].metrics["subswarms"] == 4


def test_one_sub_swarm_is_the_papers_single_gbest_swarm():
    scenario = load_scenario(SCENARIOS / "two_obstacles.yaml").with_pso(particles=12, iterations=20, subswarms=1)
    _, states = run_states(scenario)
    assert not any(s.subswarm.any() for s in states)
    assert not any(e.startswith("merge:") for s in states for e in s.events)


def test_more_sub_swarms_than_particles_means_one_particle_each():
    scenario = load_scenario(SCENARIOS / "one_obstacle.yaml").with_pso(particles=5, iterations=4, subswarms=20)
    _, states = run_states(scenario)
    assert states[0].subswarm.tolist() == [0, 1, 2, 3, 4]


def test_snapshots_stay_read_only_even_for_an_observer_that_tries_to_unlock_them():
    _, states = run_states(load_scenario(SCENARIOS / "one_obstacle.yaml").with_pso(particles=6, iterations=2))
    # The next step reads them, other observers read them, the island layout is shared by runs.
    for state in (states[0], states[-1]):
        for array in (state.positions, state.velocities, state.costs, state.pbest_positions,
                      state.pbest_costs, state.pbest_lengths, state.subswarm):
            with pytest.raises(ValueError):
                array.setflags(write=True)


def test_a_sub_swarm_whose_costs_are_all_infinite_is_led_by_its_own_first_particle():
    costs = np.array([1.0, np.inf, 3.0, np.inf, 0.5, np.inf])  # sub-swarm 1: particles 1, 3 and 5
    assert pso._leaders(costs, 2).tolist() == [4, 1]
    assert pso._leaders(costs[:5], 2).tolist() == [4, 1]  # sub-swarms of unequal size


def test_a_run_does_not_depend_on_what_ran_before_it_in_the_process():
    # A world whose box starts at -0.0 (clearance -0.0) clips waypoints to -0.0; cached clamp
    # limits of an earlier box at +0.0 must not be taken for it.
    data = yaml.safe_load((SCENARIOS / "three_obstacles.yaml").read_text())

    def positions(clearance: float) -> np.ndarray:
        scenario = parse_scenario(dict(data, robot={"clearance": clearance})).with_pso(
            iterations=30, velocity_clamp=0.5, particles=40)
        return np.stack([s.positions for s in run_states(scenario)[1]])

    positive = positions(0.0)
    negative = positions(-0.0)
    assert np.array_equal(positive, negative)  # the same values ...
    assert np.signbit(negative[negative == 0]).any() and not np.signbit(positive[positive == 0]).any()  # ... bits of their own
