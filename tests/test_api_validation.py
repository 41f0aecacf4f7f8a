"""The Python API validates like the file: every way of building a scenario raises the same psoviz errors."""

from __future__ import annotations

import pytest

import psoviz
from helpers import SCENARIOS


@pytest.fixture(scope="module")
def scenario() -> psoviz.Scenario:
    return psoviz.load_scenario(SCENARIOS / "one_obstacle.yaml")


@pytest.mark.parametrize("changes, field", [
    ({"particles": 0}, "pso.particles"),
    ({"iterations": -1}, "pso.iterations"),
    ({"waypoints": 2.5}, "pso.waypoints"),
    ({"c1": "abc"}, "pso.c1"),
    ({"c2": float("nan")}, "pso.c2"),
    ({"mode": "teleport"}, "pso.mode"),
    ({"velocity_clamp": -1}, "pso.velocity_clamp"),
    ({"inertia": "fast"}, "pso.inertia"),
])
def test_with_pso_refuses_what_the_file_would_refuse(scenario, changes, field):
    with pytest.raises(psoviz.ScenarioError, match=field.replace(".", r"\.")) as refused:
        scenario.with_pso(**changes)
    assert "\n" not in str(refused.value) and len(str(refused.value)) <= 300


def test_with_pso_takes_the_inertia_as_the_file_spells_it(scenario):
    constant = scenario.with_pso(inertia=0.5)
    assert (constant.pso.inertia_start, constant.pso.inertia_end) == (0.5, 0.5)
    falling = scenario.with_pso(inertia={"start": 0.8, "end": 0.3})
    assert (falling.pso.inertia_start, falling.pso.inertia_end) == (0.8, 0.3)


def test_an_unknown_setting_gets_the_files_did_you_mean(scenario):
    with pytest.raises(psoviz.ScenarioError, match="did you mean 'particles'"):
        scenario.with_pso(particels=10)


def test_settings_built_directly_are_validated_too():
    with pytest.raises(psoviz.ScenarioError, match=r"pso\.particles"):
        psoviz.PSOSettings(particles=0)


def test_an_observer_can_stop_a_run_cleanly(scenario, tmp_path):
    seen = []

    def enough_after_five(state) -> None:
        seen.append(state.iteration)
        if state.iteration == 5:
            raise psoviz.StopRun("seen enough")

    from psoviz.testing import record_mcap

    result = record_mcap(scenario.with_pso(particles=10, iterations=50), tmp_path / "stopped.mcap",
                         observers=[enough_after_five])
    assert seen[-1] == 5 and result.iterations == 5
    assert result.stop_reason == "stopped: seen enough"
    assert "StopRun" not in result.stop_reason
    from psoviz.formats.info import recording_info

    info = recording_info(tmp_path / "stopped.mcap")
    assert info["stop_reason"] == "stopped: seen enough" and info["iterations"] == 5
    assert info["status"] != "interrupted"
