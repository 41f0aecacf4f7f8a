"""psoviz.formats: one suffix table for info, diff, view and render; one layout rule for the package."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from psoviz.cli import main
from psoviz.formats import FORMATS, format_of
from psoviz.formats.info import recording_info
from psoviz.formats.mcap.reader import mcap_info
from psoviz.formats.rrd.reader import rrd_info

from helpers import ROOT, SCENARIOS

PACKAGE = ROOT / "psoviz"


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("formats")
    done = invoke("run", SCENARIOS / "one_obstacle.yaml", "--particles", "10", "--iterations", "6", "--out", out, "-q")
    assert done.exit_code == 0, done.output
    return {suffix: out / f"one_obstacle{suffix}" for suffix in FORMATS}


def test_every_format_psoviz_writes_is_in_the_table_and_nothing_else_is(recordings):
    assert sorted(FORMATS) == [".mcap", ".rrd"]
    assert format_of(Path("RUN.MCAP")).name == "mcap"
    with pytest.raises(Exception, match=r"x\.txt: expected a \.mcap or \.rrd recording"):
        format_of(Path("x.txt"))


def test_both_readers_and_info_use_one_set_of_keys_for_a_recordings_file_and_size(recordings):
    for suffix, path in recordings.items():
        raw = mcap_info(path) if suffix == ".mcap" else rrd_info(path)
        facts = recording_info(path)
        assert (raw["file"], raw["bytes"]) == (facts["file"], facts["bytes"]) == (str(path), path.stat().st_size)


def test_render_refuses_an_mcap_in_one_line_naming_it(recordings, tmp_path):
    done = invoke("render", recordings[".mcap"], "--out", tmp_path)
    assert done.exit_code == 2, done.output
    assert done.stderr.count("\n") == 1 and "one_obstacle.mcap" in done.stderr and "render draws .rrd" in done.stderr
    assert list(tmp_path.iterdir()) == []


def test_view_refuses_a_file_that_is_no_recording_format(tmp_path):
    other = tmp_path / "notes.txt"
    other.write_text("not a recording")
    done = invoke("view", other, "--web")
    assert done.exit_code == 2, done.output
    assert done.stderr == f"psoviz: error: {other}: expected a .mcap or .rrd recording\n"
