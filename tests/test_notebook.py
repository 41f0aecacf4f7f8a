"""psoviz.notebook: a run into a caller's Rerun stream, and the example notebook run headless."""

from __future__ import annotations

import nbformat
import pytest

import psoviz
from psoviz.errors import InputError
from psoviz.formats.rrd.reader import gbest_cost_series, run_status
from psoviz.formats.rrd.recorder import RerunRecorder
from psoviz.notebook import _stream, replay

from helpers import ROOT, small_scenario

WIDGET = "application/vnd.jupyter.widget-view+json"


def test_a_replayed_run_streams_into_a_given_recording_stream_exactly(tmp_path) -> None:
    scenario = small_scenario(15, 20)
    costs: list[float] = []
    result = psoviz.plan(scenario, seed=3, observers=[lambda state: costs.append(state.gbest_cost)])
    rec = _stream("test")
    memory = rec.memory_recording()
    again = replay(result, rec)
    rec.flush()
    out = tmp_path / "memory.rrd"
    out.write_bytes(memory.drain_as_bytes())
    assert again.cost == result.cost
    assert gbest_cost_series(out) == dict(enumerate(costs))  # Scalars stay float64
    assert run_status(out)["status"] == "complete"


def test_a_given_stream_takes_no_other_sink() -> None:
    with pytest.raises(InputError, match="own sinks"):
        RerunRecorder("run.rrd", recording=_stream("x"))


@pytest.mark.slow
def test_the_example_notebook_runs_headless_and_shows_the_viewer_widget() -> None:
    from nbclient import NotebookClient

    notebook = nbformat.read(ROOT / "examples" / "notebook.ipynb", as_version=4)
    NotebookClient(notebook, timeout=300, kernel_name="python3",
                   resources={"metadata": {"path": str(ROOT / "examples")}}).execute()
    outputs = [o for cell in notebook.cells if cell.cell_type == "code" for o in cell.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    widgets = [o for o in outputs if WIDGET in o.get("data", {})]
    assert len(widgets) >= 2  # the first run and the second seed
    assert widgets[0]["data"][WIDGET]["model_id"]
    assert any("image/png" in o.get("data", {}) for o in outputs)  # the convergence plot
