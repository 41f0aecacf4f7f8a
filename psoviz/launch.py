"""The ``psoviz`` program's entry point: signals are handled before anything heavy loads.

Importing the command line pulls in click, numpy and, per command, rerun or scipy: a
second or so in which a Ctrl-C would otherwise print a KeyboardInterrupt traceback and
a SIGTERM would end the process with no word. So the handlers go in first, and only
then is the command line imported. SIGTERM is turned into the same interrupt as
Ctrl-C, so that every command closes its files and stops its child processes on the
way out (a run's recordings are then marked interrupted).
"""

from __future__ import annotations

import os
import signal
import sys
from typing import Any, NoReturn

from .interrupts import EXIT_INTERRUPTED  # light: signal, threading


def _terminate_as_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def _interrupted() -> NoReturn:
    sys.stderr.write("psoviz: interrupted\n")
    sys.stdout.flush()
    sys.stderr.flush()
    # Everything was closed on the way here; skip interpreter teardown, which a second signal could
    # interrupt (and end with another exit code).
    os._exit(EXIT_INTERRUPTED)


def deliver_lost_interrupts() -> None:
    """Make an interrupt that Python cannot raise where it lands raise a moment later instead.

    A Ctrl-C or SIGTERM that arrives while a weakref callback runs (importlib's module locks
    use them, so any import) raises KeyboardInterrupt inside the callback, where Python prints
    "Exception ignored in ..." with a traceback and drops it: the run would go on. The hook
    raises it again a millisecond later (a SIGALRM), where the program is by then; raised in
    the hook itself, it would be dropped the same way.
    """
    original = sys.unraisablehook

    def again(signum: int, frame: Any) -> None:
        signal.signal(signal.SIGALRM, signal.SIG_DFL)
        raise KeyboardInterrupt

    def hook(unraisable: Any) -> None:
        if unraisable.exc_type is not None and issubclass(unraisable.exc_type, KeyboardInterrupt):
            signal.signal(signal.SIGALRM, again)
            signal.setitimer(signal.ITIMER_REAL, 0.001)
        else:
            original(unraisable)

    sys.unraisablehook = hook


def main() -> None:
    """Run the ``psoviz`` command line with ``sys.argv``."""
    deliver_lost_interrupts()
    signal.signal(signal.SIGTERM, _terminate_as_interrupt)
    try:
        from .cli import main as command_line

        command_line(prog_name="psoviz")
    except KeyboardInterrupt:
        _interrupted()
