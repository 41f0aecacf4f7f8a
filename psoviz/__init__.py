"""psoviz: a visual debugger and recorder for PSO path planning.

Example::

    import psoviz
    scenario = psoviz.load_scenario("scenarios/three_obstacles.yaml")
    result = psoviz.plan(scenario, seed=0)
    print(result.path_length, result.optimal_length, result.gap_percent)

The names below are imported on first use (module ``__getattr__``), so that importing one
module, e.g. the numpy-only core ``psoviz.pso``, loads neither YAML nor scipy.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import TYPE_CHECKING, Any

from ._version import __version__

# public name -> the module that defines it
_EXPORTS = {
    "InputError": "errors", "NoAdapterError": "errors", "NoPathError": "errors", "PsovizError": "errors",
    "RecordingError": "errors", "RenderError": "errors", "ScenarioError": "errors",
    "Observer": "planner", "Result": "planner", "RunInfo": "planner", "StopRun": "planner", "plan": "planner",
    "SwarmState": "pso",
    "Recording": "recording",
    "RecordingOptions": "run", "RunOutcome": "run", "run_scenario": "run",
    "resume": "resumption",
    "Optimum": "reference", "grid_optimum": "reference", "optimum_for": "reference",
    "visibility_optimum": "reference",
    "Obstacle": "scenario", "PSOSettings": "scenario", "Scenario": "scenario",
    "load_scenario": "scenario_yaml", "parse_scenario": "scenario_yaml",
}

__all__ = ["__version__", *sorted(_EXPORTS)]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        # A submodule is an attribute of the package too, loaded on first use (psoviz.planner.versions()).
        if not name.startswith("_") and importlib.util.find_spec(f"{__name__}.{name}") is not None:
            return importlib.import_module(f".{name}", __name__)
        raise AttributeError(f"module 'psoviz' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # once: later lookups do not come here
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


if TYPE_CHECKING:  # for type checkers and IDEs: the same names, imported eagerly
    from .errors import InputError, NoAdapterError, NoPathError, PsovizError, RecordingError, RenderError, ScenarioError
    from .planner import Observer, Result, RunInfo, StopRun, plan
    from .pso import SwarmState
    from .recording import Recording
    from .reference import Optimum, grid_optimum, optimum_for, visibility_optimum
    from .resumption import resume
    from .run import RecordingOptions, RunOutcome, run_scenario
    from .scenario import Obstacle, PSOSettings, Scenario
    from .scenario_yaml import load_scenario, parse_scenario
