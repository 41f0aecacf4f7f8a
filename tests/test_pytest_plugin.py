"""The pytest plugin: a three-line golden test in a user's project records, compares and explains."""

from __future__ import annotations

import pytest

from helpers import SCENARIOS

pytest_plugins = ["pytester"]
pytestmark = pytest.mark.slow  # each case runs pytest in a process of its own

TEST_FILE = """
import psoviz

def test_planner_keeps_its_run(psoviz_golden):
    scenario = psoviz.load_scenario({scenario!r}).with_pso(particles=8, iterations=6, c1={c1})
    psoviz_golden(scenario)
"""


@pytest.fixture
def project(pytester: pytest.Pytester):
    def write(c1: float = 1.49445) -> None:
        pytester.makepyfile(test_mine=TEST_FILE.format(scenario=str(SCENARIOS / "one_obstacle.yaml"), c1=c1))
    write()
    pytester.write = write  # type: ignore[attr-defined]
    return pytester


def test_a_missing_golden_fails_with_the_command_that_records_it(project):
    run = project.runpytest_subprocess()
    run.assert_outcomes(failed=1)
    run.stdout.fnmatch_lines(["no psoviz golden *goldens/test_mine/test_planner_keeps_its_run.mcap;"
                              " record it with: pytest --psoviz-update-goldens"])


@pytest.mark.parametrize("how", ["option", "environment"])
def test_update_records_the_golden_and_the_next_run_matches_it(project, monkeypatch, how):
    if how == "option":
        written = project.runpytest_subprocess("--psoviz-update-goldens")
    else:
        monkeypatch.setenv("PSOVIZ_UPDATE_GOLDENS", "1")
        written = project.runpytest_subprocess()
        monkeypatch.delenv("PSOVIZ_UPDATE_GOLDENS")
    written.assert_outcomes(passed=1)
    written.stdout.fnmatch_lines(["*psoviz: 1 golden recording(s) written*"])
    golden = project.path / "goldens" / "test_mine" / "test_planner_keeps_its_run.mcap"
    assert golden.stat().st_size > 0
    assert not [p for p in golden.parent.iterdir() if p != golden], "a temporary file was left"
    project.runpytest_subprocess().assert_outcomes(passed=1)


def test_a_changed_run_fails_with_the_first_divergence_and_no_psoviz_frames(project):
    project.runpytest_subprocess("--psoviz-update-goldens").assert_outcomes(passed=1)
    project.write(c1=1.6)
    run = project.runpytest_subprocess()
    run.assert_outcomes(failed=1)
    out = run.stdout.str()
    assert "first divergence: iteration" in out and "scenario.pso.c1: 1.49445 vs 1.6" in out
    assert "record the golden again: pytest --psoviz-update-goldens" in out
    # The traceback ends in the user's test: psoviz's own frames are hidden.
    assert "psoviz_golden(scenario)" in out
    assert "pytest_plugin.py" not in out and "psoviz/testing.py" not in out


def test_tests_of_the_same_name_in_two_classes_and_alike_ids_get_goldens_of_their_own(pytester):
    pytester.makepyfile(test_names=f"""
import pytest, psoviz

def scenario(c1):
    return psoviz.load_scenario({str(SCENARIOS / "one_obstacle.yaml")!r}).with_pso(particles=8, iterations=4, c1=c1)

class TestA:
    def test_run(self, psoviz_golden):
        psoviz_golden(scenario(1.4))

class TestB:
    def test_run(self, psoviz_golden):
        psoviz_golden(scenario(1.6))

@pytest.mark.parametrize("label, c1", [("a/b", 1.3), ("a b", 1.7)])
def test_ids(psoviz_golden, label, c1):
    psoviz_golden(scenario(c1))
""")
    pytester.runpytest_subprocess("--psoviz-update-goldens").assert_outcomes(passed=4)
    goldens = sorted(p.name for p in (pytester.path / "goldens" / "test_names").iterdir())
    assert len(goldens) == 4, goldens
    pytester.runpytest_subprocess().assert_outcomes(passed=4)
