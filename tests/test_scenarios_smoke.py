"""Every shipped scenario runs end to end and ends collision-free (short runs)."""

from __future__ import annotations

import pytest

from psoviz import load_scenario, plan

from helpers import SCENARIOS


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_scenario_plans_a_collision_free_path(path):
    scenario = load_scenario(path).with_pso(iterations=min(load_scenario(path).pso.iterations, 120))
    result = plan(scenario, seed=0)
    assert result.collision_free, f"{path.name}: {result.path.tolist()}"
    assert result.path_length >= result.optimal_length - 1e-9
    assert result.gap_percent < 25
