"""Every optimizer records like psoviz's own: the same files, read back by psoviz, Rerun and mcap."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner

import psoviz
from psoviz.cli import main
from psoviz.formats import build_recorders, diff_recordings
from psoviz.formats.info import recording_info
from psoviz.formats.mcap import schema as S
from psoviz.formats.rrd.reader import recorded_optimizer, rrd_info, scalar_series
from psoviz.optimizers import BUILTIN_NAMES

from helpers import SCENARIOS, RandomSearch, small_scenario

OPTIMIZERS: tuple[Any, ...] = (*BUILTIN_NAMES, RandomSearch(radius=0.4))  # every built-in, and one of the user's
PARTICLES, ITERATIONS = 12, 10


def name_of(optimizer: Any) -> str:
    return optimizer if isinstance(optimizer, str) else optimizer.name


def record(out: Path, optimizer: Any, seed: int = 0, rrd: bool = True) -> psoviz.Result:
    return psoviz.plan(small_scenario(PARTICLES, ITERATIONS), seed=seed, optimizer=optimizer,
                       observers=build_recorders(out, "run", rrd=rrd))


@pytest.fixture(scope="module", params=OPTIMIZERS, ids=name_of)
def recorded(request, tmp_path_factory) -> tuple[Path, psoviz.Result, Any]:
    out = tmp_path_factory.mktemp(name_of(request.param))
    return out, record(out, request.param), request.param


def plain_mcap(path: Path, topic: str) -> list[Any]:
    """The messages of one topic decoded by the mcap reader and the standard Protobuf decoder only."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [proto for _, _, _, proto in reader.iter_decoded_messages(topics=[topic])]


def test_psoviz_info_names_the_optimizer_of_both_files(recorded) -> None:
    out, result, optimizer = recorded
    for name in ("run.mcap", "run.rrd"):
        info = recording_info(out / name)
        assert info["complete"] and info["iterations"] == ITERATIONS and info["iterations_recorded"] == ITERATIONS + 1
        assert info["optimizer"] == name_of(optimizer) and info["optimizer_settings"] == result.optimizer["settings"]
        assert info["gbest_length"] == pytest.approx(result.path_length)


def test_the_mcap_reader_decodes_every_iteration_and_the_run_names_the_optimizer(recorded) -> None:
    out, result, optimizer = recorded
    (run,) = plain_mcap(out / "run.mcap", S.TOPIC_RUN)
    assert run.optimizer == name_of(optimizer)
    assert json.loads(run.optimizer_settings_json) == result.optimizer["settings"]
    swarms = plain_mcap(out / "run.mcap", S.TOPIC_SWARM)
    assert [m.iteration for m in swarms] == list(range(ITERATIONS + 1))
    last = np.array(swarms[-1].positions).reshape(PARTICLES, -1, 2)
    assert np.array_equal(last, result.final_state.positions)


def test_rerun_s_reader_reads_the_run_and_its_series(recorded) -> None:
    out, result, optimizer = recorded
    info = rrd_info(out / "run.rrd")
    assert info["psoviz"] and info["optimizer"] == name_of(optimizer) and info["iterations_recorded"] == ITERATIONS + 1
    assert recorded_optimizer(out / "run.rrd") == result.optimizer  # the recording property the viewer lists
    rho = scalar_series(out / "run.rrd", "rho")
    assert sorted(rho) == list(range(ITERATIONS + 1))
    # psoviz's GCPSO radius where there is one; NaN (no radius) for the others
    assert all(np.isnan(v) for v in rho.values()) == (name_of(optimizer) not in ("psoviz", "paper"))


@pytest.mark.parametrize("optimizer", OPTIMIZERS, ids=name_of)
def test_the_same_seed_writes_byte_identical_mcap_files(tmp_path: Path, optimizer: Any) -> None:
    record(tmp_path / "a", optimizer, seed=7, rrd=False)
    record(tmp_path / "b", optimizer, seed=7, rrd=False)
    assert (tmp_path / "a" / "run.mcap").read_bytes() == (tmp_path / "b" / "run.mcap").read_bytes()


@pytest.fixture(scope="module")
def three_runs(tmp_path_factory) -> Path:
    """psoviz twice and pyswarms-global once, seed 0, both files each."""
    out = tmp_path_factory.mktemp("diff")
    for folder, optimizer in (("psoviz", "psoviz"), ("again", "psoviz"), ("pyswarms", "pyswarms-global")):
        record(out / folder, optimizer)
    return out


@pytest.mark.parametrize("kind", ("mcap", "rrd"))
def test_diff_counts_another_optimizer_as_a_difference(three_runs: Path, kind: str) -> None:
    assert diff_recordings(three_runs / "psoviz" / f"run.{kind}", three_runs / "again" / f"run.{kind}").equal
    report = diff_recordings(three_runs / "psoviz" / f"run.{kind}", three_runs / "pyswarms" / f"run.{kind}")
    assert not report.equal and "optimizer" in report.text()


@pytest.mark.parametrize("kind", ("mcap", "rrd"))
def test_two_recordings_of_one_run_diff_exactly_equal_a_nan_radius_included(recorded, tmp_path: Path, kind: str) -> None:
    out, _, optimizer = recorded
    record(tmp_path, optimizer)
    assert diff_recordings(out / f"run.{kind}", tmp_path / f"run.{kind}", rtol=0, atol=0).equal


def test_a_non_default_optimizer_gets_its_own_rerun_recording_id(three_runs: Path) -> None:
    ids = {rrd_info(three_runs / name / "run.rrd")["recording_id"] for name in ("psoviz", "again", "pyswarms")}
    assert len(ids) == 2


# --- the command line ---------------------------------------------------------------------

FAST = ["--particles", str(PARTICLES), "--iterations", str(ITERATIONS)]


def run_cli(*args: Any) -> Any:
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.mark.parametrize("optimizer", ("paper", "pyswarms-global", "pyswarms-local"))
def test_run_with_an_optimizer_prints_the_gap_and_records_both_files(tmp_path: Path, optimizer: str) -> None:
    done = run_cli("run", SCENARIOS / "three_obstacles.yaml", *FAST, "--optimizer", optimizer, "--out", tmp_path)
    assert done.exit_code in (0, 3), done.output  # 3: no collision-free path in so short a run
    assert f"optimizer {optimizer}" in done.stdout and "exact optimum" in done.stdout and "gap" in done.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["three_obstacles.mcap", "three_obstacles.rrd"]


def test_run_json_has_the_default_s_keys_and_the_optimizer(tmp_path: Path) -> None:
    keys = []
    for optimizer in ("psoviz", "pyswarms-global"):
        done = run_cli("run", SCENARIOS / "three_obstacles.yaml", *FAST, "--optimizer", optimizer,
                       "--out", tmp_path / optimizer, "--json")
        data = json.loads(done.stdout)
        keys.append(sorted(data))
        assert data["optimizer"]["name"] == optimizer and isinstance(data["optimizer"]["settings"], dict)
        assert data["optimal_length"] > 0 and len(data["recordings"]) == 2
    assert keys[0] == keys[1]


def test_an_unknown_optimizer_is_one_line_and_exit_2(tmp_path: Path) -> None:
    done = run_cli("run", SCENARIOS / "three_obstacles.yaml", "--optimizer", "nelder-mead", "--out", tmp_path)
    assert done.exit_code == 2 and len(done.stderr.strip().splitlines()) == 1
    assert "--optimizer" in done.stderr and "pyswarms-global" in done.stderr
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("optimizer", ("pyswarms-global", "pyswarms-local"))
def test_without_pyswarms_its_optimizers_say_what_to_install(tmp_path: Path, monkeypatch, optimizer: str) -> None:
    monkeypatch.setitem(sys.modules, "pyswarms", None)  # what importlib sees when it is not installed
    done = run_cli("run", SCENARIOS / "three_obstacles.yaml", "--optimizer", optimizer, "--out", tmp_path)
    assert done.exit_code == 2 and "Traceback" not in done.output
    assert done.stderr.strip() == f"psoviz: error: optimizer {optimizer} needs pyswarms: pip install 'psoviz[pyswarms]'"
    assert not tmp_path.exists() or not list(tmp_path.iterdir())


# --- Rerun's own tools --------------------------------------------------------------------


@pytest.mark.slow
def test_rerun_verifies_a_pyswarms_recording_and_the_viewer_renders_it(tmp_path: Path, renderer: None) -> None:
    import subprocess

    from psoviz.render import render, rerun_command

    record(tmp_path, "pyswarms-local")
    verified = subprocess.run([*rerun_command(), "rrd", "verify", str(tmp_path / "run.rrd")], capture_output=True,
                              text=True, timeout=120)
    assert verified.returncode == 0, verified.stderr
    figures = render(tmp_path / "run.rrd", tmp_path / "figures")
    assert sorted(f.name for f in figures) == ["run-2d.png", "run-3d.png", "run-metrics.png"]
    assert all(f.stat().st_size > 10_000 for f in figures)
