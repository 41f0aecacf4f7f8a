"""Rerun blueprints: the layout a recording opens with, and one per view for figures.

:func:`default_blueprint` is sent with every recording (2D map, 3D scene, metrics, events,
run); :func:`blueprint` holds one view and no panels, the figure alone, for
:mod:`psoviz.render`; :func:`camera_3d` is where that 3D view looks from.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

from ...errors import InputError
from . import schema
from .figure import alone
from .recording_info import RecordingInfo

__all__ = ["VIEWS", "blueprint", "camera_3d", "cost_range", "default_blueprint", "is_view", "view_name"]

VIEWS = ("2d", "3d", "metrics")
# A comparison recording's figures (psoviz compare): ``swarm:<contender>`` is one swarm.
COMPARISON_FIGURES = ("paths", "costs")


def is_view(view: str) -> bool:
    """Whether ``view`` names a figure: a run's (VIEWS) or a comparison's (paths, costs, swarm:NAME)."""
    return view in VIEWS or view in COMPARISON_FIGURES or view.startswith("swarm:")


def view_name(view: str) -> str:
    """The name the view carries in its blueprint (how the viewer's state reports it)."""
    return f"psoviz-{view}"


def camera_3d(info: RecordingInfo) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(eye position, look target): oblique from the start's corner, at the grid's centre.

    The eye sits behind the start's corner, turned 30 degrees off the start-goal diagonal
    (so a path along the diagonal is not foreshortened), 35 degrees above the floor.
    """
    w, h = info.width, info.height
    sx, sy = info.start if info.start is not None else (0.0, 0.0)
    corner = (0.0 if sx <= w / 2 else w, 0.0 if sy <= h / 2 else h)
    extent = max(w, h)
    target = (w / 2, h / 2, 0.05 * extent)
    azimuth = math.atan2(corner[1] - h / 2, corner[0] - w / 2) + math.radians(30.0)
    elevation = math.radians(35.0)
    distance = 1.3 * extent
    eye = (
        target[0] + distance * math.cos(elevation) * math.cos(azimuth),
        target[1] + distance * math.cos(elevation) * math.sin(azimuth),
        target[2] + distance * math.sin(elevation),
    )
    return eye, target


def blueprint(view: str, info: RecordingInfo) -> Any:
    """A blueprint holding one view and no panels: the figure alone.

    Particle labels ("particle 17", from the recording's AnnotationContext) are hidden:
    with a swarm they pile up into an unreadable cloud.
    """
    import rerun as rr
    import rerun.blueprint as rrb

    if view in COMPARISON_FIGURES or view.startswith("swarm:"):
        return _comparison_figure(view, info)
    margin = 0.03 * max(info.width, info.height)
    if view == "2d":
        # Seen from "/", so that the y-up flip logged on the WORLD_2D root applies.
        part = rrb.Spatial2DView(
            origin="/",
            # Like the paper's figures: the swarm's current paths, not its memory or velocities.
            contents=[f"+ /{schema.WORLD_2D}/**", f"- /{schema.SWARM_PBEST}", f"- /{schema.SWARM_VELOCITIES}"],
            name=view_name(view),
            titlebar=False,
            visual_bounds=rrb.VisualBounds2D(
                x_range=[-margin, info.width + margin], y_range=[-margin, info.height + margin]
            ),
            overrides={
                f"/{schema.SWARM_PATHS}": rr.LineStrips2D.from_fields(show_labels=False),
                f"/{schema.SWARM_WAYPOINTS}": rr.Points2D.from_fields(show_labels=False),
            },
        )
    elif view == "3d":
        eye, target = camera_3d(info)
        part = rrb.Spatial3DView(
            origin=f"/{schema.WORLD_3D}",
            name=view_name(view),
            titlebar=False,
            eye_controls=rrb.EyeControls3D(position=eye, look_target=target, eye_up=[0.0, 0.0, 1.0]),
            # The recording draws its own floor grid; the viewer's endless one only adds noise.
            line_grid=rrb.LineGrid3D(visible=f"/{schema.SCENE_FLOOR}" not in info.entities),
            overrides={f"/{schema.SCENE_SWARM}": rr.LineStrips3D.from_fields(show_labels=False)},
        )
    elif view == "metrics":
        wanted = [f"/{schema.metric_path('gbest_length')}", f"/{schema.OPTIMAL_LENGTH_SERIES}"]
        present = [e for e in wanted if e in info.entities]
        part = rrb.TimeSeriesView(
            origin=f"/{schema.METRICS}",
            contents=present if present else f"/{schema.METRICS}/**",
            name=view_name(view),
            titlebar=False,
            defaults=[rr.SeriesLines.from_fields(widths=2.5)],
            plot_legend=rrb.PlotLegend(corner="RightTop", visible=True),
        )
    else:
        raise InputError(f"unknown view {view!r}: expected one of {', '.join(VIEWS)}")
    return alone(part)


def _comparison_figure(view: str, info: RecordingInfo) -> Any:
    from .comparison_blueprint import comparison_figure

    found = info.comparison
    if found is None:
        raise InputError(f"view {view!r} is a comparison's figure, and this is a run's recording "
                         f"(its views: {', '.join(VIEWS)})")
    return comparison_figure(view, found.contenders, info.width, info.height, found.cost_range,
                             fork=found.fork_iteration is not None, view_name=view_name(view))


def default_blueprint(scenario: Any, optimal_length: float | None = None,
                      cost_range: tuple[float, float] | None = None, extras: Sequence[str] = ()) -> Any:
    """The layout a recording opens with: 2D map | 3D scene over metrics, events and the run.

    The "Path cost" plot's y axis is ``cost_range`` (from :func:`cost_range` of the run's
    collision-free global-best costs: the recorder sends it again at close), else, with
    ``optimal_length``, [0.995, 1.1] x the optimum (a colliding global best costs 1000 more
    and would flatten everything else). ``extras``: the names of a user loop's own time series
    (:data:`~psoviz.formats.rrd.schema.EXTRAS`), one more plot when there are any.
    """
    import rerun.blueprint as rrb

    w, h = scenario.width, scenario.height
    extent = max(w, h)
    margin = 0.04 * extent
    plots = _metric_plots(optimal_length, cost_range)
    if extras:
        plots.append(rrb.TimeSeriesView(
            name="Your metrics", origin=f"/{schema.EXTRAS}",
            contents=[f"/{schema.extra_path(name)}" for name in extras],
            plot_legend=rrb.PlotLegend(corner="RightTop", visible=True),
        ))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(
                name="Swarm (2D)",
                origin="/",
                contents=[f"/{schema.WORLD_2D}/**", f"- /{schema.SWARM_PBEST}", f"- /{schema.SWARM_VELOCITIES}"],
                visual_bounds=rrb.VisualBounds2D(x_range=[-margin, w + margin], y_range=[-margin, h + margin]),
            ),
            rrb.Vertical(
                rrb.Spatial3DView(
                    name="Cost landscape (3D)",
                    origin=f"/{schema.WORLD_3D}",
                    eye_controls=rrb.EyeControls3D(
                        position=[w * 0.5 - 0.3 * extent, -0.55 * extent, 0.7 * extent],
                        look_target=[w * 0.5, h * 0.5, 0.1 * extent],
                        eye_up=[0.0, 0.0, 1.0],
                    ),
                    line_grid=rrb.LineGrid3D(visible=False),
                ),
                rrb.Tabs(
                    rrb.Grid(*plots, grid_columns=2, name="Metrics"),
                    rrb.TextLogView(name="Events", origin=f"/{schema.EVENTS}"),
                    rrb.TextDocumentView(name="Run", origin=f"/{schema.RUN}"),
                    active_tab=0,
                ),
                row_shares=[1, 1],
            ),
            column_shares=[1, 1],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=schema.TIMELINE),
        collapse_panels=False,
    )




_METRIC_PLOTS = {  # the default blueprint's plots: title -> metrics
    "Path cost": ("gbest_cost", "gbest_length", "optimal_length"),
    "Swarm cost": ("mean_cost", "median_cost"),
    "Search": ("diversity", "mean_speed", "rho"),
    "Feasible fraction / inertia": ("feasible_fraction", "inertia"),
}


# Legends where the curves are not: most fall from the top left (path cost, diversity, inertia);
# the swarm's mean cost jumps up to the collision penalty later in a run, so its legend goes left.
_LEGEND_CORNER = {"Swarm cost": "LeftTop"}
_FRACTION_RANGE = (-0.02, 1.05)  # feasible fraction and inertia are fractions: ticks at 0, 0.5, 1


def cost_range(feasible_costs: Any, optimal_length: float | None) -> tuple[float, float] | None:
    """The "Path cost" y range for a run: its collision-free global-best costs and the optimum,
    padded by 8 % of their span (at least 0.1 % of the optimum), so the curve fills the plot."""
    import numpy as np

    values = np.asarray(feasible_costs, dtype=float)
    values = values[np.isfinite(values)]
    if not len(values):
        return None
    lo, hi = float(values.min()), float(values.max())
    if optimal_length is not None and math.isfinite(optimal_length) and optimal_length > 0:
        lo = min(lo, optimal_length)
    pad = max(0.08 * (hi - lo), 1e-3 * max(abs(lo), 1e-9))
    return lo - pad, hi + pad


def _metric_plots(optimal_length: float | None, costs: tuple[float, float] | None = None) -> list[Any]:
    import rerun.blueprint as rrb

    ranges: dict[str, Any] = {"Feasible fraction / inertia": rrb.ScalarAxis(range=_FRACTION_RANGE)}
    if costs is not None:
        ranges["Path cost"] = rrb.ScalarAxis(range=costs)
    elif optimal_length is not None and math.isfinite(optimal_length) and optimal_length > 0:
        ranges["Path cost"] = rrb.ScalarAxis(range=(0.995 * optimal_length, 1.1 * optimal_length))
    return [
        rrb.TimeSeriesView(
            name=title, origin=f"/{schema.METRICS}",
            contents=[f"/{schema.metric_path(name)}" for name in names],
            plot_legend=rrb.PlotLegend(corner=_LEGEND_CORNER.get(title, "RightTop"), visible=True),
            axis_y=ranges.get(title),
        )
        for title, names in _METRIC_PLOTS.items()
    ]
