"""Where the Rerun viewer binary is: the one rerun-sdk installed, whatever PATH says.

``pip install rerun-sdk`` puts the viewer inside the ``rerun_cli`` package and a Python
wrapper named ``rerun`` in the environment's ``bin``; a venv that is not activated has
neither on PATH. Rendering, ``psoviz view`` and ``psoviz run --spawn`` all start the
viewer through :func:`rerun_command`.
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

from .errors import RenderError

__all__ = ["ViewerNotInstalled", "has_display", "rerun_command"]


class ViewerNotInstalled(RenderError):
    """Neither the rerun_cli package nor a ``rerun`` on PATH."""


def rerun_command() -> list[str]:
    """The viewer binary itself (not the Python wrapper on PATH), or the wrapper as a fallback."""
    try:
        import rerun_cli

        binary = Path(rerun_cli.__file__).with_name("rerun.exe" if sys.platform.startswith("win") else "rerun")
        if binary.is_file() and os.access(binary, os.X_OK):
            return [str(binary)]
    except ImportError:
        pass
    found = shutil.which("rerun")
    if found is None:
        raise ViewerNotInstalled("the Rerun viewer is not installed: pip install rerun-sdk")
    return [found]


def has_display() -> bool:
    """Whether a native viewer window can open here (on Linux: an X11 or Wayland display).

    Without one the viewer exits with a winit error, after a spawning SDK has waited ~15 s
    for it: callers check first and point to the web viewer instead.
    """
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
