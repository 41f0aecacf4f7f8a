"""How the swarm searches worlds nobody tuned it for: detours of every size, restarts, the refinement.

Each mechanism was measured on benchmarks/random_worlds.py; these tests pin what it does, with
the exact optimum as the referee (never an input of the planner).
"""

from __future__ import annotations

import numpy as np
import pytest

from psoviz import load_scenario, parse_scenario, plan, pso, refinement
from psoviz.cost import make_cost
from psoviz.events import EventKind

from helpers import SCENARIOS

# Start and goal 0.35 apart in a 35 x 13 world (the kind of a random world where the planner of
# psoviz 0.x ended 33-135 % above the optimum in most seeds: every initial detour world-sized).
SHORT_HOP = {
    "name": "short_hop", "grid": [35, 13], "start": [28.6, 1.25], "goal": [28.55, 0.9],
    "obstacles": [{"center": [30, 6], "size": [2, 3]}, {"center": [4.5, 2.5], "size": [4, 2]},
                  {"center": [21, 0.5], "size": [1, 1]}],
}


def short_hop():
    return parse_scenario(SHORT_HOP, source="short_hop")


@pytest.mark.parametrize("seed", [0, 2, 3])
def test_a_short_hop_in_a_big_world_is_pulled_tight(seed):
    result = plan(short_hop(), seed=seed)
    assert result.collision_free
    assert result.gap_percent < 1.0


def test_the_initial_swarm_holds_detours_at_the_scale_of_a_short_hop():
    scenario = short_hop()
    settings = scenario.pso
    state = pso.initialize(settings, make_cost(scenario), scenario.free_box(), np.array(scenario.start),
                           np.array(scenario.goal), np.random.default_rng(0))
    hop = float(np.hypot(*np.subtract(scenario.goal, scenario.start)))
    assert np.count_nonzero(state.terms.length < 5 * hop) >= settings.particles // 10
    assert state.terms.length.max() > 20 * hop  # and detours across the world too


def run_states(scenario):
    states = []
    plan(scenario, observers=[states.append])
    return states


def test_an_island_still_colliding_starts_again_from_fresh_paths_and_the_leaders_island_never_does():
    scenario = load_scenario(SCENARIOS / "narrow_gap.yaml").with_pso(
        particles=40, iterations=40, subswarms=8, merge_fraction=0.9, restart_every=5,
        refine_every=0)  # a refinement on a restart's iteration would move the fresh leaders' pbests
    states = run_states(scenario)
    restarts = [s for s in states if any(e.kind is EventKind.RESTART for e in s.events)]
    assert restarts, "some island of five particles should still collide after five iterations"
    for state in restarts:
        before = states[state.iteration - 1]
        leaders = pso._leaders(before.pbest_costs, 8)
        stuck = {int(i) for i in np.flatnonzero(~before.pbest_collision_free[leaders])}
        stuck.discard(int(before.subswarm[before.gbest_index]))
        restarted = np.isin(state.subswarm, list(stuck))
        assert restarted.any()
        # Forgotten personal bests: each restarted particle's is where it was drawn afresh.
        assert np.array_equal(state.pbest_positions[restarted], state.positions[restarted])
        assert state.gbest_cost <= before.gbest_cost  # the global best is never forgotten
    assert all(b.gbest_cost >= a.gbest_cost for a, b in zip(states[1:], states))


def test_no_restart_when_restart_every_is_zero():
    scenario = load_scenario(SCENARIOS / "narrow_gap.yaml").with_pso(
        particles=40, iterations=20, subswarms=8, merge_fraction=0.9, restart_every=0)
    assert not any(e.kind is EventKind.RESTART for s in run_states(scenario) for e in s.events)


def test_the_merged_swarm_refines_with_gcpsos_initial_radius():
    scenario = load_scenario(SCENARIOS / "three_obstacles.yaml").with_pso(particles=20, iterations=50)
    states = run_states(scenario)
    merged = next(s for s in states if any(e.kind is EventKind.MERGE for e in s.events))
    initial = scenario.pso.rho * float(np.ptp(scenario.free_box().reshape(2, 2), axis=0).max())
    assert states[merged.iteration - 1].rho < initial  # the islands' perturbations shrank it
    assert merged.rho == pytest.approx(initial)


# Two walls meeting corner to corner at (5, 5) close the lower-left room: its only way out is
# through that point (legal: a path may pass through a corner), a passage of zero width.
PINCH = {
    "name": "pinch", "grid": [10, 10], "start": [4.5, 1.0], "goal": [9.0, 5.5],
    "obstacles": [{"center": [2.5, 6.5], "size": [5, 3]}, {"center": [6.5, 2.5], "size": [3, 5]}],
}


@pytest.mark.parametrize("seed", [0, 1])
def test_the_refinement_threads_a_point_where_two_obstacles_touch(seed):
    scenario = parse_scenario(PINCH, source="pinch").with_pso(particles=40, iterations=100)
    states = run_states(scenario.with_pso(seed=seed))
    assert states[-1].gbest_collision_free
    last = states[-1]
    assert last.refinements == sum(int(e.split()[1]) for s in states for e in s.events if e.kind is EventKind.REFINE)
    assert last.refinements > 0
    without = plan(scenario.with_pso(seed=seed, refine_every=0))
    assert not without.collision_free  # the swarm alone reaches the point only by chance
    assert plan(scenario.with_pso(seed=seed)).gap_percent < 1.0


def test_a_refinement_moves_one_waypoint_onto_the_corner_a_path_wraps_and_only_if_the_cost_drops():
    scenario = parse_scenario(PINCH, source="pinch")
    cost = make_cost(scenario)
    corners = refinement.obstacle_corners(cost)
    # Eight waypoints on the way out of the room, the fourth 0.05 off the pinch: it collides.
    path = np.linspace([4.5, 1.0], [9.0, 5.5], 10)[1:-1]
    path[:4] = np.linspace([4.6, 2.0], [4.95, 4.95], 4)
    path[4:] = np.linspace([6.0, 5.1], [8.5, 5.4], 4)
    before = cost(path[None])
    assert not before.collision_free[0]
    refined = refinement.refine(path[None], before.total, cost, corners)
    assert refined.improved[0] and refined.collision_free[0]
    moved = np.flatnonzero(np.any(refined.positions[0] != path, axis=1))
    assert moved.tolist() == [3] and np.allclose(refined.positions[0, 3], [5.0, 5.0])
    again = refinement.refine(refined.positions, refined.costs, cost, corners)
    assert again.costs[0] <= refined.costs[0]
    assert not refinement.refine(refined.positions, refined.costs - 1e3, cost, corners).improved[0]
