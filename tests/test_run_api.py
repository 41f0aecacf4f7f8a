"""psoviz.run_scenario: the `psoviz run` workflow as one API call."""

from __future__ import annotations

from pathlib import Path

import pytest

import psoviz
from psoviz.errors import InputError, NoPathError, UnreachableGoalError
from psoviz.run import RecordingOptions, run_scenario

from helpers import ROOT, SCENARIOS


def test_a_run_records_where_it_is_told_and_returns_the_files(tmp_path: Path) -> None:
    outcome = run_scenario(SCENARIOS / "one_obstacle.yaml", overrides={"particles": 8, "iterations": 5, "seed": None},
                           recording=RecordingOptions(out_dir=tmp_path, rrd=False, mcap=True))
    assert outcome.recordings == [tmp_path / "one_obstacle.mcap"] and outcome.recordings[0].exists()
    assert outcome.figures == [] and outcome.result.scenario.pso.particles == 8
    assert outcome.result.iterations == 5


def test_an_unreachable_goal_is_refused_before_anything_is_recorded(tmp_path: Path) -> None:
    with pytest.raises(UnreachableGoalError) as refused:
        run_scenario(ROOT / "tests" / "data" / "enclosed.yaml", recording=RecordingOptions(out_dir=tmp_path))
    assert isinstance(refused.value, NoPathError) and "enclosed.yaml: the goal cannot be reached" in str(refused.value)
    assert refused.value.scenario == psoviz.load_scenario(ROOT / "tests" / "data" / "enclosed.yaml").name
    assert not list(tmp_path.iterdir())


def test_figures_need_the_rerun_recording(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="render_figures needs the Rerun recording"):
        run_scenario(SCENARIOS / "one_obstacle.yaml", render_figures=True,
                     recording=RecordingOptions(out_dir=tmp_path, rrd=False))
