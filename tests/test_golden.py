"""The golden recordings: each paper scenario, re-run today, is still the run recorded in recordings/golden/.

After an intended change of behaviour: ``python -m psoviz.testing regenerate``, then commit
recordings/golden/.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from psoviz.formats.mcap import schema as S
from psoviz.testing import (
    GOLDEN_DIR,
    GOLDEN_PSO,
    GOLDEN_SCENARIOS,
    REGENERATE_COMMAND,
    assert_matches_golden,
    golden_path,
    golden_scenario,
    main,
)
from psoviz.formats.mcap.reader import mcap_info


@pytest.mark.parametrize("name", GOLDEN_SCENARIOS)
def test_each_paper_scenario_still_runs_as_its_golden_recording(name: str, psoviz_golden) -> None:
    # psoviz's own pytest plugin: `pytest --psoviz-update-goldens -k golden` records them again.
    psoviz_golden(golden_scenario(name), golden=golden_path(name))


def test_the_goldens_are_the_paper_scenarios_small_enough_for_git() -> None:
    sizes = {name: golden_path(name).stat().st_size for name in GOLDEN_SCENARIOS}
    assert sum(sizes.values()) <= 10_000_000, sizes
    info = mcap_info(golden_path("three_obstacles"))
    assert (info["scenario"], info["particles"], info["iteration_limit"]) == (
        "three_obstacles", GOLDEN_PSO["particles"], GOLDEN_PSO["iterations"])
    assert info["record_every"] == 1 and info["complete"]


def test_a_changed_algorithm_parameter_fails_the_golden_test_with_a_readable_first_divergence(tmp_path: Path) -> None:
    with pytest.raises(AssertionError) as failure:
        assert_matches_golden("one_obstacle", tmp_path, c1=1.6)
    message = str(failure.value)
    assert re.search(rf"first divergence: iteration \d+, particle \d+, {S.TOPIC_SWARM} positions\[\d+\]\.[xy]: ", message)
    assert "differences by field" in message
    assert "scenario.pso.c1: 1.49445 vs 1.6" in message
    assert message.rstrip().endswith(REGENERATE_COMMAND)


def test_a_missing_golden_names_the_command_that_records_it(tmp_path: Path) -> None:
    with pytest.raises(AssertionError, match="python -m psoviz.testing regenerate"):
        assert_matches_golden("no_obstacle", tmp_path, golden_dir=tmp_path / "empty")


def test_regenerating_writes_the_same_bytes_twice(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["regenerate", "--out", str(tmp_path / "one"), "no_obstacle"]) == 0
    assert main(["regenerate", "--out", str(tmp_path / "two"), "no_obstacle"]) == 0
    assert (tmp_path / "one" / "no_obstacle.mcap").read_bytes() == (tmp_path / "two" / "no_obstacle.mcap").read_bytes()
    assert "no_obstacle.mcap" in capsys.readouterr().out
    assert GOLDEN_DIR.name == "golden" and GOLDEN_DIR.parent.name == "recordings"


def test_regenerate_refuses_an_unknown_golden(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["regenerate", "--out", "/nonexistent", "nowhere"])
    assert exit_.value.code == 2 and "not a golden: nowhere" in capsys.readouterr().err
