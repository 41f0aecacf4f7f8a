"""The static Rerun scene: the world a recording shows before the first iteration.

:func:`log_static` logs the 2D map (occupancy image, grid, border, obstacles, start, goal,
optimal path), the 3D floor and obstacle blocks, and the constant styling of the
per-iteration entities, once, as static data, for
:class:`~psoviz.formats.rrd.recorder.RerunRecorder`; rerun (and yaml) are imported on first use.
"""

from __future__ import annotations

import struct
import zlib
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from . import schema

if TYPE_CHECKING:  # rerun is imported lazily: `import psoviz` stays light
    from ...planner import RunInfo

__all__ = ["log_static"]

# Colours (RGB or RGBA, as the suffix says).
FREE_RGB = (250, 250, 247)
OBSTACLE_RGB = (90, 90, 96)
INFLATED_RGB = (196, 196, 204)
GRID_RGBA = (215, 215, 215, 255)
BORDER_RGBA = (40, 40, 40, 255)
START_RGBA = (30, 150, 60, 255)
GOAL_RGBA = (200, 40, 140, 255)
OPTIMUM_RGBA = (20, 110, 230, 255)
GBEST_RGBA = (240, 80, 0, 255)
PBEST_RGBA = (120, 120, 120, 90)
BLOCK3D_RGBA = (130, 120, 110, 255)
SERIES_RGBA = {  # time-series colours, distinct within each plot of the default blueprint
    "gbest_cost": GBEST_RGBA, "gbest_length": (60, 190, 90, 255),
    "mean_cost": (240, 160, 40, 255), "median_cost": (170, 90, 220, 255),
    "diversity": (40, 190, 200, 255), "mean_speed": (230, 210, 60, 255), "rho": (220, 70, 150, 255),
    "feasible_fraction": (60, 190, 90, 255), "inertia": (160, 160, 160, 255),
}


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
    image[:] = FREE_RGB
    layers = ((scenario.obstacle_bounds(inflated=True), INFLATED_RGB), (scenario.obstacle_bounds(inflated=False), OBSTACLE_RGB))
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


def log_static(rec: Any, run: RunInfo) -> None:
    """Log the static scene on ``rec``, once: the 2D map, the 3D floor and blocks, the per-iteration
    entities' constant styling, the time series' styling and the scenario document."""
    context = _particle_context(run.scenario.pso.particles)
    log = lambda path, *parts: rec.log(path, *parts, static=True)  # noqa: E731
    _log_map(log, run, context)
    _log_swarm_styling(log, run)
    _log_scene_3d(log, run, context)
    _log_series_and_document(log, run)


def _particle_context(n: int) -> Any:
    """The AnnotationContext ``particle i`` with its colour for class ids 0..n-1, as one arrow array.

    The same value as ``rr.AnnotationContext([rr.AnnotationInfo(id=i, label=..., color=...), ...])``
    (a test compares them), without n Python objects: 0.26 s of CPU at 10,000 particles that way,
    0.01 s this way (benchmarks/bench_recording.py measures the recorders at 10,000 x 100).
    """
    import pyarrow as pa
    import rerun as rr

    kind = rr.AnnotationContext([rr.AnnotationInfo(id=0, label="", color=[0, 0, 0, 0])]).context.as_arrow_array().type
    item = kind.value_type
    description = item.field("class_description").type
    ids = pa.array(np.arange(n, dtype=np.uint16))
    rgba = _particle_colors(n).astype(np.uint32)
    packed = (rgba[:, 0] << 24) | (rgba[:, 1] << 16) | (rgba[:, 2] << 8) | rgba[:, 3]  # Rerun's 0xRRGGBBAA
    info = pa.StructArray.from_arrays([ids, pa.array([f"particle {i}" for i in range(n)]), pa.array(packed)],
                                      fields=list(description.field("info").type))
    no_offsets = pa.array(np.zeros(n + 1, dtype=np.int32))
    keypoints = [pa.ListArray.from_arrays(no_offsets, pa.array([], type=t.value_type), type=t)
                 for t in (description.field("keypoint_annotations").type, description.field("keypoint_connections").type)]
    descriptions = pa.StructArray.from_arrays([info, *keypoints], fields=list(description))
    classes = pa.StructArray.from_arrays([ids, descriptions], fields=list(item))
    return rr.AnnotationContext.from_fields(
        context=pa.ListArray.from_arrays(pa.array(np.array([0, n], dtype=np.int32)), classes, type=kind))


def _log_map(log: Callable[..., None], run: RunInfo, context: Any) -> None:
    """The 2D map: y up (the viewer's 2D convention is y down), particle identities, the world."""
    import rerun as rr

    s = run.scenario
    w, h = s.width, s.height
    log(schema.WORLD_2D, rr.Transform3D(translation=[0.0, h, 0.0], scale=[1.0, -1.0, 1.0]), context)
    image, resolution = _occupancy(s)
    log(schema.MAP_IMAGE, rr.Transform3D(scale=[1.0 / resolution, 1.0 / resolution, 1.0]),
        rr.EncodedImage(contents=_png(image), media_type="image/png", draw_order=-20.0))
    grid = _segments(w, h, _grid_step(max(w, h)))
    if len(grid):
        log(schema.MAP_GRID, rr.LineStrips2D(grid, radii=-0.5, colors=GRID_RGBA, draw_order=-10.0))
    log(schema.MAP_BORDER, rr.LineStrips2D([_rectangle(w, h)], radii=-1.5, colors=BORDER_RGBA, draw_order=-5.0))
    raw = s.obstacle_bounds(inflated=False)
    if len(raw):
        log(schema.MAP_OBSTACLES, rr.Boxes2D(
            mins=raw[:, :2], sizes=raw[:, 2:] - raw[:, :2], labels=_obstacle_labels(raw), show_labels=False,
            colors=OBSTACLE_RGB + (255,), radii=-1.0, draw_order=-4.0))
        if s.clearance > 0:
            inflated = s.obstacle_bounds(inflated=True)
            log(schema.MAP_INFLATED, rr.Boxes2D(
                mins=inflated[:, :2], sizes=inflated[:, 2:] - inflated[:, :2],
                colors=(150, 150, 160, 255), radii=-0.5, draw_order=-4.5))
    log(schema.MAP_START, rr.Points2D([s.start], labels="start", radii=-6.0, colors=START_RGBA, draw_order=30.0))
    log(schema.MAP_GOAL, rr.Points2D([s.goal], labels="goal", radii=-6.0, colors=GOAL_RGBA, draw_order=30.0))
    optimum = run.optimum
    if optimum.reachable:
        log(schema.MAP_OPTIMUM, rr.LineStrips2D(
            [optimum.path.astype(np.float32)], radii=-1.2, colors=OPTIMUM_RGBA, draw_order=25.0,
            labels=f"optimum {optimum.length:.4g} ({optimum.method})", show_labels=False))


def _obstacle_labels(rects: np.ndarray) -> list[str]:
    return [f"obstacle {i}" for i in range(len(rects))]


def _log_swarm_styling(log: Callable[..., None], run: RunInfo) -> None:
    """The per-iteration 2D entities' constant styling."""
    import rerun as rr

    n, k = run.scenario.pso.particles, run.scenario.pso.waypoints
    log(schema.SWARM_PATHS, rr.LineStrips2D.from_fields(
        radii=-0.6, draw_order=5.0, class_ids=np.arange(n, dtype=np.uint16)))
    log(schema.SWARM_WAYPOINTS, rr.Points2D.from_fields(
        radii=-1.6, draw_order=6.0, class_ids=np.repeat(np.arange(n, dtype=np.uint16), k)))
    log(schema.SWARM_VELOCITIES, rr.Arrows2D.from_fields(
        radii=-0.5, draw_order=4.0, class_ids=np.repeat(np.arange(n, dtype=np.uint16), k)))
    log(schema.SWARM_PBEST, rr.LineStrips2D.from_fields(radii=-0.5, colors=PBEST_RGBA, draw_order=3.0))
    log(schema.GBEST_PATH, rr.LineStrips2D.from_fields(
        radii=-3.0, colors=GBEST_RGBA, draw_order=20.0, labels="gbest", show_labels=False))


def _log_scene_3d(log: Callable[..., None], run: RunInfo, context: Any) -> None:
    """3D: z up, obstacles as blocks on the floor, the swarm's constant styling."""
    import rerun as rr

    s, optimum = run.scenario, run.optimum
    w, h = s.width, s.height
    extent = max(w, h)
    n = s.pso.particles
    log(schema.WORLD_3D, rr.ViewCoordinates.RIGHT_HAND_Z_UP, context)
    border = np.column_stack([_rectangle(w, h), np.zeros(5, np.float32)])
    log(schema.SCENE_FLOOR, rr.LineStrips3D([border, *_segments(w, h, _grid_step(extent), z=0.0)],
                                            radii=-0.5, colors=GRID_RGBA))
    height = 0.1 * min(w, h)
    raw = s.obstacle_bounds(inflated=False)
    if len(raw):
        log(schema.SCENE_OBSTACLES, rr.Boxes3D(**_blocks(raw, height), fill_mode="solid",
                                               colors=BLOCK3D_RGBA, labels=_obstacle_labels(raw), show_labels=False))
        if s.clearance > 0:
            log(schema.SCENE_INFLATED, rr.Boxes3D(**_blocks(s.obstacle_bounds(inflated=True), height),
                                                  colors=(150, 150, 160, 255), radii=-0.5))
    log(schema.SCENE_START, rr.Points3D([[*s.start, 0.0]], labels="start", radii=-6.0, colors=START_RGBA))
    log(schema.SCENE_GOAL, rr.Points3D([[*s.goal, 0.0]], labels="goal", radii=-6.0, colors=GOAL_RGBA))
    if optimum.reachable:
        path3 = np.column_stack([optimum.path, np.zeros(len(optimum.path))]).astype(np.float32)
        log(schema.SCENE_OPTIMUM, rr.LineStrips3D([path3 + [0, 0, 0.002 * extent]], radii=-1.2, colors=OPTIMUM_RGBA))
    log(schema.SCENE_GBEST, rr.LineStrips3D.from_fields(radii=-3.0, colors=GBEST_RGBA))
    log(schema.SCENE_SWARM, rr.LineStrips3D.from_fields(radii=-0.6, class_ids=np.arange(n, dtype=np.uint16)))


def _log_series_and_document(log: Callable[..., None], run: RunInfo) -> None:
    """The time series' styling and the resolved scenario as YAML."""
    import rerun as rr
    import yaml

    for name in schema.METRIC_NAMES:
        log(schema.metric_path(name), rr.SeriesLines(names=name.replace("_", " "), colors=SERIES_RGBA.get(name)))
    if run.optimum.reachable:
        log(schema.OPTIMAL_LENGTH_SERIES, rr.SeriesLines(names="optimal length", colors=OPTIMUM_RGBA))
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)  # libyaml when present: the same text, faster
    text = yaml.dump(run.scenario.to_dict(), Dumper=dumper, sort_keys=False, default_flow_style=None, allow_unicode=True)
    log(schema.RUN_SCENARIO, rr.TextDocument(text, media_type=rr.MediaType.TEXT))
