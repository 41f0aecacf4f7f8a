"""Optimizers inside psoviz: the interface, the registry, the built-in ones and a user's own."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import psoviz
from psoviz import optimizers
from psoviz.errors import InputError
from psoviz.optimizers import Problem

from helpers import ROOT, RandomSearch, small_scenario

BUILT_IN = ("psoviz", "paper", "pyswarms-global", "pyswarms-local")


@pytest.fixture
def quiet_pyswarms(tmp_path, monkeypatch) -> None:
    """For a test that uses pyswarms itself: its logging configured to change nothing, as psoviz does.

    Importing pyswarms, or making one of its objects, otherwise adds handlers to the root logger
    and writes report.log into the working directory.
    """
    from psoviz.optimizers.pyswarms_backend import QUIET_LOGGING_CONFIG

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("LOG_CFG", str(QUIET_LOGGING_CONFIG))


def test_every_built_in_optimizer_is_registered_and_psoviz_is_the_default() -> None:
    assert optimizers.names()[:4] == BUILT_IN and optimizers.DEFAULT == "psoviz"
    assert psoviz.plan(small_scenario(6, 3)).optimizer == {"name": "psoviz", "settings": {}}


@pytest.mark.parametrize("name", BUILT_IN)
def test_each_optimizer_is_a_function_of_the_seed(name: str) -> None:
    scenario = small_scenario(12, 15)
    a, b = (psoviz.plan(scenario, seed=3, optimizer=name) for _ in range(2))
    c = psoviz.plan(scenario, seed=4, optimizer=name)
    assert np.array_equal(a.final_state.positions, b.final_state.positions) and a.cost == b.cost
    assert not np.array_equal(a.final_state.positions, c.final_state.positions)
    assert a.optimizer["name"] == name and a.iterations == 15


def test_the_default_optimizer_is_psoviz_s_planner_draw_for_draw() -> None:
    scenario = small_scenario(10, 12)
    default, named = psoviz.plan(scenario, seed=5), psoviz.plan(scenario, seed=5, optimizer="psoviz")
    by_object = psoviz.plan(scenario, seed=5, optimizer=optimizers.PsovizPSO())
    for other in (named, by_object):
        assert np.array_equal(default.final_state.pbest_positions, other.final_state.pbest_positions)


def test_paper_is_one_gbest_swarm_with_gcpso_from_the_first_iteration() -> None:
    scenario = small_scenario(20, 30, subswarms=5)
    states: list[psoviz.SwarmState] = []
    result = psoviz.plan(scenario, seed=1, optimizer="paper", observers=[states.append])
    assert result.optimizer == {"name": "paper", "settings": {"subswarms": 1, "gcpso": True, "restart_every": 0,
                                                            "refine_every": 0}}
    assert all(not s.subswarm.any() for s in states)
    assert not any("merge" in e for s in states for e in s.events)
    assert states[-1].refinements == 0  # psoviz's local refinement is not the paper's
    assert len({s.rho for s in states}) > 1  # GCPSO's radius adapts
    psoviz_states: list[psoviz.SwarmState] = []
    psoviz.plan(scenario, seed=1, observers=[psoviz_states.append])
    assert psoviz_states[0].subswarm.max() == 4  # the default starts with islands
    assert psoviz_states[-1].refinements > 0  # and refines its leaders' paths


@pytest.mark.parametrize("name", ("pyswarms-global", "pyswarms-local"))
def test_pyswarms_leaves_the_callers_global_numpy_random_state_as_it_was(name: str) -> None:
    np.random.seed(1234)
    expected = np.random.random(3)
    np.random.seed(1234)
    psoviz.plan(small_scenario(8, 5), seed=0, optimizer=name)
    assert np.array_equal(np.random.random(3), expected)


@pytest.mark.parametrize("name", ("pyswarms-global", "pyswarms-local"))
def test_pyswarms_states_have_no_gcpso_radius_and_one_swarm(name: str) -> None:
    states: list[psoviz.SwarmState] = []
    psoviz.plan(small_scenario(8, 6), seed=0, optimizer=name, observers=[states.append])
    assert len(states) == 7 and all(np.isnan(s.rho) and not s.subswarm.any() for s in states)
    assert all(s.inertia == 0.729 for s in states)
    costs = [s.gbest_cost for s in states]
    assert costs == sorted(costs, reverse=True)  # a global best never gets worse


def test_pyswarms_local_follows_neighbourhood_bests_not_the_global_one() -> None:
    scenario = small_scenario(30, 20)
    local = psoviz.plan(scenario, seed=2, optimizer="pyswarms-local")
    star = psoviz.plan(scenario, seed=2, optimizer="pyswarms-global")
    # The same initial swarm (same draws), then different social terms.
    assert not np.array_equal(local.final_state.positions, star.final_state.positions)
    assert local.optimizer["settings"]["topology"] == "Ring" and star.optimizer["settings"]["topology"] == "Star"


def test_a_user_optimizer_object_is_planned_and_named_like_the_built_in_ones() -> None:
    result = psoviz.plan(small_scenario(10, 8), seed=0, optimizer=RandomSearch(radius=0.3))
    assert result.optimizer == {"name": "random-search", "settings": {"radius": 0.3}}
    assert result.iterations == 8 and result.to_dict()["optimizer"]["name"] == "random-search"


def test_a_registered_factory_is_planned_by_name() -> None:
    optimizers.register("test-random-search", RandomSearch)
    assert "test-random-search" in optimizers.names()
    assert psoviz.plan(small_scenario(6, 4), optimizer="test-random-search").optimizer["name"] == "random-search"


@pytest.mark.parametrize("bad, message", [
    ("nelder-mead", "optimizer: expected one of psoviz, paper, pyswarms-global, pyswarms-local"),
    (object(), "optimizer: expected an optimizer (name, settings(), initialize(), step())"),
    (42, "optimizer: expected an optimizer"),
])
def test_an_unknown_name_or_an_object_that_is_no_optimizer_is_refused_in_one_line(bad: Any, message: str) -> None:
    with pytest.raises(InputError) as refused:
        psoviz.plan(small_scenario(4, 2), optimizer=bad)
    assert message in str(refused.value) and "\n" not in str(refused.value)


def test_an_optimizer_that_returns_something_else_than_a_swarm_state_is_named() -> None:
    class Broken(RandomSearch):
        name = "broken"

        def step(self, problem: Problem, state: psoviz.SwarmState, rng: np.random.Generator) -> Any:
            return [1, 2, 3]

    with pytest.raises(InputError, match=r"optimizer 'broken' step\(\): expected a psoviz.SwarmState, got \[1, 2, 3\]"):
        psoviz.plan(small_scenario(4, 2), optimizer=Broken())


def test_built_in_names_cannot_be_taken() -> None:
    with pytest.raises(InputError, match="'paper' is built in"):
        optimizers.register("paper", RandomSearch)


@pytest.mark.parametrize("name, options", [
    ("global", {"c1": 1.49445, "c2": 1.49445, "w": 0.729}),
    ("local", {"c1": 1.49445, "c2": 1.49445, "w": 0.729, "k": 5, "p": 2}),
])
def test_a_pyswarms_step_is_one_iteration_of_pyswarms_own_optimizer_on_the_same_numbers(
    name: str, options: dict[str, float], quiet_pyswarms: None
) -> None:
    import pyswarms

    scenario = small_scenario(15, 1)
    states: list[psoviz.SwarmState] = []
    psoviz.plan(scenario, seed=9, optimizer=f"pyswarms-{name}", observers=[states.append])
    # The numbers psoviz seeds numpy's global generator with before initialize and before the step:
    draws = np.random.default_rng(9)
    first, second = int(draws.integers(0, 2**32)), int(draws.integers(0, 2**32))
    k = scenario.pso.waypoints
    box = scenario.free_box()
    bounds = (np.tile(box[:2], k), np.tile(box[2:], k))
    kind = pyswarms.single.GlobalBestPSO if name == "global" else pyswarms.single.LocalBestPSO
    theirs = kind(n_particles=15, dimensions=2 * k, options=dict(options), bounds=bounds)
    np.random.seed(first)
    theirs.reset()  # its constructor makes the swarm twice (base class and subclass): once more, from `first`
    assert np.array_equal(theirs.swarm.position.reshape(15, k, 2), states[0].positions)
    np.random.seed(second)
    cost = psoviz.cost.make_cost(scenario)
    # One iteration of their loop: evaluate, bests, then move (the move is psoviz's iteration 1).
    theirs.optimize(lambda x: cost(x.reshape(len(x), k, 2)).total, iters=1, verbose=False)
    assert np.array_equal(theirs.swarm.position.reshape(15, k, 2), states[1].positions)
    assert np.array_equal(theirs.swarm.velocity.reshape(15, k, 2), states[1].velocities)


def test_pyswarms_options_are_checked_by_name_and_against_the_swarm(tmp_path) -> None:
    from psoviz.optimizers import PyswarmsPSO

    with pytest.raises(InputError, match=r"pyswarms-global options: unknown 'k', expected some of \['c1', 'c2', 'w'\]"):
        PyswarmsPSO("global", options={"k": 3})
    with pytest.raises(InputError, match="expected 'global' or 'local', got 'ring'"):
        PyswarmsPSO("ring")
    tuned = psoviz.plan(small_scenario(8, 3), optimizer=PyswarmsPSO("local", options={"k": 3, "w": 0.6}))
    assert tuned.optimizer["settings"]["k"] == 3 and tuned.final_state.inertia == 0.6
    with pytest.raises(InputError, match="k = 5 neighbours needs at least that many particles, got pso.particles = 3"):
        psoviz.run_scenario(small_scenario(3, 3), optimizer="pyswarms-local",
                            recording=psoviz.RecordingOptions(out_dir=tmp_path))
    assert not list(tmp_path.iterdir())  # the files it had begun are gone


def test_the_example_of_an_own_optimizer_plans_and_records(tmp_path, capsys) -> None:
    import runpy

    example = runpy.run_path(str(ROOT / "examples" / "own_optimizer.py"))
    result = example["main"](tmp_path)
    assert result.optimizer["name"] == "constant-inertia-pso" and result.iterations == 80
    assert sorted(p.name for p in tmp_path.iterdir()) == ["three_obstacles.mcap", "three_obstacles.rrd"]
    assert "constant-inertia-pso: path" in capsys.readouterr().out


def test_the_registry_loads_no_optimizer_and_psoviz_s_own_runs_never_import_pyswarms() -> None:
    import subprocess
    import sys

    code = ("import sys, psoviz.optimizers; assert 'numpy' not in sys.modules; "
            "psoviz.plan(psoviz.load_scenario(sys.argv[1]).with_pso(iterations=2), optimizer='paper'); "
            "assert 'pyswarms' not in sys.modules")
    subprocess.run([sys.executable, "-c", code, str(ROOT / "scenarios" / "no_obstacle.yaml")], check=True,
                   capture_output=True, timeout=120)


@pytest.mark.parametrize("move, message", [
    (lambda x: x[:, :3], r"positions: expected \(particles, waypoints, 2\) = \(4, 8, 2\), got shape \(4, 3, 2\)"),
    (lambda x: np.full_like(x, np.nan), "positions: expected finite numbers, got 64 NaN or inf"),
])
def test_a_user_optimizer_s_bad_swarm_is_one_line_naming_what_is_wrong(move: Any, message: str) -> None:
    class Wild(RandomSearch):
        def step(self, problem: Problem, state: psoviz.SwarmState, rng: np.random.Generator) -> psoviz.SwarmState:
            x = move(np.array(state.positions))
            return optimizers.next_state(problem, state, x, np.zeros(problem.shape) if x.size == 64 else x)

    with pytest.raises(InputError, match=message):
        psoviz.plan(small_scenario(4, 2), optimizer=Wild())


def test_ctrl_c_inside_a_pyswarms_step_ends_the_run_and_still_restores_np_random(quiet_pyswarms, monkeypatch) -> None:
    from pyswarms.backend.topology import Star

    moves = {"count": 0}
    original = Star.compute_position

    def interrupted_third_move(self, *args, **kwargs):  # Ctrl-C while pyswarms holds numpy's global generator
        moves["count"] += 1
        if moves["count"] == 3:
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Star, "compute_position", interrupted_third_move)
    np.random.seed(99)
    expected = np.random.random(2)
    np.random.seed(99)
    result = psoviz.plan(small_scenario(8, 10), optimizer="pyswarms-global")
    assert result.interrupted and result.iterations == 2
    assert np.array_equal(np.random.random(2), expected)


def test_pyswarms_through_psoviz_leaves_logging_alone_and_writes_no_report_log(tmp_path) -> None:
    import subprocess
    import sys

    code = ("import logging, os, sys, psoviz; root = logging.getLogger(); before = (list(root.handlers), root.level); "
            "psoviz.plan(psoviz.load_scenario(sys.argv[1]).with_pso(particles=6, iterations=3), "
            "optimizer='pyswarms-local'); "
            "assert (list(root.handlers), root.level) == before, root.handlers; "
            "assert 'LOG_CFG' not in os.environ; assert os.listdir('.') == [], os.listdir('.')")
    subprocess.run([sys.executable, "-c", code, str(ROOT / "scenarios" / "no_obstacle.yaml")], check=True,
                   capture_output=True, timeout=120, cwd=tmp_path)
