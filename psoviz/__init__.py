"""psoviz: a visual debugger and recorder for PSO path planning.

Example::

    import psoviz
    scenario = psoviz.load_scenario("scenarios/three_obstacles.yaml")
    result = psoviz.plan(scenario, seed=0)
    print(result.path_length, result.optimal_length, result.gap_percent)
"""

from ._version import __version__
from .errors import InputError, NoAdapterError, NoPathError, PsovizError, RecordingError, RenderError, ScenarioError
from .planner import Observer, Result, RunInfo, plan
from .pso import SwarmState
from .reference import Optimum, grid_optimum, optimum_for, visibility_optimum
from .scenario import Obstacle, PSOSettings, Scenario, load_scenario, parse_scenario

__all__ = [
    "__version__",
    "InputError",
    "NoAdapterError",
    "NoPathError",
    "Observer",
    "Obstacle",
    "Optimum",
    "PSOSettings",
    "PsovizError",
    "RecordingError",
    "RenderError",
    "Result",
    "RunInfo",
    "Scenario",
    "ScenarioError",
    "SwarmState",
    "grid_optimum",
    "load_scenario",
    "optimum_for",
    "parse_scenario",
    "plan",
    "visibility_optimum",
]
