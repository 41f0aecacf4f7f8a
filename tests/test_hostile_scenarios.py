"""Hostile scenario files end fast with exit 2 and one short line naming the file and field, never a traceback."""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import time

import pytest

from helpers import SCENARIOS

pytestmark = pytest.mark.slow

BASE = "grid: 10\nstart: [0.5, 0.5]\ngoal: [9.5, 9.5]\n"


def _bomb(depth: int = 8) -> str:
    """A billion-laughs list: 9**depth strings through aliases, a few hundred bytes of YAML."""
    parts = ['&a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    parts += [f"&a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, depth + 1)]
    return "[" + ", ".join(parts) + "]"


def _limited_memory() -> None:
    limit = 3 * 1024**3  # a defect must fail the test, not take the machine down
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


def _psoviz(*args: str, timeout: float = 30) -> tuple[subprocess.CompletedProcess, float]:
    began = time.monotonic()
    try:
        done = subprocess.run([sys.executable, "-m", "psoviz", *args], capture_output=True, text=True,
                              timeout=timeout, preexec_fn=_limited_memory)
    except subprocess.TimeoutExpired:
        pytest.fail(f"psoviz {' '.join(args)} ran past {timeout} s")
    return done, time.monotonic() - began


def _assert_one_line_error(done: subprocess.CompletedProcess, *mentions: str) -> str:
    assert "Traceback" not in done.stderr, done.stderr[-2000:]
    assert done.returncode == 2, (done.returncode, done.stderr[-2000:])
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr[-2000:]
    assert len(lines[0]) <= 300, lines[0][:400]
    assert lines[0].startswith("psoviz: error: ")
    for text in mentions:
        assert text in lines[0], lines[0]
    return lines[0]


HOSTILE = {
    "deep nesting": ("name: deep\ngrid: 10\ngoal: [9.5, 9.5]\nstart: " + "[" * 1000 + "]" * 1000 + "\n", "start"),
    "an integer too large for a float": ("name: big\ngrid: 1" + "0" * 400 + "\nstart: [0.5, 0.5]\ngoal: [9.5, 9.5]\n",
                                         "grid"),
    "a million waypoints": ("name: w\n" + BASE + "pso:\n  waypoints: 1000000\n", "pso.waypoints"),
    "a huge cells grid": ("name: c\ngrid: 20000\nstart: [0.5, 0.5]\ngoal: [9.5, 9.5]\npso:\n  mode: cells\n", "grid"),
    "a hundred million particles": ("name: p\n" + BASE + "pso:\n  particles: 100000000\n", "pso.particles"),
    "an alias bomb as the name": ("name: " + _bomb() + "\n" + BASE, "name"),
    "an alias bomb as the start": ("name: s\ngrid: 10\ngoal: [9.5, 9.5]\nstart: " + _bomb() + "\n", "start"),
    "an alias bomb as the description": ("name: d\ndescription: " + _bomb() + "\n" + BASE, "description"),
    "an alias bomb as a PSO key": ("name: k\n" + BASE + "pso:\n  c1: " + _bomb() + "\n", "pso.c1"),
    "a name that is not text": ('name: "bad\\ud800name"\n' + BASE, "name"),
    "a coefficient that overflows": ("name: o\n" + BASE + "pso:\n  c1: 1.0e+308\n", "pso.c1"),
    "a world that overflows": ("name: o\ngrid: [1.0e+300, 10]\nstart: [0.5, 0.5]\ngoal: [9.5, 9.5]\n", "grid"),
    "a key given twice": ("name: first\n" + BASE + "name: second\n", "'name' appears twice"),
    "a huge value": ("name: " + "x" * 100_000 + "\n" + BASE + "pso:\n  init: " + "y" * 100_000 + "\n", "pso.init"),
}


@pytest.mark.parametrize("case", HOSTILE)
@pytest.mark.parametrize("command", ["validate", "run"])
def test_a_hostile_scenario_is_refused_in_one_short_line_within_seconds(tmp_path, case, command):
    text, field = HOSTILE[case]
    path = tmp_path / "hostile.yaml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    args = [command, str(path)] + (["--out", str(tmp_path / "out"), "--no-rrd", "--no-mcap", "-q"] if command == "run" else [])
    done, seconds = _psoviz(*args)
    _assert_one_line_error(done, "hostile.yaml", field)
    assert seconds < 15, f"took {seconds:.1f} s"


def test_a_run_too_big_for_memory_says_how_much_it_needs(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_text("name: big\n" + BASE + "pso:\n  waypoints: 1000000\n")
    line = _assert_one_line_error(_psoviz("run", str(path), "--no-rrd", "--no-mcap")[0])
    assert "GB" in line and "memory" in line


def test_an_endless_input_is_cut_off_with_a_clear_message(tmp_path):
    done, seconds = _psoviz("validate", "/dev/zero")
    _assert_one_line_error(done, "/dev/zero")
    assert seconds < 15


def test_a_scenario_file_larger_than_the_cap_is_refused_before_parsing(tmp_path):
    path = tmp_path / "huge.yaml"
    with path.open("w") as out:
        out.write("name: huge\n" + BASE + "obstacles:\n")
        line = "  - center: [5.5, 5.5]\n"
        out.write(line * (80_000_000 // len(line)))
    done, seconds = _psoviz("validate", str(path))
    _assert_one_line_error(done, "huge.yaml", "MB")
    assert seconds < 15


def test_a_directory_as_the_scenario_gets_psovizs_one_line_error(tmp_path):
    _assert_one_line_error(_psoviz("run", str(tmp_path))[0], str(tmp_path))


def test_an_out_that_is_a_file_gets_psovizs_one_line_error(tmp_path):
    (tmp_path / "taken").write_text("")
    _assert_one_line_error(_psoviz("run", str(SCENARIOS / "no_obstacle.yaml"), "--out", str(tmp_path / "taken"))[0],
                           "taken")


def test_no_numpy_warning_and_no_bare_nan_in_json(tmp_path):
    # Two particles, one iteration in the trap: no collision-free path, so no gap to report.
    done, _ = _psoviz("run", str(SCENARIOS / "trap.yaml"), "--particles", "2", "--iterations", "1",
                      "--out", str(tmp_path), "--no-rrd", "--no-mcap", "--json")
    assert "Warning" not in done.stderr and "Traceback" not in done.stderr, done.stderr

    def refuse(token: str) -> None:
        raise AssertionError(f"{token} is not JSON")

    data = json.loads(done.stdout, parse_constant=refuse)
    assert data["collision_free"] is False and data["gap_percent"] is None


# --- a seeded fuzz over mutated scenario files: every outcome is "ok" or one psoviz line -----------

from click.testing import CliRunner  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from psoviz.cli import main  # noqa: E402

SEEDS = [path.read_text() for path in sorted(SCENARIOS.glob("*.yaml"))]
HOSTILE_VALUES = ["1" + "0" * 400, "-1", "0", "1.0e+308", ".nan", "-.inf", "~", "[]", "{}", "[1, [2, [3]]]",
                  '"\\ud800"', "'\x1b[31mred'", "&x [1, 2]", "*x", "yes", "3.5", "[1e400, 2]", "!!binary aGk=",
                  "!!python/object:os.system ls", "'" + "z" * 5000 + "'", "[0.5, 0.5, 0.5]"]


@st.composite
def mutated_scenario(draw) -> str:
    lines = draw(st.sampled_from(SEEDS)).splitlines()
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(lines) - 1))
        operation = draw(st.sampled_from(["value", "delete", "duplicate", "garbage"]))
        if operation == "value" and ":" in lines[i]:
            lines[i] = lines[i].split(":", 1)[0] + ": " + draw(st.sampled_from(HOSTILE_VALUES))
        elif operation == "delete":
            del lines[i]
        elif operation == "duplicate":
            lines.insert(i, lines[i])
        else:
            lines.insert(i, draw(st.text(max_size=30)))
        if not lines:
            lines = ["name: x"]
    return "\n".join(lines) + "\n"


@settings(max_examples=150, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=mutated_scenario())
def test_a_mutated_scenario_is_valid_or_refused_in_one_line(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("fuzz") / "fuzzed.yaml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    out = CliRunner().invoke(main, ["validate", str(path)])
    assert out.exception is None or isinstance(out.exception, SystemExit), repr(out.exception)
    assert out.exit_code in (0, 2), out.output
    if out.exit_code == 2:
        lines = out.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("psoviz: error: ") and "fuzzed.yaml" in lines[0], lines
        assert len(lines[0]) <= 300, lines[0][:500]
