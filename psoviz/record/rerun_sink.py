"""The Rerun recorder: a run's snapshots as a ``.rrd`` file and/or a live viewer.

Example::

    from psoviz.record.rerun_sink import RerunRecorder
    result = psoviz.plan(scenario, observers=[RerunRecorder(Path("run.rrd"))])

Everything is sent on an explicit :class:`rerun.RecordingStream` (never the
global one) with a ``recording_id`` derived from scenario and seed and no log
time, so the same run gives the same recording. Per-iteration data is buffered
in blocks of ``block`` iterations and sent with ``send_columns``: memory stays
bounded and there is no ``log`` call per particle or per iteration.

The file is written under a temporary name (``run.rrd.partial``) and renamed
when the run closes; a failed run leaves nothing. Entity paths are defined in
:mod:`psoviz.record.schema` and documented in docs/recording-format.md.
"""

from __future__ import annotations

import json
import os
import struct
import uuid
import zlib
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError, RecordingError
from . import schema

if TYPE_CHECKING:  # rerun is imported lazily: `import psoviz` stays light
    from ..planner import Result, RunInfo
    from ..pso import SwarmState

__all__ = ["RerunRecorder", "cost_height", "default_blueprint", "recording_id"]

APPLICATION_ID = "psoviz"
_MAX_PARTICLES = 65535  # class ids are uint16
DEFAULT_BLOCK = 64  # recorded swarm iterations buffered before one send_columns per entity
# The time series, the global best and the events are small: to a file they go in blocks this
# many times longer (13 send_columns per block, each ~0.1 ms); a live viewer gets them as often
# as the swarm.
SERIES_BLOCKS = 4
SWARM_BLOCK_BYTES = 32 << 20  # ... and a swarm block holds at most about this much: fewer iterations for huge swarms
_NAMESPACE = uuid.UUID("6f1c2a52-5d1e-4d8e-9a34-2f5b8c0e7a11")  # recording ids of psoviz runs

# Colours (RGBA).
_FREE = (250, 250, 247)
_OBSTACLE = (90, 90, 96)
_INFLATED = (196, 196, 204)
_GRID = (215, 215, 215, 255)
_BORDER = (40, 40, 40, 255)
_START = (30, 150, 60, 255)
_GOAL = (200, 40, 140, 255)
_OPTIMUM = (20, 110, 230, 255)
_GBEST = (240, 80, 0, 255)
_PBEST = (120, 120, 120, 90)
_BLOCK3D = (130, 120, 110, 255)
_SERIES = {  # time-series colours, distinct within each plot of the default blueprint
    "gbest_cost": _GBEST, "gbest_length": (60, 190, 90, 255),
    "mean_cost": (240, 160, 40, 255), "median_cost": (170, 90, 220, 255),
    "diversity": (40, 190, 200, 255), "mean_speed": (230, 210, 60, 255), "rho": (220, 70, 150, 255),
    "feasible_fraction": (60, 190, 90, 255), "inertia": (160, 160, 160, 255),
}


def recording_id(scenario: Any, seed: int) -> str:
    """A stable id for (scenario, seed): the same run always lands in the same recording."""
    canonical = json.dumps({"scenario": scenario.to_dict(), "seed": int(seed)}, sort_keys=True)
    return str(uuid.uuid5(_NAMESPACE, canonical))


def cost_height(costs: np.ndarray, reference_length: float, extent: float) -> np.ndarray:
    """The height of a particle in the 3D view: grows with its cost above the optimum, bounded.

    ``z = extent / 20 * log1p(100 * max(cost - L*, 0) / L*)``, clipped to ``[0, extent / 2]``.
    A path 1 % longer than the optimum floats at ``0.035 extent``; a colliding one (cost
    ~1000 above) near ``0.4 extent``; so convergence is the swarm sinking onto the floor.
    """
    reference = max(float(reference_length), 1e-12)
    excess = np.maximum(np.asarray(costs, dtype=float) - reference, 0.0) / reference
    return np.minimum(extent / 20.0 * np.log1p(100.0 * excess), extent / 2.0)


def _particle_colors(n: int) -> np.ndarray:
    """Distinct, muted colours (n, 4) uint8: golden-ratio hues, HSV to RGB."""
    hue = (np.arange(n) * 0.618033988749895) % 1.0
    saturation, value = 0.55, 0.85
    channel = lambda shift: value - value * saturation * np.clip(  # noqa: E731
        np.minimum((shift + hue * 6) % 6, 4 - (shift + hue * 6) % 6), 0, 1
    )
    out = np.empty((n, 4), dtype=np.uint8)
    out[:, 0], out[:, 1], out[:, 2] = (np.round(channel(k) * 255) for k in (5.0, 3.0, 1.0))
    out[:, 3] = 150
    return out


def _event_level(text: str) -> str:
    """The TextLog level of a planner event."""
    if text.startswith("stagnation"):
        return "WARN"
    if text.startswith("perturbation"):
        return "DEBUG"
    return "INFO"


def _grid_step(extent: float) -> float:
    """Grid spacing: one cell for small worlds, a round number giving <= ~50 lines otherwise."""
    if extent <= 50:
        return 1.0
    raw = extent / 50
    magnitude = 10 ** np.floor(np.log10(raw))
    return float(next(m * magnitude for m in (1, 2, 5, 10) if m * magnitude >= raw))


def _segments(width: float, height: float, step: float, z: float | None = None) -> np.ndarray:
    """Grid lines (L, 2, 2|3) over [0, width] x [0, height]."""
    xs = np.arange(step, width - 1e-9, step)
    ys = np.arange(step, height - 1e-9, step)
    lines = [((x, 0.0), (x, height)) for x in xs] + [((0.0, y), (width, y)) for y in ys]
    out = np.array(lines, dtype=np.float32).reshape(-1, 2, 2)
    if z is not None:
        out = np.concatenate([out, np.full(out.shape[:2] + (1,), z, np.float32)], axis=-1)
    return out


def _blocks(rects: np.ndarray, height: float) -> dict[str, np.ndarray]:
    """Boxes3D centres and half sizes of rectangles (M, 4) standing on z = 0."""
    z = np.full(len(rects), height / 2)
    return {
        "centers": np.column_stack([(rects[:, :2] + rects[:, 2:]) / 2, z]),
        "half_sizes": np.column_stack([(rects[:, 2:] - rects[:, :2]) / 2, z]),
    }


def _rectangle(width: float, height: float) -> np.ndarray:
    return np.array([[0, 0], [width, 0], [width, height], [0, height], [0, 0]], dtype=np.float32)


def _occupancy(scenario: Any) -> tuple[np.ndarray, float]:
    """An RGB image of the map (free, inflated footprint, obstacles) and its pixels per unit."""
    extent = max(scenario.width, scenario.height)
    # ~512 pixels across: whole pixels per unit up to 512 cells, so unit obstacles have exact edges
    resolution = float(np.floor(512.0 / extent)) if extent <= 512 else 512.0 / extent
    w_px, h_px = int(np.ceil(scenario.width * resolution)), int(np.ceil(scenario.height * resolution))
    x = (np.arange(w_px) + 0.5) / resolution
    y = (np.arange(h_px) + 0.5) / resolution
    image = np.empty((h_px, w_px, 3), dtype=np.uint8)
    image[:] = _FREE
    layers = ((scenario.obstacle_bounds(inflated=True), _INFLATED), (scenario.obstacle_bounds(inflated=False), _OBSTACLE))
    for rects, colour in layers:
        for x0, y0, x1, y1 in rects:  # pixel centres in [x0, x1] x [y0, y1]: x and y are sorted
            cols = slice(np.searchsorted(x, x0, "left"), np.searchsorted(x, x1, "right"))
            rows = slice(np.searchsorted(y, y0, "left"), np.searchsorted(y, y1, "right"))
            image[rows, cols] = colour
    return image, resolution  # row r covers y in [r, r + 1) / resolution: the flip puts it upright


def _png(image: np.ndarray) -> bytes:
    """An RGB uint8 image (h, w, 3) as PNG bytes (the map is mostly flat colour: a few KB)."""
    height, width = image.shape[:2]
    rows = np.concatenate([np.zeros((height, 1), np.uint8), image.reshape(height, -1)], axis=1)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)  # 8-bit RGB
    pixels = zlib.compress(rows.tobytes(), 1)  # fastest: the map is mostly flat colour (a few KB anyway)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", pixels) + chunk(b"IEND", b"")


@lru_cache(maxsize=None)
def _strip_type(dimensions: int) -> Any:
    """The arrow type of Rerun's LineStrip2D/3D component, asked from the SDK itself."""
    import rerun as rr

    batch = rr.components.LineStrip2DBatch if dimensions == 2 else rr.components.LineStrip3DBatch
    return batch(np.zeros((1, 2, dimensions), np.float32)).as_arrow_array().type


def _strips(points: np.ndarray) -> Any:
    """``(count, P, D)`` float32 polylines of equal length as one arrow array.

    Given numpy, the SDK computes the list offsets with a Python loop over the strips;
    built here they cost one ``arange``.
    """
    import pyarrow as pa

    count, p, d = points.shape
    strip_type = _strip_type(d)
    flat = pa.array(np.ascontiguousarray(points, dtype=np.float32).reshape(-1))
    inner = pa.FixedSizeListArray.from_arrays(flat, type=strip_type.value_type)
    return pa.ListArray.from_arrays(pa.array(np.arange(0, (count + 1) * p, p, dtype=np.int32)), inner, type=strip_type)


def default_blueprint(scenario: Any, optimal_length: float | None = None) -> Any:
    """The layout a recording opens with: 2D map | 3D scene over metrics, events and the run.

    With ``optimal_length`` the path-cost plot opens zoomed on [0.98, 1.3] x the optimum
    (a colliding global best costs 1000 more and would flatten everything else).
    """
    import rerun.blueprint as rrb

    w, h = scenario.width, scenario.height
    extent = max(w, h)
    margin = 0.04 * extent
    series = {
        "Path cost": ("gbest_cost", "gbest_length", "optimal_length"),
        "Swarm cost": ("mean_cost", "median_cost"),
        "Search": ("diversity", "mean_speed", "rho"),
        "Feasible fraction / inertia": ("feasible_fraction", "inertia"),
    }
    zoom = None
    if optimal_length is not None and np.isfinite(optimal_length) and optimal_length > 0:
        zoom = rrb.ScalarAxis(range=(0.98 * optimal_length, 1.3 * optimal_length))
    plots = [
        rrb.TimeSeriesView(
            name=title, origin=f"/{schema.METRICS}",
            contents=[f"/{schema.metric_path(name)}" for name in names],
            plot_legend=rrb.PlotLegend(visible=True),
            axis_y=zoom if title == "Path cost" else None,
        )
        for title, names in series.items()
    ]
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


class _SeriesBlock:
    """Every iteration: the metrics and the global best. One instance per send (see _flush)."""

    def __init__(self, capacity: int, k: int):
        self.capacity, self.k, self.count = capacity, k, 0
        self.iterations = np.empty(capacity, dtype=np.int64)
        self.metrics = np.empty((len(schema.METRIC_NAMES), capacity))
        self.gbest = np.empty((capacity, k, 2))  # the global best's waypoints
        self.leader = np.empty(capacity, dtype=np.int64)


class _SwarmBlock:
    """Recorded iterations: every particle, as given (paths are built per block at the send)."""

    def __init__(self, capacity: int, n: int, k: int):
        self.capacity, self.n, self.k, self.count = capacity, n, k, 0
        self.iterations = np.empty(capacity, dtype=np.int64)
        self.positions = np.empty((capacity, n, k, 2))
        self.pbest = np.empty((capacity, n, k, 2))
        self.velocities = np.empty((capacity, n, k, 2), dtype=np.float32)
        self.values = {name: np.empty((capacity, n)) for name in schema.PARTICLE_VALUES}
        self.values["collision_free"] = np.empty((capacity, n), dtype=bool)


class RerunRecorder:
    """An observer that records a run for Rerun: a ``.rrd`` file, a spawned viewer, a gRPC URL.

    Every iteration's metrics, global best and events are recorded. The swarm
    itself (every particle's path, waypoints, velocities, personal best, cost
    terms and 3D height) is recorded at iterations 0, N, 2N, ... for
    ``record_every=N``, and always at the last one: the state carrying the
    ``stop: ...`` event, or ``result.final_state`` of an interrupted run.

    ``path`` is written as ``path.partial`` and renamed when the run closes; a
    failed run (``close(None)``) deletes it. ``spawn`` starts a local viewer,
    ``connect`` streams to a viewer's gRPC URL (``rerun+http://host:9876/proxy``).
    """

    def __init__(
        self,
        path: str | Path | None,
        *,
        spawn: bool = False,
        connect: str | None = None,
        record_every: int = 1,
        block: int = DEFAULT_BLOCK,
    ):
        if path is None and not spawn and not connect:
            raise InputError("RerunRecorder needs a file path, spawn=True or a connect URL")
        for name, value in (("record_every", record_every), ("block", block)):
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise InputError(f"{name}: expected a whole number >= 1, got {value!r}")
        self.path = Path(path) if path is not None else None
        self.spawn = spawn
        self.connect = connect
        self.record_every = record_every
        self.block_size = block
        self.series_block_size = block if spawn or connect else block * SERIES_BLOCKS
        self._rec: Any = None
        self._run: RunInfo | None = None
        self._series: _SeriesBlock | None = None
        self._swarm: _SwarmBlock | None = None
        self._events: list[tuple[int, str, str]] = []
        self._last_series: int | None = None
        self._last_swarm: int | None = None
        self._recorded = 0  # swarm rows
        self._closed = False

    @property
    def partial_path(self) -> Path | None:
        """Where the file is written until the run closes."""
        return self.path.with_name(self.path.name + ".partial") if self.path is not None else None

    @property
    def iterations_recorded(self) -> int:
        """Swarm snapshots recorded so far."""
        return self._recorded

    # --- lifecycle ---------------------------------------------------------------

    def open(self, run: RunInfo) -> None:
        import rerun as rr

        if self._rec is not None or self._closed:
            raise RecordingError("RerunRecorder.open called twice; use one recorder per run")
        self._run = run
        scenario = run.scenario
        if scenario.pso.particles > _MAX_PARTICLES:
            raise RecordingError(
                f"cannot record {scenario.pso.particles} particles for Rerun: at most {_MAX_PARTICLES} "
                "(particles are told apart by 16-bit class ids)"
            )
        sinks: list[Any] = []
        if self.path is not None:
            sinks.append(rr.FileSink(str(self._create_partial())))
        rec = rr.RecordingStream(
            APPLICATION_ID, recording_id=recording_id(scenario, run.seed), send_properties=False
        )
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        try:
            if self.spawn:
                rec.spawn(connect=False)
                sinks.append(rr.GrpcSink())
            if self.connect:
                sinks.append(rr.GrpcSink(self.connect))
            rec.set_sinks(*sinks, default_blueprint=default_blueprint(scenario, run.optimum.length))
            self._rec = rec
            rec.send_recording_name(f"{scenario.name} seed {run.seed}")
            self._log_static(run)
            self._log_status(schema.STATUS_INCOMPLETE, None)
            rec.flush()  # static data goes through the batcher: on disk now, in case the process dies
        except Exception as exc:
            self._rec = None
            rec.disconnect()
            self._discard()
            if isinstance(exc, RecordingError):
                raise
            raise RecordingError(f"cannot start the Rerun recording: {exc}") from exc

    def write(self, state: SwarmState) -> None:
        if self._rec is None or self._closed:
            raise RecordingError("RerunRecorder.write called before open or after close")
        self._events.extend((state.iteration, text, _event_level(text)) for text in state.events)
        self._append_series(state)
        last = any(text.startswith("stop: ") for text in state.events)
        if last or self._last_swarm is None or state.iteration % self.record_every == 0:
            self._append_swarm(state)

    def flush(self) -> None:
        """Send the buffered iterations now (a live viewer catches up; the file is written out)."""
        if self._rec is not None:
            self._flush()
            self._rec.flush()

    def close(self, result: Result | None) -> None:
        """Finish the file (``result``) or delete it (``None``: the run failed). Idempotent."""
        if self._closed:
            return
        self._closed = True
        if self._rec is None:  # never opened, or open failed and cleaned up
            return
        try:
            if result is not None:
                final = result.final_state
                if final is not None and self._last_series != final.iteration:
                    self._append_series(final)
                if final is not None and self._last_swarm != final.iteration:
                    self._append_swarm(final)
                self._flush()
                status = schema.STATUS_INTERRUPTED if result.interrupted else schema.STATUS_COMPLETE
                self._log_status(status, result)
        finally:
            rec, self._rec = self._rec, None
            rec.flush()
            rec.disconnect()
            if result is None:
                self._discard()
        if result is not None and self.path is not None:
            try:
                os.replace(self.partial_path, self.path)
            except OSError as exc:
                raise RecordingError(f"cannot write recording {self.path}: {exc.strerror or exc}") from None

    def __enter__(self) -> "RerunRecorder":
        return self

    def __exit__(self, *exc_info: Any) -> None:
        self.close(None)  # a no-op after plan() closed it; otherwise the run failed

    @property
    def _opened_run(self) -> RunInfo:
        if self._run is None:
            raise RecordingError("RerunRecorder used before open")
        return self._run

    # --- files -------------------------------------------------------------------

    def _create_partial(self) -> Path:
        """Create the temporary file now, so an unwritable place fails here with its name."""
        partial = self.partial_path
        if partial is None or self.path is None:
            raise RecordingError("RerunRecorder has no file to write")
        if self.path.is_dir():
            raise RecordingError(f"cannot write recording {self.path}: it is a directory")
        if not self.path.parent.is_dir():
            raise RecordingError(f"cannot write recording {self.path}: directory {self.path.parent} does not exist")
        try:
            with open(partial, "wb"):
                pass
        except OSError as exc:
            raise RecordingError(f"cannot write recording {self.path}: {exc.strerror or exc}") from None
        return partial

    def _discard(self) -> None:
        partial = self.partial_path
        if partial is not None:
            try:
                partial.unlink()
            except FileNotFoundError:
                pass

    # --- static scene --------------------------------------------------------------

    def _log_static(self, run: RunInfo) -> None:
        import rerun as rr
        import yaml

        rec, s = self._rec, run.scenario
        w, h = s.width, s.height
        extent = max(w, h)
        n = s.pso.particles
        log = lambda path, *parts: rec.log(path, *parts, static=True)  # noqa: E731

        colors = _particle_colors(n)
        context = rr.AnnotationContext(
            [rr.AnnotationInfo(id=i, label=f"particle {i}", color=colors[i].tolist()) for i in range(n)]
        )
        # 2D: y up (the viewer's 2D convention is y down), particle identities.
        log(schema.WORLD_2D, rr.Transform3D(translation=[0.0, h, 0.0], scale=[1.0, -1.0, 1.0]), context)
        image, resolution = _occupancy(s)
        log(schema.MAP_IMAGE, rr.Transform3D(scale=[1.0 / resolution, 1.0 / resolution, 1.0]),
            rr.EncodedImage(contents=_png(image), media_type="image/png", draw_order=-20.0))
        grid = _segments(w, h, _grid_step(extent))
        if len(grid):
            log(schema.MAP_GRID, rr.LineStrips2D(grid, radii=-0.5, colors=_GRID, draw_order=-10.0))
        log(schema.MAP_BORDER, rr.LineStrips2D([_rectangle(w, h)], radii=-1.5, colors=_BORDER, draw_order=-5.0))
        raw = s.obstacle_bounds(inflated=False)
        if len(raw):
            labels = [f"obstacle {i}" for i in range(len(raw))]
            log(schema.MAP_OBSTACLES, rr.Boxes2D(
                mins=raw[:, :2], sizes=raw[:, 2:] - raw[:, :2], labels=labels, show_labels=False,
                colors=_OBSTACLE + (255,), radii=-1.0, draw_order=-4.0))
            if s.clearance > 0:
                inflated = s.obstacle_bounds(inflated=True)
                log(schema.MAP_INFLATED, rr.Boxes2D(
                    mins=inflated[:, :2], sizes=inflated[:, 2:] - inflated[:, :2],
                    colors=(150, 150, 160, 255), radii=-0.5, draw_order=-4.5))
        log(schema.MAP_START, rr.Points2D([s.start], labels="start", radii=-6.0, colors=_START, draw_order=30.0))
        log(schema.MAP_GOAL, rr.Points2D([s.goal], labels="goal", radii=-6.0, colors=_GOAL, draw_order=30.0))
        optimum = run.optimum
        if optimum.reachable:
            log(schema.MAP_OPTIMUM, rr.LineStrips2D(
                [optimum.path.astype(np.float32)], radii=-1.2, colors=_OPTIMUM, draw_order=25.0,
                labels=f"optimum {optimum.length:.4g} ({optimum.method})", show_labels=False))
        # Per-iteration entities: constant styling once.
        log(schema.SWARM_PATHS, rr.LineStrips2D.from_fields(
            radii=-0.6, draw_order=5.0, class_ids=np.arange(n, dtype=np.uint16)))
        log(schema.SWARM_WAYPOINTS, rr.Points2D.from_fields(
            radii=-1.6, draw_order=6.0, class_ids=np.repeat(np.arange(n, dtype=np.uint16), s.pso.waypoints)))
        log(schema.SWARM_VELOCITIES, rr.Arrows2D.from_fields(
            radii=-0.5, draw_order=4.0, class_ids=np.repeat(np.arange(n, dtype=np.uint16), s.pso.waypoints)))
        log(schema.SWARM_PBEST, rr.LineStrips2D.from_fields(radii=-0.5, colors=_PBEST, draw_order=3.0))
        log(schema.GBEST_PATH, rr.LineStrips2D.from_fields(
            radii=-3.0, colors=_GBEST, draw_order=20.0, labels="gbest", show_labels=False))

        # 3D: z up, obstacles as blocks on the floor.
        log(schema.WORLD_3D, rr.ViewCoordinates.RIGHT_HAND_Z_UP, context)
        border = np.column_stack([_rectangle(w, h), np.zeros(5, np.float32)])
        log(schema.SCENE_FLOOR, rr.LineStrips3D([border, *_segments(w, h, _grid_step(extent), z=0.0)],
                                                radii=-0.5, colors=_GRID))
        height = 0.1 * min(w, h)
        if len(raw):
            log(schema.SCENE_OBSTACLES, rr.Boxes3D(**_blocks(raw, height), fill_mode="solid",
                                                   colors=_BLOCK3D, labels=labels, show_labels=False))
            if s.clearance > 0:
                log(schema.SCENE_INFLATED, rr.Boxes3D(**_blocks(s.obstacle_bounds(inflated=True), height),
                                                      colors=(150, 150, 160, 255), radii=-0.5))
        log(schema.SCENE_START, rr.Points3D([[*s.start, 0.0]], labels="start", radii=-6.0, colors=_START))
        log(schema.SCENE_GOAL, rr.Points3D([[*s.goal, 0.0]], labels="goal", radii=-6.0, colors=_GOAL))
        if optimum.reachable:
            path3 = np.column_stack([optimum.path, np.zeros(len(optimum.path))]).astype(np.float32)
            log(schema.SCENE_OPTIMUM, rr.LineStrips3D([path3 + [0, 0, 0.002 * extent]], radii=-1.2, colors=_OPTIMUM))
        log(schema.SCENE_GBEST, rr.LineStrips3D.from_fields(radii=-3.0, colors=_GBEST))
        log(schema.SCENE_SWARM, rr.LineStrips3D.from_fields(radii=-0.6, class_ids=np.arange(n, dtype=np.uint16)))

        # Time series styling, the scenario document.
        for name in schema.METRIC_NAMES:
            log(schema.metric_path(name), rr.SeriesLines(names=name.replace("_", " "), colors=_SERIES.get(name)))
        if optimum.reachable:
            log(schema.OPTIMAL_LENGTH_SERIES, rr.SeriesLines(names="optimal length", colors=_OPTIMUM))
        dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)  # libyaml when present: the same text, faster
        text = yaml.dump(s.to_dict(), Dumper=dumper, sort_keys=False, default_flow_style=None, allow_unicode=True)
        log(schema.RUN_SCENARIO, rr.TextDocument(text, media_type=rr.MediaType.TEXT))

    def _log_status(self, status: str, result: Result | None) -> None:
        import rerun as rr

        run = self._opened_run
        s = run.scenario
        fields: dict[str, Any] = {
            "status": status,
            "scenario": s.name,
            "seed": int(run.seed),
            "particles": int(s.pso.particles),
            "waypoints": int(s.pso.waypoints),
            "record_every": int(self.record_every),
            "psoviz_version": run.versions.get("psoviz", ""),
        }
        if run.optimum.reachable:
            fields["optimal_length"] = float(run.optimum.length)
        lines = [f"# {s.name}, seed {run.seed}: {status}"]
        if result is None:
            lines.append("The run is in progress, or its process ended before closing the recording.")
        else:
            fields.update(
                stop_reason=result.stop_reason,
                iterations=int(result.iterations),
                iterations_recorded=int(self._recorded),
                gbest_cost=float(result.cost),
                gbest_length=float(result.path_length),
                collision_free=bool(result.collision_free),
            )
            lines += [
                f"- stop reason: {result.stop_reason} after {result.iterations} iterations "
                f"({self._recorded} recorded)",
                f"- gbest cost {result.cost:.10g}, path length {result.path_length:.10g} "
                f"(optimum {run.optimum.length:.10g}, {run.optimum.method})",
                f"- collision-free: {'yes' if result.collision_free else 'no'}",
            ]
            metrics = result.final_state.metrics
            lines.append("- final metrics: " + ", ".join(f"{k} {v:.6g}" for k, v in metrics.items()))
        self._rec.log(
            schema.RUN_STATUS,
            rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN),
            rr.AnyValues(**fields),
            static=True,
        )

    # --- per iteration -------------------------------------------------------------

    def _append_series(self, state: SwarmState) -> None:
        if self._series is None:
            self._series = _SeriesBlock(self.series_block_size, state.positions.shape[1])
        b, i = self._series, self._series.count
        b.iterations[i] = state.iteration
        metrics = state.metrics
        b.metrics[:, i] = [metrics.get(name, np.nan) for name in schema.METRIC_NAMES]
        b.gbest[i] = state.gbest_position
        b.leader[i] = state.gbest_index
        b.count += 1
        self._last_series = state.iteration
        if b.count == b.capacity:
            self._flush_series()

    def _append_swarm(self, state: SwarmState) -> None:
        if self._swarm is None:
            # a snapshot in the block: (n, K, 2) positions and pbest (float64), velocities (float32), 6 (n,) values
            per_state = state.positions.size * 20 + state.particles * 48
            capacity = min(self.block_size, max(1, SWARM_BLOCK_BYTES // per_state))
            self._swarm = _SwarmBlock(capacity, *state.positions.shape[:2])
        b, i = self._swarm, self._swarm.count
        if state.positions.shape != b.positions.shape[1:]:
            raise RecordingError(
                f"the swarm changed shape at iteration {state.iteration}: "
                f"{state.positions.shape} positions, {b.positions.shape[1:]} before"
            )
        b.iterations[i] = state.iteration
        b.positions[i] = state.positions
        b.pbest[i] = state.pbest_positions
        b.velocities[i] = state.velocities
        v = b.values
        v["cost"][i] = state.costs
        v["length"][i] = state.terms.length
        v["collision"][i] = state.terms.collision
        v["bounds"][i] = state.terms.bounds
        v["pbest_cost"][i] = state.pbest_costs
        v["collision_free"][i] = state.terms.collision_free
        b.count += 1
        self._recorded += 1
        self._last_swarm = state.iteration
        if b.count == b.capacity:
            self._flush_swarm()

    def _reference_length(self) -> float:
        run = self._opened_run
        if run.optimum.reachable:
            return run.optimum.length
        return float(np.linalg.norm(np.subtract(run.scenario.goal, run.scenario.start)))

    def _flush(self) -> None:
        self._flush_swarm()
        self._flush_series()

    # Rerun keeps zero-copy views of the arrays it is given until it has encoded them, in
    # another thread: a block is never written again once sent, the next one is a new block.

    def _flush_series(self) -> None:
        import pyarrow as pa
        import rerun as rr

        rec, b = self._rec, self._series
        if b is not None and b.count:
            m = b.count
            run = self._opened_run
            time = [rr.TimeColumn(schema.TIMELINE, sequence=b.iterations[:m])]
            for row, name in enumerate(schema.METRIC_NAMES):
                rec.send_columns(schema.metric_path(name), time, rr.Scalars.columns(scalars=b.metrics[row, :m]))
            if run.optimum.reachable:
                rec.send_columns(schema.OPTIMAL_LENGTH_SERIES, time,
                                 rr.Scalars.columns(scalars=np.full(m, run.optimum.length)))
            gbest = run.cost.paths(b.gbest[:m])  # (m, P, 2)
            rec.send_columns(schema.GBEST_PATH, time, [
                *rr.LineStrips2D.columns(strips=_strips(gbest)),
                *rr.AnyValues.columns(particle=pa.array(b.leader[:m])),
            ])
            on_floor = np.zeros(gbest.shape[:2] + (3,), np.float32)
            on_floor[..., :2] = gbest
            rec.send_columns(schema.SCENE_GBEST, time, rr.LineStrips3D.columns(strips=_strips(on_floor)))
            self._series = _SeriesBlock(b.capacity, b.k)
        self._flush_events()

    def _flush_swarm(self) -> None:
        import pyarrow as pa
        import rerun as rr

        rec, b = self._rec, self._swarm
        if b is None or not b.count:
            return
        m, n, k = b.count, b.n, b.k
        run = self._opened_run
        time = [rr.TimeColumn(schema.TIMELINE, sequence=b.iterations[:m])]
        per_particle, per_waypoint = np.full(m, n), np.full(m, n * k)
        paths = run.cost.paths(b.positions[:m].reshape(m * n, k, 2)).astype(np.float32)  # (m n, P, 2)
        values = {name: pa.array(b.values[name][:m].reshape(-1)) for name in schema.PARTICLE_VALUES}
        rec.send_columns(schema.SWARM_PATHS, time, [
            *rr.LineStrips2D.columns(strips=_strips(paths)).partition(per_particle),
            # pyarrow arrays: given numpy, AnyValues wraps every value in a Python list (slow)
            *rr.AnyValues.columns(**values).partition(per_particle),
        ])
        waypoints = b.positions[:m].reshape(-1, 2).astype(np.float32)
        rec.send_columns(schema.SWARM_WAYPOINTS, time,
                         rr.Points2D.columns(positions=waypoints).partition(per_waypoint))
        rec.send_columns(schema.SWARM_VELOCITIES, time, rr.Arrows2D.columns(
            origins=waypoints, vectors=b.velocities[:m].reshape(-1, 2)).partition(per_waypoint))
        pbest = run.cost.paths(b.pbest[:m].reshape(m * n, k, 2))
        rec.send_columns(schema.SWARM_PBEST, time,
                         rr.LineStrips2D.columns(strips=_strips(pbest)).partition(per_particle))
        scenario = run.scenario
        heights = cost_height(b.values["cost"][:m], self._reference_length(), max(scenario.width, scenario.height))
        lifted = np.empty(paths.shape[:2] + (3,), dtype=np.float32)
        lifted[..., :2] = paths
        lifted[..., 2] = heights.reshape(-1, 1)
        rec.send_columns(schema.SCENE_SWARM, time,
                         rr.LineStrips3D.columns(strips=_strips(lifted)).partition(per_particle))
        self._swarm = _SwarmBlock(b.capacity, n, k)

    def _flush_events(self) -> None:
        import rerun as rr

        if not self._events:
            return
        iterations, texts, levels = zip(*self._events)
        self._rec.send_columns(
            schema.EVENTS,
            [rr.TimeColumn(schema.TIMELINE, sequence=np.array(iterations, dtype=np.int64))],
            rr.TextLog.columns(text=list(texts), level=list(levels)),
        )
        self._events = []
