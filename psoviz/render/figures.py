"""The entry points: PNGs of a recording's views, and animated GIFs of one view."""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Iterable, Sequence

from ..outputs import write_atomically
from ..errors import InputError
from ..formats.rrd.blueprint import VIEWS
from ..formats.rrd.comparison_blueprint import COMPARISON_VIEWS
from ..formats.rrd.recording_info import RecordingInfo, check_iteration, read_recording_info
from .viewer import DEFAULT_SIZE, Viewer, check_size, pillow

__all__ = ["animate", "frame_iterations", "make_gif", "render"]


def render(
    recording: str | Path,
    out_dir: str | Path,
    views: Iterable[str] | None = None,
    iteration: int | None = None,
    size: tuple[int, int] = DEFAULT_SIZE,
    *,
    timeout: float = 60.0,
) -> list[Path]:
    """Write one PNG per view of ``recording`` at ``iteration`` (None: the last), ``size`` pixels.

    Files are named ``<recording stem>-<view>.png`` (``-<iteration>`` added when one is
    given) in ``out_dir``, created if needed. Views (None: all of the recording's): of a run,
    ``"2d"`` the map from above, ``"3d"`` blocks and paths from the start's corner,
    ``"metrics"`` gbest length against the optimum; of a comparison (``psoviz compare``),
    ``"paths"`` every global best over the map, ``"costs"`` the global-best cost curves,
    ``"swarms"`` the swarms side by side.
    """
    recording = Path(recording)
    info = read_recording_info(recording)
    known = COMPARISON_VIEWS if info.comparison is not None else VIEWS
    views = list(known if views is None else views)
    for view in views:
        if view not in known:
            kind = "a comparison recording" if info.comparison is not None else "a run's recording"
            raise InputError(f"unknown view {view!r} for {kind}: expected one of {', '.join(known)}")
    if not views:
        raise InputError("views: expected at least one of " + ", ".join(known))
    size = check_size(size)
    check_iteration(info, iteration, recording)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    suffix = "" if iteration is None else f"-{iteration}"
    written = []
    for view in dict.fromkeys(views):
        out = out_dir / f"{recording.stem}-{view}{suffix}.png"
        if view == "swarms":
            written.append(write_atomically(out, _swarms(recording, info, size, iteration, timeout)))
            continue
        with Viewer(recording, view, size, info=info, timeout=timeout) as viewer:
            written.append(viewer.save(out, iteration))
    return written


def _swarms(recording: Path, info: RecordingInfo, size: tuple[int, int], iteration: int | None,
            timeout: float) -> bytes:
    """The contenders' swarms side by side: one shot of each, ``size`` split between them, joined."""
    Image = pillow("the swarms side by side")
    names = info.comparison.contenders  # "swarms" is a view of comparison recordings only
    width = max(64, size[0] // max(1, len(names)))
    shots = []
    for name in names:
        with Viewer(recording, f"swarm:{name}", (width, size[1]), info=info, timeout=timeout) as viewer:
            shots.append(Image.open(io.BytesIO(viewer.shot(iteration))).convert("RGB"))
    sheet = Image.new("RGB", (width * len(shots), size[1]), "white")
    for i, shot in enumerate(shots):
        sheet.paste(shot, (i * width, 0))
    out = io.BytesIO()
    sheet.save(out, format="PNG")
    return out.getvalue()


def frame_iterations(info: RecordingInfo, frames: int) -> list[int]:
    """``frames`` iterations spread evenly from the first to the last, both included."""
    if isinstance(frames, bool) or not isinstance(frames, int) or frames < 1:
        raise InputError(f"frames: expected a whole number >= 1, got {frames!r}")
    first, last = info.first_iteration, info.last_iteration
    if frames == 1 or last == first:
        return [last]
    count = min(frames, last - first + 1)
    return sorted({round(first + (last - first) * i / (count - 1)) for i in range(count)})


def animate(
    recording: str | Path,
    out: str | Path,
    view: str = "2d",
    iterations: Sequence[int] | None = None,
    *,
    frames: int = 30,
    size: tuple[int, int] = (800, 450),
    fps: float = 10.0,
    timeout: float = 60.0,
) -> Path:
    """An animated GIF of one view over ``iterations`` (default: ``frames`` spread evenly).

    One viewer shows every frame: 30 frames of a 50-particle run at 800x450 took about
    6 s on 2 cores with llvmpipe (start 0.6 s, 0.15-0.25 s a frame, GIF 0.3 s). Needs Pillow.
    """
    pillow("an animation")
    recording = Path(recording)
    info = read_recording_info(recording)
    chosen = list(iterations) if iterations is not None else frame_iterations(info, frames)
    if not chosen:
        raise InputError("iterations: expected at least one iteration")
    for iteration in chosen:
        check_iteration(info, iteration, recording)
    with Viewer(recording, view, size, info=info, timeout=timeout) as viewer:
        pngs = [viewer.shot(i) for i in chosen]
    return make_gif(pngs, out, fps=fps)


def make_gif(
    frames: Sequence[str | Path | bytes], out: str | Path, *, fps: float = 10.0, hold_last: float = 1.5
) -> Path:
    """Assemble PNG frames (paths or bytes) into a looping GIF; the last frame is held ``hold_last`` s.

    Every frame uses one palette, drawn from a sample of the frames: no colour flicker
    between frames, and about four times faster than a palette per frame.
    """
    Image = pillow("an animation")
    if not frames:
        raise InputError("make_gif: expected at least one frame")
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not (fps > 0 and math.isfinite(fps)):
        raise InputError(f"fps: expected a positive number, got {fps!r}")
    images = [
        Image.open(io.BytesIO(f) if isinstance(f, (bytes, bytearray)) else f).convert("RGB") for f in frames
    ]
    if len({image.size for image in images}) != 1:
        raise InputError("make_gif: the frames differ in size")
    width, height = images[0].size
    sample = images[:: max(1, len(images) // 8)][:8] + [images[-1]]
    sheet = Image.new("RGB", (width, height * len(sample)))
    for i, image in enumerate(sample):
        sheet.paste(image, (0, i * height))
    palette = sheet.quantize(colors=255, method=Image.Quantize.MEDIANCUT)
    indexed = [image.quantize(palette=palette, dither=Image.Dither.NONE) for image in images]
    step = max(int(round(1000 / fps)), 20)
    durations = [step] * len(indexed)
    durations[-1] = max(step, int(hold_last * 1000))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    gif = io.BytesIO()
    indexed[0].save(gif, format="GIF", save_all=True, append_images=indexed[1:], duration=durations, loop=0)
    return write_atomically(out, gif.getvalue())
