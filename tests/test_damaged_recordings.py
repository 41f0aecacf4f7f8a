"""A damaged recording is called damaged: info, diff and render refuse it in one line, exit 2, quickly."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from helpers import SCENARIOS

pytestmark = pytest.mark.slow


def _psoviz(*args: str, timeout: float = 60) -> tuple[subprocess.CompletedProcess, float]:
    began = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "psoviz", *args], capture_output=True, text=True, timeout=timeout)
    return done, time.monotonic() - began


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("good")
    done, _ = _psoviz("run", str(SCENARIOS / "one_obstacle.yaml"), "--out", str(out), "-q")
    assert done.returncode == 0, done.stderr
    return {"mcap": out / "one_obstacle.mcap", "rrd": out / "one_obstacle.rrd"}


def _one_line_refusal(done: subprocess.CompletedProcess, name: str) -> str:
    assert "Traceback" not in done.stderr, done.stderr[-2000:]
    assert done.returncode == 2, (done.returncode, done.stdout[-500:], done.stderr[-2000:])
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("psoviz: error: ") and name in lines[0], done.stderr[-2000:]
    return lines[0]


def _damaged_middle_chunk(good: Path, out: Path) -> Path:
    with good.open("rb") as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    assert len(chunks) >= 3, "the fixture run should span several chunks"
    middle = chunks[len(chunks) // 2]
    data = bytearray(good.read_bytes())
    data[middle.chunk_start_offset + middle.chunk_length - 40] ^= 0x01  # one bit of compressed records
    out.write_bytes(bytes(data))
    return out


def test_info_checks_every_chunk_of_an_mcap(good, tmp_path):
    damaged = _damaged_middle_chunk(good["mcap"], tmp_path / "middle.mcap")
    line = _one_line_refusal(_psoviz("info", str(damaged))[0], "middle.mcap")
    assert "damaged" in line


def test_diff_refuses_an_mcap_with_a_damaged_chunk(good, tmp_path):
    damaged = _damaged_middle_chunk(good["mcap"], tmp_path / "middle.mcap")
    _one_line_refusal(_psoviz("diff", str(good["mcap"]), str(damaged))[0], "middle.mcap")


_VARIANTS = ["doubled.rrd", "truncated.rrd", "padded.rrd", "cut_in_footer.rrd"]


def _rrd_variants(good: Path, tmp_path: Path) -> dict[str, Path]:
    data = good.read_bytes()
    # Cut inside its footer (the last 32 bytes), Rerun's reader took the file for a whole one.
    variants = {"doubled.rrd": data + data, "truncated.rrd": data[: len(data) * 2 // 3],
                "padded.rrd": data + bytes(5000), "cut_in_footer.rrd": data[:-10]}
    for name, content in variants.items():
        (tmp_path / name).write_bytes(content)
    return {name: tmp_path / name for name in variants}


@pytest.mark.parametrize("variant", _VARIANTS)
def test_info_refuses_an_rrd_that_cannot_be_read_whole(good, tmp_path, variant):
    path = _rrd_variants(good["rrd"], tmp_path)[variant]
    _one_line_refusal(_psoviz("info", str(path))[0], variant)


@pytest.mark.parametrize("variant", _VARIANTS)
def test_diff_never_calls_a_damaged_rrd_equal(good, tmp_path, variant):
    path = _rrd_variants(good["rrd"], tmp_path)[variant]
    _one_line_refusal(_psoviz("diff", str(good["rrd"]), str(path))[0], variant)


@pytest.mark.parametrize("variant", _VARIANTS)
def test_render_refuses_a_damaged_rrd_at_once(good, tmp_path, variant, renderer):
    path = _rrd_variants(good["rrd"], tmp_path)[variant]
    done, seconds = _psoviz("render", str(path), "--out", str(tmp_path / "figures"))
    _one_line_refusal(done, variant)
    assert seconds < 20


def test_render_of_noise_is_one_line(tmp_path, renderer):
    noise = tmp_path / "noise.rrd"
    noise.write_bytes(b"RRF2" + bytes(range(256)) * 40)
    _one_line_refusal(_psoviz("render", str(noise), "--out", str(tmp_path / "figures"))[0], "noise.rrd")


@pytest.mark.parametrize("name", ["middle.mcap", "doubled.rrd"])
def test_view_refuses_a_damaged_recording_before_starting_a_viewer(good, tmp_path, name):
    if name.endswith(".mcap"):
        damaged = _damaged_middle_chunk(good["mcap"], tmp_path / name)
    else:
        damaged = _rrd_variants(good["rrd"], tmp_path)[name]
    done, seconds = _psoviz("view", str(damaged), "--web", "--port", "19391", "--grpc-port", "19392", timeout=30)
    assert "damaged" in _one_line_refusal(done, name)
    assert seconds < 20
