"""A full disk ends a run in one line that says so and names the file, and leaves nothing behind."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import psoviz

from helpers import SCENARIOS

pytestmark = [pytest.mark.slow, pytest.mark.skipif(not sys.platform.startswith("linux"), reason="tmpfs")]


@pytest.fixture
def small_disk(tmp_path):
    """A 1 MiB tmpfs: needs root (CI is root, so this runs there)."""
    mount = tmp_path / "small"
    mount.mkdir()
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mount)], capture_output=True, text=True)
    if made.returncode != 0:
        if os.environ.get("CI"):
            pytest.fail(f"cannot mount a small tmpfs on CI: {made.stderr.strip()}")
        pytest.skip(f"cannot mount a small tmpfs here: {made.stderr.strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True)


@pytest.mark.parametrize("which", [["--no-mcap"], ["--no-rrd"], []], ids=["rrd", "mcap", "both"])
def test_a_full_disk_is_one_line_naming_the_file_and_nothing_is_left(small_disk, which):
    done = subprocess.run(
        [sys.executable, "-m", "psoviz", "run", str(SCENARIOS / "three_obstacles.yaml"), "--out", str(small_disk), "-q",
         *which],
        capture_output=True, text=True, timeout=120,
    )
    assert done.returncode == 2, (done.returncode, done.stderr[-2000:])
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr[-2000:]
    assert "no space left on device" in lines[0].lower() and "three_obstacles." in lines[0], lines[0]
    assert "Traceback" not in done.stderr
    assert sorted(p.name for p in Path(small_disk).iterdir()) == []


# In-process: no tmpfs (no root) needed. The disk fills after FULL_AFTER bytes of the .rrd.
FULL_AFTER = 200_000


def _small_run() -> psoviz.Scenario:

    return psoviz.load_scenario(SCENARIOS / "three_obstacles.yaml").with_pso(particles=20, iterations=40)


@pytest.fixture
def rrd_disk_fills(monkeypatch):
    """The .rrd's writes to disk fail with ENOSPC once FULL_AFTER bytes are on it."""
    import errno

    from psoviz.formats.rrd import drain

    written = [0]

    def write(fd: int, data) -> int:
        if written[0] + len(data) > FULL_AFTER:
            raise OSError(errno.ENOSPC, "No space left on device")
        written[0] += len(data)
        return os.write(fd, data)

    monkeypatch.setattr(drain, "_write", write)


def test_a_full_disk_under_the_rrd_stops_the_run_in_python_words(tmp_path, rrd_disk_fills, capfd):
    from psoviz.errors import RecordingError
    from psoviz.formats import build_recorders

    with pytest.raises(RecordingError) as caught:
        psoviz.plan(_small_run(), observers=build_recorders(tmp_path, "run"))
    message = str(caught.value)
    assert "No space left on device" in message and str(tmp_path / "run.rrd") in message and "\n" not in message
    assert capfd.readouterr().err == ""  # not a line from Rerun's Rust logger
    assert list(tmp_path.iterdir()) == []


def test_when_the_mcap_fails_at_close_the_finished_rrd_goes_too(tmp_path, monkeypatch):
    import errno

    from psoviz.errors import RecordingError
    from psoviz.formats import build_recorders
    from psoviz.formats.mcap.recorder import McapRecorder

    def full(self, result):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(McapRecorder, "_finish", full)
    recorders = build_recorders(tmp_path, "run")
    assert [r.path.suffix for r in recorders] == [".rrd", ".mcap"]  # the .rrd closes first, and fine
    with pytest.raises(RecordingError, match="run.mcap: No space left on device"):
        psoviz.plan(_small_run(), observers=recorders)
    assert list(tmp_path.iterdir()) == []
