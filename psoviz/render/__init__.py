"""Pictures of a recording from the real Rerun viewer, headless, on any machine with Vulkan.

One concept a module:

- :mod:`psoviz.formats.rrd`: what a picture needs to know about a recording
  (:class:`RecordingInfo`), one blueprint per view and the 3D camera;
- :mod:`.headless`: the headless viewer process, started, fed and reached with a client
  (:func:`check_renderer`);
- :mod:`.viewer`: one view of one recording shot at any iteration (:class:`Viewer`), the
  one module that decides what the viewer shows;
- :mod:`.figures`: the entry points, :func:`render` (PNGs) and :func:`animate` (GIFs).

Without any Vulkan adapter the viewer cannot render; that becomes :class:`NoAdapterError`,
a :class:`RenderError` whose message says what to install.

Example::

    from psoviz.render import render, animate
    render("run.rrd", "figures/")                     # figures/run-2d.png, run-3d.png, run-metrics.png
    render("run.rrd", "figures/", views=["2d"], iteration=10, size=(800, 800))
    animate("run.rrd", "figures/run.gif", frames=30)  # needs Pillow
"""

from __future__ import annotations

from ..errors import NoAdapterError, RenderError
from ..formats.rrd.blueprint import VIEWS, blueprint, camera_3d, view_name
from .figures import animate, frame_iterations, make_gif, render
from ..formats.rrd.recording_info import RecordingInfo, read_recording_info
from ..rerun_binary import rerun_command
from .headless import INSTALL_HINT, check_renderer
from .viewer import DEFAULT_SIZE, MAX_SIZE, Viewer

__all__ = [
    "VIEWS",
    "NoAdapterError",
    "RenderError",
    "RecordingInfo",
    "Viewer",
    "animate",
    "camera_3d",
    "check_renderer",
    "frame_iterations",
    "make_gif",
    "read_recording_info",
    "render",
    "DEFAULT_SIZE",
    "INSTALL_HINT",
    "MAX_SIZE",
    "blueprint",
    "rerun_command",
    "view_name",
]
