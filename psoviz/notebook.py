"""Runs inline in Jupyter: the Rerun viewer as a notebook widget, with psoviz's default layout.

Example (in a notebook; needs ``pip install 'psoviz[notebook]'``)::

    import psoviz
    from psoviz.notebook import show, stream

    result = psoviz.plan(psoviz.load_scenario("scenarios/three_obstacles.yaml"))
    show(result)                      # the whole run, replayed into the widget
    show("recordings/three_obstacles.rrd", height=500)   # or a recording on disk
    result = stream(scenario)          # a run drawn in the widget while it is planned

A run is a pure function of its scenario and seed (no wall clock, no global random
state), so :func:`show` of a :class:`~psoviz.planner.Result` plans it again into an
in-memory :class:`rerun.RecordingStream`: the widget gets exactly the data a ``.rrd`` of
that run holds, and no file is written. rerun and rerun-notebook are imported on first use.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import InputError, RecordingError

if TYPE_CHECKING:  # pragma: no cover
    from .planner import Result
    from .scenario import Scenario

__all__ = ["replay", "show", "stream", "viewer"]


def _notebook() -> Any:
    """``rerun.notebook``, or one line saying what to install."""
    try:
        import rerun.notebook as notebook
        import rerun_notebook  # noqa: F401 - the widget itself; rerun.notebook imports without it
    except ImportError:
        raise RecordingError("showing a run in a notebook needs rerun-notebook: pip install 'psoviz[notebook]'") from None
    return notebook


def _stream(name: str) -> Any:
    import rerun as rr

    from .formats.rrd.recorder import APPLICATION_ID

    rec = rr.RecordingStream(APPLICATION_ID, send_properties=False)
    rec.set_log_time_enabled(False)  # as in a .rrd of the run: iterations only, no wall clock
    rec.set_log_tick_enabled(False)
    rec.send_recording_name(name)
    return rec


def viewer(recording: Any, *, width: int | None = None, height: int | None = None, blueprint: Any = None) -> Any:
    """A ``rerun.notebook.Viewer`` widget showing ``recording`` (not displayed yet)."""
    notebook = _notebook()
    return notebook.Viewer(recording=recording, width=width, height=height, blueprint=blueprint)


def replay(result: Result, recording: Any) -> Result:
    """Plan ``result``'s run again into the Rerun stream ``recording``; the replayed result.

    An interrupted run is replayed up to the iteration it reached. Raises
    :class:`~psoviz.errors.RecordingError` if the replay does not end where the run did
    (another psoviz or numpy version than the one that planned it).
    """
    from .formats.rrd.recorder import RerunRecorder
    from .planner import plan

    scenario = result.scenario
    if result.interrupted:
        scenario = scenario.with_pso(iterations=result.iterations)
    again = plan(scenario, seed=result.seed, observers=[RerunRecorder(None, recording=recording)],
                 optimum=result.optimum)
    if again.cost != result.cost or again.iterations != result.iterations:
        raise RecordingError(
            f"replaying {scenario.name} seed {result.seed} ended at cost {again.cost!r} after {again.iterations} "
            f"iterations, not {result.cost!r} after {result.iterations}: planned with another version?")
    return again


def show(run: Result | str | os.PathLike[str], width: int | None = None, height: int | None = None) -> None:
    """Show a run inline: a :class:`~psoviz.planner.Result` of :func:`psoviz.plan`, or a ``.rrd``/``.mcap``.

    Displays a ``rerun.notebook.Viewer`` (returning it would make Jupyter display it twice when
    ``show`` ends a cell; :func:`viewer` gives a widget to keep). A result is replayed (exact, see the
    module docstring) with psoviz's default blueprint; a ``.rrd`` opens with that blueprint
    too; an ``.mcap`` is read by Rerun's own MCAP loader (its Foxglove channels: waypoints,
    world and global best as dots, events; see docs/recording-format.md).
    """
    from .formats.rrd.blueprint import default_blueprint
    from .planner import Result

    if isinstance(run, Result):
        rec = _stream(f"{run.scenario.name} seed {run.seed}")
        widget = viewer(rec, width=width, height=height,
                        blueprint=default_blueprint(run.scenario, run.optimum.length))
        widget.display()
        replay(run, rec)
        return
    path = Path(run)
    if not path.is_file():
        raise InputError(f"{path}: no such recording")
    from .formats import format_of

    kind = format_of(path)
    kind.check(path)  # a damaged file is refused in one line before the widget starts
    rec = _stream(path.name)
    blueprint = None
    if kind.name == "rrd":
        from .formats.rrd.recording_info import read_recording_info

        blueprint = default_blueprint(read_recording_info(path))  # it needs only the world's width and height
    widget = viewer(rec, width=width, height=height, blueprint=blueprint)
    widget.display()
    rec.log_file_from_path(path)


def stream(scenario: Scenario, seed: int | None = None, *, width: int | None = None,
           height: int | None = None) -> Result:
    """Plan ``scenario`` while a displayed viewer widget draws it live; the result."""
    from .formats.rrd.blueprint import default_blueprint
    from .formats.rrd.recorder import RerunRecorder
    from .planner import plan

    rec = _stream(scenario.name)
    viewer(rec, width=width, height=height, blueprint=default_blueprint(scenario)).display()
    return plan(scenario, seed=seed, observers=[RerunRecorder(None, recording=rec)])
