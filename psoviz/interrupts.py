"""Holding Ctrl-C (SIGINT) and SIGTERM while an iteration is being written.

Python runs signal handlers in the main thread between bytecodes, so a
KeyboardInterrupt could land in the middle of a sink writing an iteration and
leave it half-written (or, in a sink that buffers, sent twice). The planner
holds both signals while it hands an iteration to its observers and delivers
them right after; a sink may hold them around its own critical sections too.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Any, Iterator

__all__ = ["EXIT_INTERRUPTED", "HeldInterrupts", "sigterm_as_interrupt", "signals_deferred"]

EXIT_INTERRUPTED = 130  # the exit code of an interrupted command: 128 + SIGINT, as shells report Ctrl-C

_HELD_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold Ctrl-C (SIGINT) and SIGTERM until the block ends, then deliver them.

    Python handlers run in the main thread between bytecodes, so a KeyboardInterrupt could
    otherwise land in the middle of the mcap writer appending a record and leave a corrupt
    file. Swapping the Python-level handler works whatever other threads exist (a signal
    mask would not: the kernel hands the signal to any thread that does not block it).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    previous: dict[int, Any] = {}
    for signum in _HELD_SIGNALS:
        handler = signal.getsignal(signum)
        if handler is not None:  # None: installed outside Python, leave it alone
            previous[signum] = signal.signal(signum, lambda number, frame: pending.append(number))
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        for signum in pending:
            signal.raise_signal(signum)


class HeldInterrupts:
    """:func:`signals_deferred` for every iteration of a run, at the cost of setting a flag.

    Swapping handlers costs ~15 us (each ``signal.signal`` is a system call), a few percent
    of a small run when paid per iteration. So the handler is installed once, while the
    recording is open: when ``holding``, a SIGINT or SIGTERM waits for :meth:`release`;
    otherwise it goes at once to the handler that was there before (Ctrl-C raises
    KeyboardInterrupt as usual; a default SIGTERM still ends the process).
    """

    def __init__(self) -> None:
        self.holding = False
        self._pending: list[int] = []
        self._previous: dict[int, Any] = {}

    def install(self) -> None:
        if self._previous or threading.current_thread() is not threading.main_thread():
            return
        for signum in _HELD_SIGNALS:
            handler = signal.getsignal(signum)
            if handler is not None:  # None: installed outside Python, leave it alone
                self._previous[signum] = signal.signal(signum, self._handle)

    def uninstall(self) -> None:
        """Put the previous handlers back (unless someone replaced ours meanwhile: then ours
        stays in their chain and keeps passing signals on)."""
        for signum, previous in self._previous.items():
            if signal.getsignal(signum) == self._handle:
                signal.signal(signum, previous)
        self.release()

    def release(self) -> None:
        self.holding = False
        if self._pending:
            pending, self._pending = self._pending, []
            for signum in pending:
                self._deliver(signum, None)

    def _handle(self, signum: int, frame: Any) -> None:
        if self.holding:
            self._pending.append(signum)
        else:
            self._deliver(signum, frame)

    def _deliver(self, signum: int, frame: Any) -> None:
        previous = self._previous.get(signum, signal.SIG_DFL)
        if callable(previous):
            previous(signum, frame)
        elif previous == signal.SIG_DFL:  # what the signal would have done without us
            signal.signal(signum, signal.SIG_DFL)
            signal.raise_signal(signum)


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM ends the block like Ctrl-C does (KeyboardInterrupt): recordings are closed and marked incomplete."""

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread (e.g. some test runners)
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
