"""Sweeps: the same rows whichever executor runs them, and tables a person can read."""

from __future__ import annotations

import csv
import json

import pytest
from click.testing import CliRunner

from psoviz import InputError, load_scenario
from psoviz.cli import main
from psoviz.sweep import make_jobs, parse_seeds, summarize, sweep

from helpers import SCENARIOS

pytestmark = pytest.mark.slow  # processes, the viewer or a cluster


def jobs():
    scenario = load_scenario(SCENARIOS / "one_obstacle.yaml").with_pso(iterations=20)
    return make_jobs([scenario], [10, 5], [0, 1, 2])


def without_time(rows):
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


def test_a_process_pool_gives_the_same_rows_as_a_serial_run_in_job_order():
    serial = sweep(jobs(), workers=1)
    pooled = sweep(jobs(), workers=2)
    assert without_time(serial) == without_time(pooled)
    assert [(r["particles"], r["seed"]) for r in serial] == [(10, 0), (10, 1), (10, 2), (5, 0), (5, 1), (5, 2)]


def test_a_local_dask_cluster_gives_the_same_rows():
    from dask import distributed
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        on_dask = sweep(jobs(), dask_address=cluster.scheduler_address)
    assert without_time(on_dask) == without_time(sweep(jobs(), workers=1))


def test_the_summary_has_one_row_per_scenario_and_population():
    rows = sweep(jobs(), workers=1)
    table = summarize(rows)
    assert [(r["scenario"], r["particles"], r["runs"]) for r in table] == [("one_obstacle", 10, 3), ("one_obstacle", 5, 3)]
    for summary in table:
        free = [row["collision_free"] for row in rows if row["particles"] == summary["particles"]]
        assert summary["collision_free"] == sum(free) and summary["success_rate"] == sum(free) / len(free)


@pytest.mark.parametrize("text, seeds", [("0-3", [0, 1, 2, 3]), ("1,5,9", [1, 5, 9]), ("0-1,7", [0, 1, 7])])
def test_seed_ranges_and_lists(text, seeds):
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["a-b", "5-2", "", "-3"])
def test_bad_seed_specs_are_refused(text):
    with pytest.raises(InputError):
        parse_seeds(text)


def test_the_sweep_command_writes_csv_json_and_a_plot(tmp_path):
    out = tmp_path / "res.csv"
    result = CliRunner().invoke(main, [
        "sweep", str(SCENARIOS / "one_obstacle.yaml"), "--particles", "10,5", "--seeds", "0-1",
        "--iterations", "10", "--workers", "1", "--out", str(out),
    ])
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 4
    assert len(json.loads(out.with_suffix(".json").read_text())["summary"]) == 2
    assert out.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "one_obstacle" in result.output and "median gap" in result.output
