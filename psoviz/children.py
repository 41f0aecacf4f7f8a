"""Child processes (the Rerun viewer) that die with psoviz, however psoviz ends.

A viewer is started in a session of its own, so that a Ctrl-C typed at psoviz reaches
psoviz alone and psoviz decides when the viewer stops (after its last screenshot).
Then nothing else stops it: if psoviz is killed (SIGKILL, an OOM kill, a crash) the
viewer would be left running with init as its parent, holding its ports. On Linux the
kernel's parent-death signal closes that hole; everywhere, :func:`stop_child` ends
the whole session when psoviz stops it on purpose.
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
from typing import Any, Callable, Sequence

__all__ = ["start_child", "stop_child"]

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def _die_with(parent: int) -> Callable[[], None] | None:
    """A ``preexec_fn`` that asks the kernel to SIGTERM the child when ``parent`` dies."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None

    def arm() -> None:
        prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        if os.getppid() != parent:  # the parent died before the signal was armed
            os._exit(1)

    return arm


def start_child(command: Sequence[str], **popen: Any) -> subprocess.Popen[bytes]:
    """``subprocess.Popen(command, **popen)`` in a new session, ended when psoviz ends.

    The parent-death signal fires when the *thread* that started the child exits: start
    children from the thread that outlives them (psoviz starts them from the main thread).
    """
    return subprocess.Popen(
        list(command), start_new_session=True, preexec_fn=_die_with(os.getpid()), **popen
    )


def stop_child(process: subprocess.Popen[bytes], grace: float = 3.0) -> None:
    """SIGTERM the child's session, then SIGKILL what is left of it; reap the child."""
    # SIGKILL second, always: what of the session is left (the child's own children, when the
    # command is a wrapper that starts the viewer).
    for signum in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(process.pid, signum)
        except (ProcessLookupError, PermissionError):
            pass
        try:
            process.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            pass
    if process.stdin is not None:
        try:
            process.stdin.close()
        except OSError:
            pass
