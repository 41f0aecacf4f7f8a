"""One view of one recording, shot at any iteration: :class:`Viewer`.

The one module that decides what the viewer shows; the process itself is
:mod:`psoviz.render.headless`. Each view is shot by its own headless viewer, fed on stdin
the recording (a path is loaded lazily and shows only the static data), then a one-view
blueprint with every panel hidden, saved under the recording's application id. The viewer
counts as loaded when the blueprint's view exists and the ``iteration`` timeline reaches the
recording's last iteration; it reports that as soon as one entity has it, so the first shot
is repeated until two in a row agree (the other entities' last blocks are in by then). The
experimental ``ViewerClient`` moves the time cursor (``set_time(..., play_state="paused")``)
and takes a screenshot of the view alone (``take_screenshot(view_id)``). Measured on 2 cores
with llvmpipe: a viewer starts and loads in 0.2-0.6 s; a shot takes 0.2-0.7 s at 1600x900 and
0.04-0.3 s at 800x450 (more particles, more lines). One view at many iterations (an
animation) costs one start.

Screenshots through the client come at one pixel per point; the view is smaller than the
window by the viewer's own chrome, so the window is grown by that margin and a picture
comes out at exactly the requested size.

Why not ``rerun --headless --screenshot-to out.png - < run.rrd``: it works (about 0.9 s,
at twice the window size, without the top band), but it shows the last iteration only
and needs one process per view; the client gives any iteration and many frames per process,
and one code path keeps every picture alike.
"""

from __future__ import annotations

import io
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

from ..outputs import write_atomically
from ..errors import InputError, RenderError
from ..formats.rrd import schema
from ..formats.rrd.blueprint import VIEWS, blueprint, is_view, view_name
from .headless import HeadlessViewer, png_size
from ..formats.rrd.recording_info import RecordingInfo, check_iteration, read_recording_info

__all__ = ["DEFAULT_SIZE", "MAX_SIZE", "Viewer", "check_size", "pillow"]

DEFAULT_SIZE = (1600, 900)
MAX_SIZE = 8192

# Window size minus view size, in points, with every panel hidden and no view title bar
# (measured with rerun 0.41: a 37-point band at the top, a 3.5-point margin around the view).
# Corrected from the first screenshot if another version lays the window out differently.
_CHROME_GUESS = (7, 43)
_chrome: tuple[int, int] | None = None



class Viewer:
    """A headless viewer showing one view of one recording; a context manager.

    ``shot(iteration)`` returns the view at that iteration as PNG bytes of exactly ``size``.
    The viewer runs in its own process group, killed on ``close`` (safe to call twice).
    ``timeout`` bounds the viewer's start and the loading of the recording, in seconds.
    """

    def __init__(
        self,
        recording: str | Path,
        view: str = "2d",
        size: tuple[int, int] = DEFAULT_SIZE,
        *,
        info: RecordingInfo | None = None,
        timeout: float = 60.0,
    ):
        if not is_view(view):
            raise InputError(f"unknown view {view!r}: expected one of {', '.join(VIEWS)}")
        self.recording = Path(recording)
        self.view = view
        self.size = check_size(size)
        self.info = info if info is not None else read_recording_info(self.recording)
        self.timeout = float(timeout)
        self._process: HeadlessViewer | None = None
        self._view_id: str | None = None
        self._starts = 0
        self._settled = False  # whether a shot has shown all of the recording yet
        self._home: Path | None = Path(tempfile.mkdtemp(prefix="psoviz-render-"))
        try:
            self._blueprint = self._home / f"{view}.rbl"
            blueprint(view, self.info).save(self.info.application_id, str(self._blueprint))
            self._start(_chrome or _CHROME_GUESS)
        except BaseException:
            self.close()
            raise

    # lifecycle

    def __enter__(self) -> "Viewer":
        return self

    def __exit__(self, *exc_info: Any) -> None:
        self.close()

    def close(self) -> None:
        """Kill the viewer's process group and remove its private files."""
        self._stop_process()
        home, self._home = self._home, None
        if home is not None:
            shutil.rmtree(home, ignore_errors=True)

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass

    # pictures

    def shot(self, iteration: int | None = None) -> bytes:
        """The view at ``iteration`` (None: the last recorded one), as PNG bytes of ``size``.

        With ``record_every > 1`` an iteration between two recorded ones shows the
        latest recorded one before it.
        """
        global _chrome
        target = self._iteration(iteration)
        png = self._take(target)
        got = png_size(png)
        if got != self.size:
            # Another viewer version, another layout: learn its chrome, restart once.
            chrome = (self._window[0] - got[0], self._window[1] - got[1])
            if chrome != (_chrome or _CHROME_GUESS) and all(0 <= c < 400 for c in chrome):
                _chrome = chrome
                self._stop_process()
                self._start(chrome)
                png = self._take(target)
                got = png_size(png)
            if got != self.size:
                png = _fit(png, self.size)
        return png

    def save(self, out: str | Path, iteration: int | None = None) -> Path:
        """Write the view at ``iteration`` to the PNG file ``out``."""
        return write_atomically(out, self.shot(iteration))

    # internals

    def _iteration(self, iteration: int | None) -> int:
        return check_iteration(self.info, iteration, self.recording)

    def _take(self, iteration: int) -> bytes:
        if self._settled:
            return self._screenshot(iteration)
        # The viewer reports the last iteration as soon as one entity has it, while it may still
        # be ingesting the other entities' last blocks: the first view is shot until two shots in
        # a row agree (about 0.1 s each; the same pixels give the same PNG bytes).
        deadline = time.monotonic() + self.timeout
        png = self._screenshot(iteration)
        while True:
            again = self._screenshot(iteration)
            if again == png or time.monotonic() > deadline:
                self._settled = True
                return again
            png = again

    def _screenshot(self, iteration: int) -> bytes:
        process = self._process
        if process is None or process.client is None:
            raise RenderError("the viewer is closed")
        try:
            process.client.set_time(schema.TIMELINE, sequence=iteration, play_state="paused")
            return bytes(process.client.take_screenshot(self._view_id))
        except Exception as exc:
            raise process.failure(f"{self.recording}: screenshot at iteration {iteration} failed: {exc}") from exc

    def _stop_process(self) -> None:
        process, self._process = self._process, None
        if process is not None:
            process.close()

    def _start(self, chrome: tuple[int, int]) -> None:
        if self._home is None:
            raise RenderError("the viewer is closed")
        self._starts += 1
        self._settled = False
        self._window = (self.size[0] + chrome[0], self.size[1] + chrome[1])
        self._process = HeadlessViewer(
            self._home / f"viewer{self._starts}", self._window, [self.recording, self._blueprint], self.timeout
        )
        self._view_id = self._wait_until_loaded(self._process)

    def _wait_until_loaded(self, process: HeadlessViewer) -> str:
        """Wait for the blueprint's view (it comes after the recording) and the last iteration."""
        name = view_name(self.view)
        deadline = time.monotonic() + self.timeout
        state = None
        while time.monotonic() < deadline:
            process.check_alive()
            try:
                state = process.client.get_state()
            except Exception as exc:
                raise process.failure(f"{self.recording}: the viewer stopped answering: {exc}") from exc
            views = [v for v in state.views if v.name == name]
            if views and _has_iteration(state, self.info.last_iteration):
                return str(views[0].view_id)
            time.sleep(0.05)
        raise RenderError(f"{self.recording}: not loaded by the headless viewer within {self.timeout:g} s")


def _has_iteration(state: Any, last: int) -> bool:
    for recording in state.recordings:
        if recording.store_id != state.active_recording:
            continue
        for timeline in recording.timelines:
            if timeline.name == schema.TIMELINE and timeline.end is not None and timeline.end >= last:
                return True
    return False


def check_size(size: Any) -> tuple[int, int]:
    try:
        w, h = size
    except (TypeError, ValueError):
        raise InputError(f"size: expected (width, height), got {size!r}") from None
    if any(isinstance(v, bool) or not isinstance(v, int) or not 16 <= v <= MAX_SIZE for v in (w, h)):
        raise InputError(f"size: expected two whole numbers of pixels in 16..{MAX_SIZE}, got {size!r}")
    return int(w), int(h)


def _fit(png: bytes, size: tuple[int, int]) -> bytes:
    """Crop (or pad) the screenshot around its centre to ``size``; scale only if far off."""
    Image = pillow("resizing a screenshot to the requested size")
    image = Image.open(io.BytesIO(png)).convert("RGB")
    w, h = image.size
    if abs(w - size[0]) > 32 or abs(h - size[1]) > 32:
        image = image.resize(size, Image.LANCZOS)
    else:
        canvas = Image.new("RGB", size, image.getpixel((0, 0)))
        canvas.paste(image, ((size[0] - w) // 2, (size[1] - h) // 2))
        image = canvas
    out = io.BytesIO()
    image.save(out, format="PNG")
    return out.getvalue()


def pillow(purpose: str) -> Any:
    try:
        from PIL import Image
    except ImportError:
        raise RenderError(f"{purpose} needs Pillow: pip install pillow") from None
    return Image
