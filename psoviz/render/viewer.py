"""The headless Rerun viewer process: start it, feed it a recording, take screenshots.

The one module that drives the viewer (STYLE.md, point 12). Each view is shot by its own
headless viewer process::

    rerun --headless --window-size WxH --port N -      # the .rrd, then a blueprint, on stdin

The recording goes in on stdin (a path is loaded lazily and shows only the static data),
followed by a one-view blueprint with every panel hidden, saved under the recording's
application id. Since the viewer ingests its stdin in order, the blueprint's view showing
up also means the whole recording is in. Then the experimental ``ViewerClient`` moves the
time cursor (``set_time(..., play_state="paused")``) and takes a screenshot of the view
alone (``take_screenshot(view_id)``). Measured on 2 cores with llvmpipe: a viewer starts
and loads in 0.2-0.6 s; a shot takes 0.2-0.7 s at 1600x900 and 0.04-0.3 s at 800x450
(more particles, more lines). One view at many iterations (an animation) costs one start.

Screenshots through the client come at one pixel per point; the view is smaller than the
window by the viewer's own chrome, so the window is grown by that margin and a picture
comes out at exactly the requested size.

Why not ``rerun --headless --screenshot-to out.png - < run.rrd``: it works (about 0.9 s,
at twice the window size, without the top band), but it shows the last iteration only
and needs one process per view; the client gives any iteration and many frames per process,
and one code path keeps every picture alike.

Without a GPU, Mesa's software Vulkan driver (Debian: ``mesa-vulkan-drivers``) provides
the "llvmpipe" adapter. Without any Vulkan adapter the viewer panics on its first frame
("Failed to get render context", exit code 102); that becomes :class:`NoAdapterError`,
a :class:`RenderError` whose message says what to install.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, Sequence

from ..errors import InputError, NoAdapterError, RenderError
from ..rerun_binary import rerun_command
from ..record import schema
from .blueprints import VIEWS, blueprint, view_name
from .info import RecordingInfo, _check_iteration, read_recording_info

__all__ = ["DEFAULT_SIZE", "INSTALL_HINT", "MAX_SIZE", "Viewer", "check_renderer", "rerun_command"]

DEFAULT_SIZE = (1600, 900)
MAX_SIZE = 8192
INSTALL_HINT = "apt-get install mesa-vulkan-drivers"

# Window size minus view size, in points, with every panel hidden and no view title bar
# (measured with rerun 0.41: a 37-point band at the top, a 3.5-point margin around the view).
# Corrected from the first screenshot if another version lays the window out differently.
_CHROME_GUESS = (7, 43)
_chrome: tuple[int, int] | None = None

# What the viewer prints when it cannot render (no Vulkan adapter; the GL fallback fails too).
_NO_ADAPTER_SIGNS = ("failed to get render context", "no graphics adapter", "no suitable adapter")


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _viewer_env(home: Path) -> dict[str, str]:
    """RUST_LOG=error (no toasts), a private runtime dir, analytics off in a private config."""
    runtime, config, data = home / "runtime", home / "config", home / "data"
    runtime.mkdir(mode=0o700)
    (config / "rerun").mkdir(parents=True)
    analytics = config / "rerun" / "analytics.json"
    analytics.write_text(
        json.dumps(
            {
                "analytics_enabled": False,
                "analytics_id": "0" * 32,
                "metadata": {},
                "config_file_path": str(analytics),
                "data_dir_path": str(data / "rerun" / "analytics"),
            }
        )
    )
    env = dict(os.environ)
    env.update(RUST_LOG="error", XDG_RUNTIME_DIR=str(runtime), XDG_CONFIG_HOME=str(config))
    env.pop("RERUN_PANIC_ON_WARN", None)
    return env


def _explain_failure(returncode: int | None, stderr: str) -> RenderError:
    """Turn a dead viewer's exit code and stderr into one line saying what to do."""
    text = stderr.lower()
    no_adapter = any(sign in text for sign in _NO_ADAPTER_SIGNS) or (
        "panicked" in text and any(word in text for word in ("adapter", "vulkan", "wgpu", "surface"))
    )
    if no_adapter:
        return NoAdapterError(
            "no Vulkan adapter for the headless Rerun viewer; without a GPU install Mesa's "
            f"software driver ({INSTALL_HINT})"
        )
    lines = [line.strip() for line in stderr.splitlines() if line.strip() and not line[:1].isspace()]
    detail = next((line for line in lines if "panicked" in line), lines[-1] if lines else "no output")
    return RenderError(f"the headless Rerun viewer stopped (exit code {returncode}): {detail}")


class _Process:
    """One headless viewer: its own process group, private home, and a connected client.

    ``files`` are written one after another to its stdin (the recording, then a blueprint).
    """

    def __init__(self, home: Path, window: tuple[int, int], files: Sequence[Path], timeout: float):
        import rerun.experimental as rrx

        home.mkdir(parents=True)
        self.home = home
        self.stderr_path = home / "stderr.txt"
        port = _free_port()
        command = rerun_command() + [
            "--headless",
            "--hide-welcome-screen",
            "--window-size",
            f"{window[0]}x{window[1]}",
            "--port",
            str(port),
        ] + (["-"] if files else [])
        with open(self.stderr_path, "wb") as stderr:
            try:
                self.process: subprocess.Popen[bytes] | None = subprocess.Popen(
                    command,
                    stdin=subprocess.PIPE if files else subprocess.DEVNULL,
                    stdout=subprocess.DEVNULL,
                    stderr=stderr,
                    env=_viewer_env(home),
                    start_new_session=True,
                )
            except OSError as exc:
                raise RenderError(f"cannot start the Rerun viewer ({command[0]}): {exc}") from exc
        if files:
            threading.Thread(target=_feed, args=(self.process, list(files)), daemon=True).start()
        try:
            self.client = self._connect(rrx, f"rerun+http://127.0.0.1:{port}/proxy", timeout)
        except BaseException:
            self.close()
            raise

    def _connect(self, rrx: Any, url: str, timeout: float) -> Any:
        deadline = time.monotonic() + timeout
        last: Exception | None = None
        while time.monotonic() < deadline:
            self.check_alive()
            try:
                client = rrx.ViewerClient.connect(url)
                client.get_state()
                return client
            except Exception as exc:  # noqa: BLE001 - not listening yet
                last = exc
                time.sleep(0.05)
        raise RenderError(f"the headless Rerun viewer did not answer within {timeout:g} s ({last})")

    def check_alive(self) -> None:
        process = self.process
        if process is None:
            raise RenderError("the viewer is closed")
        if process.poll() is not None:
            raise _explain_failure(process.returncode, self.stderr())

    def failure(self, what: str) -> RenderError:
        """The error to raise after a client call failed: the viewer's death if it died."""
        process = self.process
        if process is not None:
            try:
                process.wait(timeout=2.0)  # a panicking viewer takes a moment to exit
            except subprocess.TimeoutExpired:
                return RenderError(what)
            return _explain_failure(process.returncode, self.stderr())
        return RenderError(what)

    def stderr(self) -> str:
        try:
            return self.stderr_path.read_text(errors="replace")
        except OSError:
            return ""

    def close(self) -> None:
        process, self.process = self.process, None
        self.client = None
        if process is not None:
            _kill_group(process)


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
        if view not in VIEWS:
            raise InputError(f"unknown view {view!r}: expected one of {', '.join(VIEWS)}")
        self.recording = Path(recording)
        self.view = view
        self.size = _check_size(size)
        self.info = info if info is not None else read_recording_info(self.recording)
        self.timeout = float(timeout)
        self._process: _Process | None = None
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
        process, self._process = self._process, None
        if process is not None:
            process.close()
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
        got = _png_size(png)
        if got != self.size:
            # Another viewer version, another layout: learn its chrome, restart once.
            chrome = (self._window[0] - got[0], self._window[1] - got[1])
            if chrome != (_chrome or _CHROME_GUESS) and all(0 <= c < 400 for c in chrome):
                _chrome = chrome
                self._stop_process()
                self._start(chrome)
                png = self._take(target)
                got = _png_size(png)
            if got != self.size:
                png = _fit(png, self.size)
        return png

    def save(self, out: str | Path, iteration: int | None = None) -> Path:
        """Write the view at ``iteration`` to the PNG file ``out``."""
        out = Path(out)
        out.write_bytes(self.shot(iteration))
        return out

    # internals

    def _iteration(self, iteration: int | None) -> int:
        return _check_iteration(self.info, iteration, self.recording)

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
        except Exception as exc:  # noqa: BLE001 - the client raises ConnectionError, RuntimeError...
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
        self._process = _Process(
            self._home / f"viewer{self._starts}", self._window, [self.recording, self._blueprint], self.timeout
        )
        self._view_id = self._wait_until_loaded(self._process)

    def _wait_until_loaded(self, process: _Process) -> str:
        """Wait for the blueprint's view (it comes after the recording) and the last iteration."""
        name = view_name(self.view)
        deadline = time.monotonic() + self.timeout
        state = None
        while time.monotonic() < deadline:
            process.check_alive()
            try:
                state = process.client.get_state()
            except Exception as exc:  # noqa: BLE001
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


def _feed(process: subprocess.Popen[bytes], files: Sequence[Path]) -> None:
    """Write the files, one after another, to the viewer's stdin, then close it."""
    pipe = process.stdin
    if pipe is None:
        return
    try:
        for path in files:
            with open(path, "rb") as source:
                shutil.copyfileobj(source, pipe, 1 << 20)
    except (OSError, ValueError):
        pass  # the viewer died (BrokenPipeError) or was closed: whoever waits for it reports it
    finally:
        try:
            pipe.close()
        except OSError:
            pass


def _kill_group(process: subprocess.Popen[bytes]) -> None:
    """SIGTERM the viewer's process group, SIGKILL what is left; reap the launcher."""
    # SIGKILL second: whatever of the group is left (the wrapper's child, if a wrapper ran).
    for signum in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(process.pid, signum)
        except (ProcessLookupError, PermissionError):
            pass
        try:
            process.wait(timeout=3.0)
        except subprocess.TimeoutExpired:
            pass
    if process.stdin is not None:
        try:
            process.stdin.close()
        except OSError:
            pass


def _check_size(size: Any) -> tuple[int, int]:
    try:
        w, h = size
    except (TypeError, ValueError):
        raise InputError(f"size: expected (width, height), got {size!r}") from None
    if any(isinstance(v, bool) or not isinstance(v, int) or not 16 <= v <= MAX_SIZE for v in (w, h)):
        raise InputError(f"size: expected two whole numbers of pixels in 16..{MAX_SIZE}, got {size!r}")
    return int(w), int(h)


def _png_size(png: bytes) -> tuple[int, int]:
    if png[:8] != b"\x89PNG\r\n\x1a\n" or png[12:16] != b"IHDR":
        raise RenderError("the viewer's screenshot is not a PNG")
    return int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")


def _fit(png: bytes, size: tuple[int, int]) -> bytes:
    """Crop (or pad) the screenshot around its centre to ``size``; scale only if far off."""
    Image = _pillow("resizing a screenshot to the requested size")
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


def _pillow(purpose: str) -> Any:
    try:
        from PIL import Image
    except ImportError:
        raise RenderError(f"{purpose} needs Pillow: pip install pillow") from None
    return Image


def check_renderer(timeout: float = 30.0) -> None:
    """Raise :class:`RenderError` unless the headless viewer can render here (e.g. no Vulkan).

    Starts a viewer with nothing loaded and takes one screenshot (about 0.5 s).
    """
    with tempfile.TemporaryDirectory(prefix="psoviz-render-") as home:
        process = _Process(Path(home) / "viewer", (64, 64), [], timeout)
        try:
            try:
                _png_size(bytes(process.client.take_screenshot()))
            except RenderError:
                raise
            except Exception as exc:  # noqa: BLE001
                raise process.failure(f"the headless Rerun viewer cannot take a screenshot: {exc}") from exc
        finally:
            process.close()
