"""How the swarm searches worlds nobody tuned it for: detours of every size, restarts, the refinement.

Each mechanism was measured on benchmarks/random_worlds.py; these tests pin what it does, with
the exact optimum as the referee (never an input of the planner).
"""

from __future__ import annotations

import numpy as np
import pytest

from psoviz import load_scenario, parse_scenario, plan, pso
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
        particles=40, iterations=40, subswarms=8, merge_fraction=0.9, restart_every=5)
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
