"""The figure gallery: the paper's four environments, run, recorded and rendered headlessly.

For each environment of the paper (Figs. 1-4) the shipped scenario is planned with its own
PSO settings, recorded with the Rerun recorder into a temporary directory and rendered by the
real Rerun viewer (:mod:`psoviz.render`) at the last iteration: the 2D map (paper Figs. 1a,
2a/b, 3a/b, 4a/b), the 3D scene (Figs. 1b, 2c, 3c, 4c) and the convergence plot. One
environment also gets a GIF of the swarm converging. A README beside the pictures sets each
run's path length next to the paper's reported length and the exact optimum::

    from psoviz.gallery import build_gallery
    gallery = build_gallery("docs/figures", seed=0)          # what `psoviz gallery` runs
    print(gallery.seconds, gallery.animation_seconds)

File names are stable (``three_obstacles-2d.png``, ``-3d.png``, ``-metrics.png``,
``three_obstacles-swarm.gif``, ``README.md``), so regenerating replaces the files in place.
PNGs are recompressed losslessly, and quantized to 256 colours only if still above
``max_png_bytes``, to keep them small enough for git.
"""

from __future__ import annotations

import io
import math
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from .outputs import write_atomically
from .errors import InputError

__all__ = ["PAPER", "PaperEnvironment", "GalleryEntry", "Gallery", "build_gallery", "map_size", "readme_text"]

README = "README.md"
DEFAULT_SIZE = (1200, 800)
GIF_SIZE = (450, 450)  # the map part of an 800x450 frame, without the side bands
GIF_FRAMES = 30
MAX_PNG_BYTES = 300_000


@dataclass(frozen=True)
class PaperEnvironment:
    """One environment of the paper: its scenario file, reported length and figure numbers."""

    name: str  # the scenario's file stem and name
    title: str
    length: float  # the path length the paper reports for population size 100
    figures_2d: str
    figure_3d: str


PAPER: dict[str, PaperEnvironment] = {
    e.name: e
    for e in (
        PaperEnvironment("no_obstacle", "No obstacle", 12.73, "Fig. 1a", "Fig. 1b"),
        PaperEnvironment("one_obstacle", "One obstacle", 13.87, "Figs. 2a/b", "Fig. 2c"),
        PaperEnvironment("two_obstacles", "Two obstacles", 15.06, "Figs. 3a/b", "Fig. 3c"),
        PaperEnvironment("three_obstacles", "Three obstacles", 15.07, "Figs. 4a/b", "Fig. 4c"),
    )
}


@dataclass(frozen=True)
class GalleryEntry:
    """One environment's run and its pictures."""

    paper: PaperEnvironment
    description: str
    particles: int
    waypoints: int
    iterations: int
    stop_reason: str
    seed: int
    path_length: float
    optimal_length: float
    gap_percent: float  # NaN when the path collides
    collision_free: bool
    images: dict[str, Path]  # view -> PNG
    plan_seconds: float
    render_seconds: float

    @property
    def paper_gap_percent(self) -> float:
        """How much longer the paper's reported path is than the exact optimum."""
        return (self.paper.length / self.optimal_length - 1.0) * 100.0


@dataclass(frozen=True)
class Gallery:
    """What :func:`build_gallery` wrote."""

    out_dir: Path
    entries: tuple[GalleryEntry, ...]
    readme: Path
    animation: Path | None
    animation_frames: int
    animation_seconds: float
    seconds: float

    @property
    def files(self) -> list[Path]:
        pictures = [p for e in self.entries for p in e.images.values()]
        return pictures + ([self.animation] if self.animation is not None else []) + [self.readme]


def default_scenarios_dir() -> Path:
    """The repository's scenarios/ (a source checkout), else ./scenarios."""
    beside = Path(__file__).resolve().parents[1] / "scenarios"
    return beside if beside.is_dir() else Path.cwd() / "scenarios"


def map_size(width: float, height: float, size: tuple[int, int]) -> tuple[int, int]:
    """The largest picture inside ``size`` with the aspect of the 2D view's bounds.

    The 2D view shows the world with a 3 % margin (psoviz.render) and letterboxes the rest
    in black; a picture of the world's own aspect has no bands.
    """
    margin = 0.03 * max(width, height)
    aspect = (width + 2 * margin) / (height + 2 * margin)
    w, h = size
    if aspect * h <= w:
        return max(16, round(aspect * h)), h
    return w, max(16, round(w / aspect))


def eased_iterations(last: int, frames: int) -> list[int]:
    """``frames`` iterations from 0 to ``last``, denser early on (quadratic), where the swarm moves most.

    Distinct and increasing, both ends included; every iteration when there are fewer than ``frames``.
    """
    if frames < 2 or last < 1:
        return [max(last, 0)]
    if last < frames:
        return list(range(last + 1))
    chosen: list[int] = []
    for i in range(frames):
        chosen.append(max(round(last * (i / (frames - 1)) ** 2), chosen[-1] + 1 if chosen else 0))
    return chosen


def compress_png(path: Path, max_bytes: int = MAX_PNG_BYTES) -> int:
    """Recompress a PNG losslessly; quantize it to 256 colours only if still above ``max_bytes``."""
    from PIL import Image

    image = Image.open(path).convert("RGB")
    out = io.BytesIO()
    image.save(out, format="PNG", optimize=True)
    if out.tell() > max_bytes:
        out = io.BytesIO()
        image.quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).save(
            out, format="PNG", optimize=True
        )
    write_atomically(path, out.getvalue())
    return out.tell()


def _gallery_entry(name: str, scenario: Any, recording: Path, out: Path, seed: int, size: tuple[int, int],
                   max_png_bytes: int) -> tuple[GalleryEntry, Any]:
    """Plan one environment into ``recording``, render its three figures; the entry and the result."""
    from . import render as rendering
    from .formats.rrd.recorder import RerunRecorder
    from .planner import plan

    t0 = time.perf_counter()
    result = plan(scenario, seed=seed, observers=[RerunRecorder(recording)])
    t1 = time.perf_counter()
    images = {}
    square = map_size(scenario.width, scenario.height, size)
    for views, view_size in ((("2d",), square), (("3d", "metrics"), size)):
        for view, png in zip(views, rendering.render(recording, out, views=views, size=view_size)):
            compress_png(png, max_png_bytes)
            images[view] = png
    entry = GalleryEntry(
        paper=PAPER[name], description=scenario.description, particles=scenario.pso.particles,
        waypoints=scenario.pso.waypoints, iterations=result.iterations, stop_reason=result.stop_reason,
        seed=result.seed, path_length=result.path_length, optimal_length=result.optimal_length,
        gap_percent=result.gap_percent,
        collision_free=result.collision_free, images=images, plan_seconds=t1 - t0,
        render_seconds=time.perf_counter() - t1,
    )
    return entry, result


def _check_environments(environments: Sequence[str], animation: str | None) -> None:
    unknown = [name for name in environments if name not in PAPER]
    if unknown or not environments:
        raise InputError(f"environments: expected some of {', '.join(PAPER)}, got {list(environments)!r}")
    if animation is not None and animation not in environments:
        raise InputError(f"animation: {animation!r} is not among the environments {list(environments)!r}")


def build_gallery(
    out_dir: str | Path = "docs/figures",
    *,
    environments: Sequence[str] = tuple(PAPER),
    scenarios_dir: str | Path | None = None,
    seed: int = 0,
    size: tuple[int, int] = DEFAULT_SIZE,
    particles: int | None = None,
    iterations: int | None = None,
    animation: str | None = "three_obstacles",
    gif_frames: int = GIF_FRAMES,
    gif_size: tuple[int, int] = GIF_SIZE,
    max_png_bytes: int = MAX_PNG_BYTES,
    log: Callable[[str], None] | None = None,
) -> Gallery:
    """Run, record and render each environment into ``out_dir`` and write its README.

    ``size`` is the 3D and convergence pictures' size; the 2D map keeps the world's aspect
    within it (800x800 for the paper's square grid at 1200x800). ``particles`` and
    ``iterations`` override the scenarios' settings (for quick tries and tests).
    ``animation`` names the environment animated in 2D (None: no GIF); it must be one of
    ``environments``. ``log`` receives one line per step, with timings.
    """
    from . import render as rendering
    from .scenario_yaml import load_scenario

    began = time.perf_counter()
    say = log or (lambda line: None)
    _check_environments(environments, animation)
    source = Path(scenarios_dir) if scenarios_dir is not None else default_scenarios_dir()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    entries: list[GalleryEntry] = []
    gif: Path | None = None
    gif_seconds, frames = 0.0, 0
    with tempfile.TemporaryDirectory(prefix="psoviz-gallery-") as temp:
        for name in dict.fromkeys(environments):
            scenario = load_scenario(source / f"{name}.yaml").with_pso(particles=particles, iterations=iterations)
            recording = Path(temp) / f"{name}.rrd"
            entry, result = _gallery_entry(name, scenario, recording, out, seed, size, max_png_bytes)
            entries.append(entry)
            say(f"{name}: plan {entry.plan_seconds:.1f} s (length {entry.path_length:.4f}, optimum "
                f"{entry.optimal_length:.4f}, gap {_gap(entry.gap_percent)}), 3 figures in {entry.render_seconds:.1f} s")
            if name == animation:
                t3 = time.perf_counter()
                steps = eased_iterations(result.iterations, gif_frames)
                gif = rendering.animate(recording, out / f"{name}-swarm.gif", view="2d", iterations=steps,
                                        size=map_size(scenario.width, scenario.height, gif_size), fps=8.0)
                gif_seconds, frames = time.perf_counter() - t3, len(steps)
                say(f"{name}: GIF of {frames} frames in {gif_seconds:.1f} s ({gif.stat().st_size / 1e6:.2f} MB)")

    seconds = time.perf_counter() - began
    readme = out / README
    gallery = Gallery(out, tuple(entries), readme, gif, frames, gif_seconds, seconds)
    readme.write_text(readme_text(gallery))
    total = sum(p.stat().st_size for p in gallery.files)
    say(f"gallery: {len(gallery.files)} files, {total / 1e6:.2f} MB, in {seconds:.1f} s -> {readme}")
    return gallery


# --- the README ------------------------------------------------------------------------


def _gap(value: float) -> str:
    return "n/a (collides)" if not math.isfinite(value) else f"{value:+.3f} %"


def _settings(entry: GalleryEntry) -> str:
    return (
        f"{entry.particles} particles, {entry.waypoints} waypoints, {entry.iterations} iterations "
        f"({entry.stop_reason}), seed {entry.seed}"
    )


def table_row(entry: GalleryEntry) -> str:
    """The environment's numbers as one Markdown table row (see TABLE_HEADER)."""
    p = entry.paper
    return (
        f"| {p.title} | {p.length:.2f} | {_gap(entry.paper_gap_percent)} | {entry.path_length:.4f} "
        f"| {entry.optimal_length:.4f} | {_gap(entry.gap_percent)} | {'yes' if entry.collision_free else 'NO'} |"
    )


TABLE_HEADER = (
    "| Environment | Paper's length | Paper vs optimum | psoviz length | Exact optimum | psoviz gap "
    "| Collision-free |\n"
    "|---|---:|---:|---:|---:|---:|:---:|"
)


def _environment_section(entry: GalleryEntry) -> list[str]:
    """One environment's README section: its numbers, then its three pictures side by side."""
    p, images = entry.paper, entry.images
    return [
        "",
        f"## {p.title} (paper {p.figures_2d}, {p.figure_3d})",
        "",
        f"{entry.description}. Run: {_settings(entry)}.",
        "",
        TABLE_HEADER,
        table_row(entry),
        "",
        f"| 2D (paper {p.figures_2d}) | 3D (paper {p.figure_3d}) | Convergence |",
        "|---|---|---|",
        "| " + " | ".join(
            f"![{p.title}, {view}]({images[view].name})" if view in images else ""
            for view in ("2d", "3d", "metrics")
        ) + " |",
    ]


def readme_text(gallery: Gallery) -> str:
    """The gallery's README: a summary table, then each environment's numbers and pictures."""
    lines = [
        "# Figures: the paper's environments, planned and rendered by psoviz",
        "",
        "<!-- Generated by `psoviz gallery`; edit psoviz/gallery.py, not this file. -->",
        "",
        "The four 10 x 10 environments of *PSO path planning* (WCE 2018, Figs. 1-4), each planned by",
        "psoviz's PSO with the shipped scenario's settings, recorded to a Rerun `.rrd` and rendered at",
        "the last iteration by the real Rerun viewer, headless (`psoviz.render`). Lengths are Euclidean,",
        "start (0.5, 0.5) to goal (9.5, 9.5). The exact optimum is the shortest collision-free path",
        "(visibility graph); a gap is how much longer a path is than it.",
        "",
        TABLE_HEADER,
        *(table_row(e) for e in gallery.entries),
        "",
        "The paper's lengths are of paths through cell mid-points (its sums add horizontal and",
        "vertical steps between cells), hence longer than the exact optimum in the environments",
        "with obstacles; psoviz's waypoints move freely in the plane.",
        "",
        "In the pictures: orange, the PSO global best; blue, the exact optimum; green, the start;",
        "magenta, the goal; grey, the obstacles. The 2D map also draws every particle's current",
        "path and waypoints (thin, one colour per particle); personal bests and velocities are in",
        "the recording (open the .rrd) but left out of these figures, as in the paper's.",
        "In 3D the obstacles are blocks and each particle's path floats at a height growing with",
        "its cost above the optimum (colliding paths highest); the global best lies on the floor.",
        "The convergence plot is the global best's length against the exact optimum, by iteration;",
        "its y axis spans only the run's own range, so that small gains look large.",
    ]
    for entry in gallery.entries:
        lines += _environment_section(entry)
    if gallery.animation is not None:
        lines += [
            "",
            "## The swarm converging",
            "",
            f"![The swarm converging]({gallery.animation.name})",
            "",
            f"{gallery.animation_frames} frames of the 2D view, from iteration 0 to the last, denser early on",
            "(where the swarm moves most).",
        ]
    cores = os.cpu_count() or 1
    timing = f"This gallery took {gallery.seconds:.0f} s to build on {cores} CPU cores, with Mesa's software renderer"
    if gallery.animation is not None:
        timing += f"; the animation alone {gallery.animation_seconds:.0f} s"
    lines += ["", "## Regenerating", "", "```", "psoviz gallery --out docs/figures --seed 0", "```", "",
              timing + "."]
    return "\n".join(lines) + "\n"
