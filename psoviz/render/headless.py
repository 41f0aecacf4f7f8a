"""The headless Rerun viewer as a process: started, fed on stdin, reached with a client.

Each :class:`HeadlessViewer` is one process in its own process group, with a private home
(runtime, config with analytics off, data) and the experimental ``ViewerClient`` connected::

    rerun --headless --hide-welcome-screen --window-size WxH --port N -   # files on stdin

The files (a recording, then a blueprint) are written to its stdin by a thread. Without a
GPU, Mesa's software Vulkan driver (Debian: ``mesa-vulkan-drivers``) provides the "llvmpipe"
adapter; without any Vulkan adapter the viewer panics on its first frame ("Failed to get
render context", exit code 102), which becomes :class:`NoAdapterError`, a
:class:`RenderError` whose message says what to install. :func:`check_renderer` tries that
once. What is shown and shot is :mod:`psoviz.render.viewer`'s business.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, Sequence

from ..children import start_child, stop_child
from ..errors import NoAdapterError, RenderError
from ..rerun_binary import rerun_command

__all__ = ["HeadlessViewer", "INSTALL_HINT", "check_renderer", "png_size"]

INSTALL_HINT = "apt-get install mesa-vulkan-drivers"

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


class HeadlessViewer:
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
                self.process: subprocess.Popen[bytes] | None = start_child(
                    command,
                    stdin=subprocess.PIPE if files else subprocess.DEVNULL,
                    stdout=subprocess.DEVNULL,
                    stderr=stderr,
                    env=_viewer_env(home),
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
            stop_child(process)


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


def png_size(png: bytes) -> tuple[int, int]:
    if png[:8] != b"\x89PNG\r\n\x1a\n" or png[12:16] != b"IHDR":
        raise RenderError("the viewer's screenshot is not a PNG")
    return int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")



def check_renderer(timeout: float = 30.0) -> None:
    """Raise :class:`RenderError` unless the headless viewer can render here (e.g. no Vulkan).

    Starts a viewer with nothing loaded and takes one screenshot (about 0.5 s).
    """
    with tempfile.TemporaryDirectory(prefix="psoviz-render-") as home:
        process = HeadlessViewer(Path(home) / "viewer", (64, 64), [], timeout)
        try:
            try:
                png_size(bytes(process.client.take_screenshot()))
            except RenderError:
                raise
            except Exception as exc:
                raise process.failure(f"the headless Rerun viewer cannot take a screenshot: {exc}") from exc
        finally:
            process.close()
