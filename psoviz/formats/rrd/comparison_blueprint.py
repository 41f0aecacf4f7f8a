"""The layout of a comparison recording, and its figures for :mod:`psoviz.render`.

The default blueprint: the contenders' global-best paths together over the map and the exact
optimum | their global-best cost curves in one plot (and the fork's line), over the swarms
side by side. :func:`comparison_figure` holds one of those views alone for a picture:
``"paths"``, ``"costs"`` or ``"swarm:<name>"`` (the render joins the swarms into one image).
"""

from __future__ import annotations

from typing import Any, Sequence

from ...errors import InputError
from . import schema
from .figure import alone

__all__ = ["COMPARISON_VIEWS", "comparison_blueprint", "comparison_figure", "contender_color"]

COMPARISON_VIEWS = ("paths", "costs", "swarms")
# Contender colours: apart from the optimum's blue, the start's green and the goal's magenta.
_PALETTE = (
    (240, 80, 0, 255), (120, 60, 200, 255), (0, 150, 150, 255), (200, 150, 0, 255),
    (140, 80, 40, 255), (90, 90, 90, 255), (230, 40, 120, 255), (40, 120, 40, 255),
)


def contender_color(index: int) -> tuple[int, int, int, int]:
    return _PALETTE[index % len(_PALETTE)]


def _root(name: str) -> str:
    return f"/{schema.contender_root(name)}"


def _bounds(width: float, height: float, margin: float) -> Any:
    import rerun.blueprint as rrb

    pad = margin * max(width, height)
    return rrb.VisualBounds2D(x_range=[-pad, width + pad], y_range=[-pad, height + pad])


def paths_view(names: Sequence[str], width: float, height: float, *, view_name: str = "Global-best paths",
               titlebar: bool = True) -> Any:
    """Every contender's global-best path over the shared map and the exact optimum (blue)."""
    import rerun as rr
    import rerun.blueprint as rrb

    return rrb.Spatial2DView(
        name=view_name, origin="/", titlebar=titlebar,
        contents=[f"+ /{schema.WORLD_2D}/**", f"- /{schema.WORLD_2D}/swarm/**", f"- /{schema.GBEST_PATH}",
                  *[f"+ {_root(n)}/{schema.GBEST_PATH}" for n in names]],
        visual_bounds=_bounds(width, height, 0.03),
        overrides={f"{_root(n)}/{schema.GBEST_PATH}": rr.LineStrips2D.from_fields(
            colors=contender_color(i), labels=n, show_labels=True, radii=-2.5) for i, n in enumerate(names)},
    )


def costs_view(names: Sequence[str], cost_range: tuple[float, float] | None, *, fork: bool = False,
               view_name: str = "Global-best cost", titlebar: bool = True) -> Any:
    """Every contender's global-best cost over the iterations, the optimum, the fork's line."""
    import rerun as rr
    import rerun.blueprint as rrb

    first = _root(names[0]) if names else ""
    contents = [f"{_root(n)}/{schema.metric_path('gbest_cost')}" for n in names]
    contents.append(f"{first}/{schema.OPTIMAL_LENGTH_SERIES}")
    if fork:
        contents.append(f"/{schema.COMPARISON_FORK}")
    overrides: dict[str, Any] = {
        f"{_root(n)}/{schema.metric_path('gbest_cost')}": rr.SeriesLines.from_fields(
            names=n, colors=contender_color(i), widths=2.5) for i, n in enumerate(names)}
    return rrb.TimeSeriesView(
        name=view_name, origin="/", contents=contents, titlebar=titlebar, overrides=overrides,
        plot_legend=rrb.PlotLegend(corner="RightTop", visible=True),
        axis_y=rrb.ScalarAxis(range=cost_range) if cost_range is not None else None,
    )


def swarm_view(name: str, index: int, width: float, height: float, *, view_name: str | None = None,
               titlebar: bool = True) -> Any:
    """One contender's swarm (current paths and waypoints) and global best over its map."""
    import rerun as rr
    import rerun.blueprint as rrb

    root = _root(name)
    return rrb.Spatial2DView(
        name=view_name or f"{name}: swarm", origin="/", titlebar=titlebar,
        contents=[f"+ {root}/{schema.WORLD_2D}/**", f"- {root}/{schema.SWARM_PBEST}",
                  f"- {root}/{schema.SWARM_VELOCITIES}"],
        visual_bounds=_bounds(width, height, 0.03),
        overrides={
            f"{root}/{schema.SWARM_PATHS}": rr.LineStrips2D.from_fields(show_labels=False),
            f"{root}/{schema.SWARM_WAYPOINTS}": rr.Points2D.from_fields(show_labels=False),
            # Its name on its global best: a figure of one swarm has no title bar.
            f"{root}/{schema.GBEST_PATH}": rr.LineStrips2D.from_fields(
                colors=contender_color(index), labels=name, show_labels=True),
        },
    )


def comparison_blueprint(names: Sequence[str], width: float, height: float,
                         cost_range: tuple[float, float] | None = None, *, fork: bool = False) -> Any:
    """The layout a comparison recording opens with (see the module's docstring)."""
    import rerun.blueprint as rrb

    names = list(names)
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                paths_view(names, width, height),
                rrb.Vertical(
                    costs_view(names, cost_range, fork=fork),
                    rrb.Tabs(
                        rrb.TextDocumentView(name="Results", origin=f"/{schema.COMPARISON_SUMMARY}"),
                        rrb.TextLogView(name="Events", origin=f"/{schema.COMPARISON_EVENTS}"),
                    ),
                    row_shares=[3, 1],
                ),
                column_shares=[1, 1],
            ),
            rrb.Horizontal(*[swarm_view(n, i, width, height) for i, n in enumerate(names)]),
            row_shares=[3, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=schema.TIMELINE),
        collapse_panels=False,
    )


def comparison_figure(view: str, names: Sequence[str], width: float, height: float,
                      cost_range: tuple[float, float] | None, *, fork: bool, view_name: str) -> Any:
    """A blueprint of one view alone and no panels: ``paths``, ``costs`` or ``swarm:<name>``."""

    if view == "paths":
        part = paths_view(names, width, height, view_name=view_name, titlebar=False)
    elif view == "costs":
        part = costs_view(names, cost_range, fork=fork, view_name=view_name, titlebar=False)
    elif view.startswith("swarm:") and view[len("swarm:"):] in names:
        name = view[len("swarm:"):]
        part = swarm_view(name, list(names).index(name), width, height, view_name=view_name, titlebar=False)
    else:
        raise InputError(f"unknown comparison view {view!r}: expected paths, costs or swarm:<contender>")
    return alone(part)
