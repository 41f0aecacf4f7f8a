"""`psoviz run` writes its recordings safely: complete files, or readable ones marked interrupted."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from psoviz.cli import main
from psoviz.formats.info import recording_info

from helpers import SCENARIOS

pytestmark = pytest.mark.slow  # processes, the viewer or a cluster

FAST = ["--particles", "15", "--iterations", "12"]


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_a_run_writes_both_recordings_under_the_scenario_name(tmp_path):
    out = invoke("run", SCENARIOS / "one_obstacle.yaml", *FAST, "--out", tmp_path, "--json")
    assert out.exit_code == 0, out.output
    data = json.loads(out.stdout)
    assert sorted(Path(p).name for p in data["recordings"]) == ["one_obstacle.mcap", "one_obstacle.rrd"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["one_obstacle.mcap", "one_obstacle.rrd"]  # no temp names left
    for name in ("one_obstacle.mcap", "one_obstacle.rrd"):
        info = recording_info(tmp_path / name)
        assert info["complete"] and info["iterations"] == 12 and info["iterations_recorded"] == 13
        assert info["gbest_length"] == pytest.approx(data["path_length"])


def test_no_rrd_and_no_mcap_leave_the_other_file_only(tmp_path):
    assert invoke("run", SCENARIOS / "one_obstacle.yaml", *FAST, "--out", tmp_path, "--no-rrd", "-q").exit_code == 0
    assert [p.name for p in tmp_path.iterdir()] == ["one_obstacle.mcap"]


def test_record_every_thins_the_swarm_but_keeps_the_last_iteration(tmp_path):
    assert invoke("run", SCENARIOS / "one_obstacle.yaml", *FAST, "--out", tmp_path, "--record-every", "5", "-q").exit_code == 0
    for name in ("one_obstacle.mcap", "one_obstacle.rrd"):
        assert recording_info(tmp_path / name)["iterations_recorded"] == 4  # 0, 5, 10 and the last, 12


def test_an_output_directory_that_cannot_be_made_is_one_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    out = invoke("run", SCENARIOS / "one_obstacle.yaml", *FAST, "--out", blocker / "sub")
    assert out.exit_code == 2
    assert "cannot create the output directory" in out.stderr and "Traceback" not in out.output


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the display check is for X11/Wayland")
def test_spawn_without_a_display_is_refused_at_once_and_leaves_no_file(tmp_path, monkeypatch):
    # Without this check the viewer fails to open a window and the run waits ~15 s for it.
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    began = time.monotonic()
    out = invoke("run", SCENARIOS / "one_obstacle.yaml", *FAST, "--out", tmp_path, "--spawn")
    assert out.exit_code == 2
    assert "--spawn needs a display" in out.stderr and "psoviz view FILE --web" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "Traceback" not in out.output
    assert time.monotonic() - began < 10
    assert list(tmp_path.iterdir()) == []


def test_spawn_starts_the_viewer_rerun_sdk_installed_and_cuts_its_errors_to_one_line(tmp_path, monkeypatch):
    # No viewer window can open here: the SDK's spawn is replaced by one that records how it was
    # called and fails the way it does when no viewer is found (a dozen lines of advice).
    import rerun

    from psoviz.rerun_binary import rerun_command

    calls = []

    def spawn(**kwargs):
        calls.append(kwargs)
        raise RuntimeError("Failed to find Rerun Viewer executable in PATH.\n\n    You can install ...\n    * ...")

    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(rerun, "spawn", spawn)
    out = invoke("run", SCENARIOS / "one_obstacle.yaml", *FAST, "--out", tmp_path, "--spawn")
    assert calls and calls[0]["executable_path"] == rerun_command()[0] and calls[0]["connect"] is False
    assert out.exit_code == 2
    assert out.stderr.strip() == ("psoviz: error: cannot start the Rerun recording: "
                                  "Failed to find Rerun Viewer executable in PATH.")
    assert list(tmp_path.iterdir()) == []


def test_info_describes_a_recording_and_refuses_a_broken_one(tmp_path):
    invoke("run", SCENARIOS / "two_obstacles.yaml", *FAST, "--out", tmp_path, "-q")
    good = invoke("info", tmp_path / "two_obstacles.mcap")
    assert good.exit_code == 0 and "two_obstacles, seed 0" in good.output and "complete" in good.output
    data = (tmp_path / "two_obstacles.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    (tmp_path / "noise.rrd").write_bytes(os.urandom(4000))
    for broken in ("cut.mcap", "noise.rrd", "missing.mcap"):
        out = invoke("info", tmp_path / broken)
        assert out.exit_code == 2, (broken, out.output)
        assert out.stderr.count("\n") == 1 and broken in out.stderr


def _long_run(tmp_path: Path) -> subprocess.Popen:
    scenario = tmp_path / "long.yaml"
    scenario.write_text(
        (SCENARIOS / "three_obstacles.yaml").read_text().replace("iterations: 300", "iterations: 1000000\n  patience: 1000000")
    )
    return subprocess.Popen(
        [sys.executable, "-m", "psoviz", "run", str(scenario), "--particles", "50", "--out", str(tmp_path / "out")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_mid_run_leaves_both_files_readable_and_marked_interrupted(tmp_path, signum):
    process = _long_run(tmp_path)
    out = tmp_path / "out"
    deadline = time.monotonic() + 60
    while not (out.is_dir() and list(out.glob("three_obstacles.mcap.*.partial"))) and time.monotonic() < deadline:
        time.sleep(0.1)
    # Iterations under way: the MCAP has written a chunk (a first compiled run may compile for ~15 s first).
    partial = next(out.glob("three_obstacles.mcap.*.partial"))
    opened = partial.stat().st_size
    deadline = time.monotonic() + 90
    while partial.stat().st_size == opened and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(0.5)
    process.send_signal(signum)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert "interrupted at iteration" in stdout
    assert "Traceback" not in stderr
    for name in ("three_obstacles.mcap", "three_obstacles.rrd"):
        info = recording_info(tmp_path / "out" / name)
        assert info["status"] == "interrupted" and not info["complete"]
        assert info["iterations"] > 0 and info["iterations_recorded"] == info["iterations"] + 1
    assert not list((tmp_path / "out").glob("*.partial"))
