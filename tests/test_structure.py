"""The core's own house rules: a light numpy-only core, the public names, settings declared once.

(The import graph's rules, for the whole package, are in test_architecture.py.)"""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import pytest

import psoviz
from psoviz.scenario import PSOSettings
from psoviz.scenario_yaml import parse_scenario


def test_importing_the_core_loads_neither_yaml_nor_scipy() -> None:
    code = "import psoviz.pso, sys; assert 'yaml' not in sys.modules and 'scipy' not in sys.modules, sorted(sys.modules)"
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=60)


def test_every_public_name_of_the_package_still_resolves() -> None:
    for name in psoviz.__all__:
        assert getattr(psoviz, name) is not None, name
    with pytest.raises(AttributeError):
        psoviz.no_such_name  # noqa: B018


def test_every_pso_setting_is_a_yaml_key_with_its_default_and_parser() -> None:
    keys = {f.metadata.get("key", f.name) for f in dataclasses.fields(PSOSettings)}
    assert len(keys) == len(dataclasses.fields(PSOSettings)) - 1  # inertia: {start, end} fills two fields
    assert all("parse" in f.metadata for f in dataclasses.fields(PSOSettings))
    data = {"name": "k", "grid": 10, "start": [0.5, 0.5], "goal": [9.5, 9.5], "pso": {}}
    assert parse_scenario(data).pso == PSOSettings()


def test_the_submodules_are_attributes_of_the_package_as_before() -> None:
    code = "import psoviz; assert psoviz.planner.versions()['psoviz'] and psoviz.cost.make_cost and psoviz.pso.step"
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=60)
