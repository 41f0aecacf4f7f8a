"""psoviz.Recording: a PSO loop written here, not psoviz's planner, recorded as psoviz records its own.

The files are read back with the standard readers (mcap_protobuf, Rerun's), with `psoviz info`
and `psoviz diff`, and `rerun rrd verify` checks the .rrd.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

import psoviz
from helpers import ROOT, SCENARIOS
from mcap_reference import standard_records
from psoviz.cli import main
from psoviz.cost import make_cost
from psoviz.errors import InputError
from psoviz.formats.mcap import schema as S
from psoviz.formats.mcap.reader import mcap_info
from psoviz.formats.rrd import schema as R
from psoviz.formats.rrd.reader import rrd_info, run_status, scalar_series, swarm_paths
from psoviz.testing import assert_recordings_match
from test_record_rerun import rerun_cli

SCENARIO = SCENARIOS / "three_obstacles.yaml"
N, K, ITERATIONS = 12, 4, 20


def hand_written_pso(scenario, seed, log, iterations=ITERATIONS, **given):
    """A plain global-best PSO of its own (no psoviz code but the cost); ``log`` gets every iteration.

    ``given``: which of velocities, costs, pbest_positions, pbest_costs to pass (all by default).
    Returns every array logged, by iteration.
    """
    parts = {"velocities": True, "costs": True, "pbest_positions": True, "pbest_costs": True, **given}
    rng = np.random.default_rng(seed)
    cost = make_cost(scenario)
    low, high = np.zeros(2), np.array([scenario.width, scenario.height])
    x = rng.uniform(low, high, (N, K, 2))
    v = np.zeros_like(x)
    p, pc = x.copy(), cost(x).total
    logged = []
    for it in range(iterations):
        f = cost(x).total
        better = f < pc
        p[better], pc[better] = x[better], f[better]
        g = p[np.argmin(pc)]
        w = 0.9 - 0.5 * it / iterations
        arrays = {"velocities": v.copy(), "costs": f, "pbest_positions": p.copy(), "pbest_costs": pc.copy()}
        chosen = {name: a for name, a in arrays.items() if parts[name]}
        log(iteration=it, positions=x.copy(), inertia=w, spread=float(x.std()), **chosen)
        logged.append({"positions": x.copy(), **arrays, "inertia": w, "spread": float(x.std())})
        v = w * v + 1.5 * rng.random(x.shape) * (p - x) + 1.5 * rng.random(x.shape) * (g - x)
        x = np.clip(x + v, low, high)
    return logged


def record(tmp_path, name="mine", seed=0, **given):
    scenario = psoviz.load_scenario(SCENARIO)
    with psoviz.Recording(scenario, tmp_path / name) as rec:
        logged = hand_written_pso(scenario, seed, rec.log, **given)
    return rec, logged


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    return record(tmp_path_factory.mktemp("own"))


def test_writes_both_files_and_a_result_judged_like_psovizs_own(recorded):
    rec, logged = recorded
    assert [f.name for f in rec.files] == ["mine.rrd", "mine.mcap"] and all(f.exists() for f in rec.files)
    result = rec.result
    last = logged[-1]
    best = int(np.argmin(last["pbest_costs"]))
    assert result.iterations == ITERATIONS - 1 and result.stop_reason == "loop ended"
    np.testing.assert_array_equal(result.path[1:-1], last["pbest_positions"][best])
    assert result.cost == last["pbest_costs"][best]
    assert result.optimal_length == pytest.approx(psoviz.optimum_for(result.scenario).length)
    if result.collision_free:
        assert result.gap_percent == pytest.approx((result.path_length / result.optimal_length - 1) * 100)


def test_the_mcap_decodes_with_the_standard_reader_exactly_as_logged(recorded):
    rec, logged = recorded
    mcap = rec.files[1]
    swarms = {i: d for topic, i, d in standard_records(mcap, [S.TOPIC_SWARM])}
    assert sorted(swarms) == list(range(ITERATIONS))
    for i in (0, 7, ITERATIONS - 1):
        np.testing.assert_array_equal(swarms[i]["positions"], logged[i]["positions"])
        np.testing.assert_array_equal(swarms[i]["velocities"], logged[i]["velocities"])
        np.testing.assert_array_equal(swarms[i]["costs"], logged[i]["costs"])
        np.testing.assert_array_equal(swarms[i]["pbest_costs"], logged[i]["pbest_costs"])
    metrics = {i: d for _, i, d in standard_records(mcap, [S.TOPIC_METRICS])}
    assert metrics[5]["spread"] == logged[5]["spread"]  # Metrics.other, by name
    assert metrics[5]["inertia"] == logged[5]["inertia"] and np.isnan(metrics[5]["rho"])
    [(_, _, summary)] = standard_records(mcap, [S.TOPIC_SUMMARY])
    assert summary["complete"] and summary["stop_reason"] == "loop ended"
    assert summary["path_length"] == rec.result.path_length


def test_the_rrd_passes_rerun_verify_and_reads_back_with_rerun(recorded):
    rec, logged = recorded
    rrd = rec.files[0]
    done = rerun_cli("rrd", "verify", str(rrd))
    assert done.returncode == 0, done.stderr
    assert run_status(rrd)["status"] == R.STATUS_COMPLETE
    spread = scalar_series(rrd, R.extra_path("spread"))
    assert spread == pytest.approx({i: d["spread"] for i, d in enumerate(logged)})
    paths = swarm_paths(rrd, 3)
    np.testing.assert_allclose(paths[:, 1:-1], logged[3]["positions"], atol=1e-5)


def test_psoviz_info_reads_both_files(recorded):
    rec, _ = recorded
    for path in rec.files:
        out = invoke("info", path)
        assert out.exit_code == 0, out.output
        assert "complete (loop ended)" in out.output and f"{N} particles x {K} waypoints" in out.output


def test_diff_of_two_identical_user_runs_exits_0_and_of_different_ones_names_the_first_divergence(tmp_path):
    a, _ = record(tmp_path, "a", seed=1)
    b, _ = record(tmp_path, "b", seed=1)
    c, _ = record(tmp_path, "c", seed=2)
    assert a.files[1].read_bytes() == b.files[1].read_bytes()  # byte-identical MCAP
    assert_recordings_match(a.files[1], b.files[1])  # psoviz.testing, as for psoviz's own runs
    with pytest.raises(AssertionError, match="iteration 0"):
        assert_recordings_match(a.files[1], c.files[1])
    for k in range(2):
        same = invoke("diff", a.files[k], b.files[k])
        assert same.exit_code == 0, same.output
        different = invoke("diff", a.files[k], c.files[k])
        assert different.exit_code == 1, different.output
        assert "iteration 0" in different.output, different.output


def test_what_is_not_logged_is_evaluated_tracked_or_left_unknown(tmp_path):
    rec, logged = record(tmp_path, velocities=False, costs=False, pbest_positions=False, pbest_costs=False)
    cost = make_cost(rec.result.scenario)
    mcap, rrd = rec.files[1], rec.files[0]
    swarms = {i: d for _, i, d in standard_records(mcap, [S.TOPIC_SWARM])}
    best = np.full(N, np.inf)
    for i, data in sorted(swarms.items()):
        np.testing.assert_array_equal(data["costs"], cost(logged[i]["positions"]).total)  # psoviz's path cost
        best = np.minimum(best, data["costs"])
        np.testing.assert_array_equal(data["pbest_costs"], best)  # tracked from the costs
        assert np.isnan(data["velocities"]).all()  # unknown, not zero
    assert not list(standard_records(mcap, [S.TOPIC_SCENE_VELOCITIES]))  # not drawn
    assert rrd_info(rrd)["entities"][R.SWARM_VELOCITIES]["rows"] == 0  # its style only, no arrows
    assert np.isnan(scalar_series(rrd, "mean_speed")[3])
    assert rerun_cli("rrd", "verify", str(rrd)).returncode == 0


def test_an_exception_in_the_block_leaves_readable_files_marked_incomplete(tmp_path):
    scenario = psoviz.load_scenario(SCENARIO)

    def log_then_fail(rec):
        def log(**values):
            if values["iteration"] == 6:
                raise RuntimeError("the user's update broke")
            rec.log(**values)
        return log

    with pytest.raises(RuntimeError, match="update broke"):
        with psoviz.Recording(scenario, tmp_path / "broken") as rec:
            hand_written_pso(scenario, 0, log_then_fail(rec))
    rrd, mcap = rec.files
    info = mcap_info(mcap)
    assert info["complete"] is False and info["interrupted"] is True and info["iterations"] == 5
    assert run_status(rrd)["status"] == R.STATUS_INTERRUPTED
    assert invoke("info", mcap).exit_code == 0
    assert not list(tmp_path.glob("*.partial"))


def test_a_bad_log_raises_one_line_and_the_recording_goes_on(tmp_path):
    scenario = psoviz.load_scenario(SCENARIO)
    x = np.full((N, K, 2), 5.0)
    with psoviz.Recording(scenario, tmp_path / "goes_on") as rec:
        rec.log(iteration=0, positions=x)
        with pytest.raises(InputError) as bad:
            rec.log(iteration=1, positions=x[:-1])
        assert str(bad.value) == (f"positions: expected shape ({N}, {K}, 2) as in the iterations before "
                                  f"({N} particles, {K} waypoints), got ({N - 1}, {K}, 2)")
        rec.log(iteration=1, positions=x + 0.1)
    assert rec.result.iterations == 1 and mcap_info(rec.files[1])["complete"] is True


BAD_LOGS = [
    ({"positions": np.zeros((N, K))}, f"positions: expected an array of shape ({N}, {K}, 2) as in the iterations "
                                      f"before, got shape ({N}, {K})"),
    ({"positions": [[[1, "a"]]]}, "positions: expected numbers in an array of shape (12, 4, 2)"),
    ({"positions": np.full((N, K, 2), np.nan)}, "positions: expected finite numbers, got nan at index [0, 0, 0]"),
    ({"velocities": np.zeros((N, K + 1, 2))}, f"velocities: expected an array of shape ({N}, {K}, 2), like positions"),
    ({"velocities": np.full((N, K, 2), np.inf)}, "velocities: expected finite numbers, got inf"),
    ({"costs": np.zeros(N + 1)}, f"costs: expected an array of shape ({N},), one cost per particle"),
    ({"pbest_costs": np.zeros(N)}, "pbest_costs: given without pbest_positions"),
    ({"costs": np.zeros(N), "pbest_positions": np.zeros((N, K, 2))}, "pbest_costs: expected with pbest_positions"),
    ({"iteration": 0}, "iteration: expected a number above 0 (the last one logged), got 0"),
    ({"iteration": -1}, "iteration: expected a whole number >= 0, got -1"),
    ({"iteration": 1.5}, "iteration: expected a whole number >= 0, got 1.5"),
    ({"per_particle": np.zeros(N)}, "per_particle: expected one number per iteration (a time series), got an array"),
    ({"rho": float("nan")}, "rho: expected a finite number, got nan"),
    ({"mean_speed": 1.0}, "mean_speed: psoviz computes this series itself"),
    ({"note": "text"}, "note: expected a number, got 'text'"),
]


@pytest.mark.parametrize("changes, message", BAD_LOGS, ids=[m.split(":")[0] + str(i) for i, (_, m) in enumerate(BAD_LOGS)])
def test_bad_input_is_one_line_naming_the_argument(tmp_path, changes, message):
    scenario = psoviz.load_scenario(SCENARIO)
    rec = psoviz.Recording(scenario, tmp_path / "bad")
    rec.log(iteration=0, positions=np.full((N, K, 2), 5.0))
    with pytest.raises(InputError) as bad:
        rec.log(**{"iteration": 1, "positions": np.full((N, K, 2), 5.0), **changes})
    assert str(bad.value).startswith(message) and "\n" not in str(bad.value)
    rec.close()


def test_closing_with_nothing_logged_leaves_no_file_and_logging_after_close_is_refused(tmp_path):
    scenario = psoviz.load_scenario(SCENARIO)
    with pytest.raises(InputError, match="no iteration was logged; nothing was written"):
        with psoviz.Recording(scenario, tmp_path / "empty"):
            pass
    assert not list(tmp_path.iterdir())
    with psoviz.Recording(scenario, tmp_path / "done") as rec:
        rec.log(iteration=0, positions=np.full((N, K, 2), 5.0))
    with pytest.raises(InputError, match="log called after the recording was closed"):
        rec.log(iteration=1, positions=np.full((N, K, 2), 5.0))


@pytest.mark.parametrize("path, message", [
    ("runs/mine.mcap", "path: expected the recording's name without a suffix"),
    ("runs/", "path: expected a plain file name"),
])
def test_a_bad_path_is_refused_before_anything_is_written(tmp_path, path, message):
    with pytest.raises(InputError, match=message):
        psoviz.Recording(psoviz.load_scenario(SCENARIO), tmp_path / path if path != "runs/" else "")


def test_recording_is_exported_lazily():
    assert psoviz.Recording is psoviz.recording.Recording and "Recording" in psoviz.__all__


@pytest.mark.slow
def test_the_example_runs_and_records(tmp_path):
    done = subprocess.run([sys.executable, str(ROOT / "examples" / "own_pso_loop.py"), str(tmp_path / "example")],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert "gap" in done.stdout
    assert mcap_info(tmp_path / "example.mcap")["complete"] is True
    assert run_status(tmp_path / "example.rrd")["status"] == R.STATUS_COMPLETE


def test_a_recorder_that_cannot_write_ends_the_recording_and_leaves_no_file(tmp_path, monkeypatch):
    from psoviz.errors import RecordingError
    from psoviz.formats.mcap.recorder import McapRecorder

    def full(self, state):
        raise RecordingError(f"cannot write recording {self.path}: No space left on device")

    monkeypatch.setattr(McapRecorder, "write", full)
    scenario = psoviz.load_scenario(SCENARIO)
    with pytest.raises(RecordingError, match="mine.mcap: No space left on device"):
        with psoviz.Recording(scenario, tmp_path / "mine") as rec:
            hand_written_pso(scenario, 0, rec.log)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(InputError, match="after the recording was closed"):
        rec.log(iteration=50, positions=np.full((N, K, 2), 5.0))


def test_a_cells_mode_world_is_recorded_with_its_own_cost(tmp_path):
    scenario = psoviz.load_scenario(SCENARIO).with_pso(mode="cells")
    with psoviz.Recording(scenario, tmp_path / "cells") as rec:
        hand_written_pso(scenario, 0, rec.log, iterations=5)
    assert rec.result.scenario.pso.mode == "cells" and mcap_info(rec.files[1])["mode"] == "cells"
    assert invoke("info", rec.files[0]).exit_code == 0


def test_the_recordings_name_the_loop_and_its_settings(tmp_path) -> None:
    from psoviz.formats.mcap.reader import open_mcap, run_optimizer

    scenario = psoviz.load_scenario(SCENARIOS / "three_obstacles.yaml")
    with psoviz.Recording(scenario, tmp_path / "mine", rrd=False, optimizer="lab-pso",
                          optimizer_settings={"w": 0.7}) as recording:
        recording.log(iteration=0, positions=np.full((3, scenario.pso.waypoints, 2), 4.0))
    with open_mcap(tmp_path / "mine.mcap") as mcap:
        assert run_optimizer(mcap.run()) == {"optimizer": "lab-pso", "optimizer_settings": {"w": 0.7}}
    with pytest.raises(InputError, match="optimizer_settings: expected JSON data"):
        psoviz.Recording(scenario, tmp_path / "bad", optimizer_settings={"w": object()})
