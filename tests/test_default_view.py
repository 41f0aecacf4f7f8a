"""The default blueprint's first look: the convergence curve fills its plot, legends stay clear."""

from __future__ import annotations

import os
import subprocess

import numpy as np
import pytest

import psoviz
from psoviz.formats.rrd.blueprint import cost_range
from psoviz.formats.rrd.recorder import RerunRecorder
from psoviz.rerun_binary import rerun_command

from helpers import small_scenario

GBEST_LENGTH_RGB = (60, 190, 90)  # psoviz.formats.rrd.scene.SERIES_RGBA["gbest_length"]
WINDOW = (1600, 900)
# Where the "Path cost" plot is in the default layout at WINDOW, as fractions of the picture
# (rows, columns): right half, metrics grid's top left, its legend's corner (right third) left out.
PATH_COST_PLOT = ((0.565, 0.735), (0.515, 0.66))


def test_the_cost_range_fits_the_feasible_costs_and_the_optimum() -> None:
    lo, hi = cost_range([13.1, 13.0, 12.9], 12.85)
    assert lo < 12.85 and 13.1 < hi and hi - lo < 0.4
    assert cost_range([], 12.85) is None
    lo, hi = cost_range([5.0, 5.0], 5.0)  # a flat run still gets a visible range
    assert lo < 5.0 < hi


@pytest.mark.slow
def test_the_default_view_shows_the_convergence_curve_over_most_of_its_plot(tmp_path) -> None:
    path = tmp_path / "run.rrd"
    psoviz.plan(small_scenario(40, 150), observers=[RerunRecorder(path)])
    png = tmp_path / "default.png"
    runtime = tmp_path / "xdg"
    runtime.mkdir(mode=0o700)
    env = {**os.environ, "RUST_LOG": "error", "XDG_RUNTIME_DIR": str(runtime)}
    with open(path, "rb") as stdin:  # on stdin: a path is loaded lazily, the shot shows only static data
        subprocess.run([*rerun_command(), "--headless", "--screenshot-to", str(png), "--window-size",
                        f"{WINDOW[0]}x{WINDOW[1]}", "-"], stdin=stdin, env=env, check=True, timeout=120,
                       capture_output=True, start_new_session=True)
    from PIL import Image

    image = np.asarray(Image.open(png).convert("RGB")).astype(int)
    h, w = image.shape[:2]
    (top, bottom), (left, right) = PATH_COST_PLOT
    plot = image[int(top * h):int(bottom * h), int(left * w):int(right * w)]
    curve = np.abs(plot - GBEST_LENGTH_RGB).sum(axis=-1) < 60
    rows = np.flatnonzero(curve.any(axis=1))
    assert len(rows), "no gbest length curve in the Path cost plot"
    span = (rows.max() - rows.min()) / plot.shape[0]
    assert span > 0.5, f"the convergence curve spans {span:.0%} of its plot's height"
