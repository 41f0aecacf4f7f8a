"""A run served live over the Foxglove WebSocket protocol (``psoviz run --foxglove``).

Example::

    from psoviz.formats.live_foxglove import FoxgloveServer
    result = psoviz.plan(scenario, observers=[FoxgloveServer(port=8765, wait=None, linger=0)])

It uses the official ``foxglove-sdk`` (``pip install 'psoviz[foxglove]'``; ~54 MB, so it is an
optional extra) and serves on 127.0.0.1 only: the protocol has no authentication. The channels
are the MCAP recording's, with the same schemas and the same message bytes (the encoders of
:mod:`psoviz.formats.mcap.encode`; hand-encoded Protobuf, cheaper than building
``foxglove.messages`` objects point by point): a Foxglove layout made for a file works live
too. Message log times are the iteration in seconds, as in the file. Messages sent while no
client subscribes are dropped by the SDK, so the server waits for a first subscriber before
the first iteration (``wait``), re-sends the run and the world to every later subscriber,
paces the iterations (``rate``) and keeps serving after the run (``linger``).
"""

from __future__ import annotations

import threading
import time
from typing import TYPE_CHECKING, Any

from ..errors import InputError, RecordingError
from .mcap import schema as S
from .mcap.encode import Encoders
from .mcap.recorder import McapRecorder, closing_event

if TYPE_CHECKING:  # pragma: no cover
    from ..planner import Result, RunInfo

__all__ = ["DEFAULT_PORT", "FoxgloveServer", "HOST"]

HOST = "127.0.0.1"  # loopback only, never configurable: anyone who reaches the port reads the run
DEFAULT_PORT = 8765  # Foxglove's own default
GRACE = 0.5  # seconds after the first subscription: a client subscribes to its panels' topics one by one
# Waits are cut into ticks: the SDK's threads can take a SIGINT, and then only a main thread that
# wakes up runs Python's handler (a wait without a timeout would never see the Ctrl-C).
TICK = 0.1
STATIC_TOPICS = (S.TOPIC_RUN, S.TOPIC_SCENE_WORLD, S.TOPIC_SCENE_WORLD_POINTS)


def _sdk() -> Any:
    try:
        import foxglove
    except ImportError:
        raise RecordingError("--foxglove needs the Foxglove SDK: pip install 'psoviz[foxglove]'") from None
    return foxglove


class FoxgloveServer(McapRecorder):
    """Serves a run's MCAP channels live; an observer for :func:`psoviz.plan`.

    ``port``: 0 picks a free one (:attr:`port` tells which, after open). ``wait``: seconds to
    wait for a first subscriber before the run starts (None: until one comes). ``rate``:
    iterations a second at most (0: as fast as the run). ``linger``: seconds to keep serving
    after the run (None: until Ctrl-C). ``on_ready`` is called with the server's URL once it listens.
    """

    serves_until_interrupted = True  # closed after the files, and a Ctrl-C then ends the serving

    def __init__(self, port: int = DEFAULT_PORT, *, record_every: int = 1, wait: float | None = None,
                 rate: float = 0.0, linger: float | None = 0.0, on_ready: Any = None):
        if not 0 <= port <= 65535:
            raise InputError(f"foxglove port: expected 0..65535, got {port}")
        if rate < 0:
            raise InputError(f"foxglove rate: expected iterations a second >= 0, got {rate}")
        super().__init__("foxglove-live", record_every=record_every)
        self.path = None  # nothing on disk: run_scenario lists no file for this sink
        self.requested_port, self.wait, self.rate, self.linger, self.on_ready = port, wait, rate, linger, on_ready
        self.port: int | None = None
        self._server: Any = None
        self._live: dict[str, Any] = {}
        self._context: Any = None
        self._static: list[tuple[str, int, bytes]] = []
        self._subscribed = threading.Event()
        self._static_sent = False  # later subscribers to the static topics get them again
        self._last_sent = 0.0

    @property
    def url(self) -> str:
        return f"ws://{HOST}:{self.port}"

    def open(self, run: RunInfo) -> None:
        foxglove = _sdk()
        enc = Encoders.load()
        self._enc, self._cost = enc, run.cost
        self._generator_state = getattr(run, "generator_state", None)  # /psoviz/state as the file has it
        self._extent = max(run.scenario.width, run.scenario.height)
        self._thickness = self._extent * 0.006
        # psoviz's own context: nothing reaches other sinks of the process. Held: when it is
        # garbage-collected the SDK closes its channels.
        self._context = context = foxglove.Context()
        schemas = {name: foxglove.Schema(name=name, encoding="protobuf", data=enc.schema_data(name))
                   for name in set(S.MCAP_TOPICS.values())}
        self._live = {topic: foxglove.Channel(topic, schema=schemas[name], message_encoding="protobuf", context=context)
                      for topic, name in S.MCAP_TOPICS.items()}
        try:
            self._server = foxglove.start_server(name=f"psoviz {run.scenario.name}", host=HOST, port=self.requested_port,
                                                 server_listener=_make_listener(self), context=context,
                                                 capabilities=[foxglove.Capability.Time])
        except Exception as exc:  # noqa: BLE001 - the SDK raises its own RuntimeError kinds, e.g. port in use
            raise RecordingError(f"cannot serve Foxglove on {HOST}:{self.requested_port}: {exc}") from None
        self.port = self._server.port
        if self.on_ready is not None:
            self.on_ready(self.url)
        self._writer = self._live  # open: McapRecorder._write checks it
        self._static = [(S.TOPIC_RUN, 0, enc.run(run, self.record_every)), (S.TOPIC_SCENE_WORLD, 0, enc.world(run)),
                        (S.TOPIC_SCENE_WORLD_POINTS, 0, enc.world_points(run))]
        self._await_subscriber()
        self._send_static()
        self._static_sent = True

    def _await_subscriber(self) -> None:
        """Block until a client subscribes (then a short grace), or ``wait`` seconds pass."""
        deadline = None if self.wait is None else time.monotonic() + self.wait
        while not self._subscribed.is_set():
            left = TICK if deadline is None else min(TICK, deadline - time.monotonic())
            if left <= 0:
                return
            self._subscribed.wait(left)
        time.sleep(GRACE)

    def _send_static(self) -> None:
        for topic, iteration, data in self._static:
            self._add(topic, iteration, data)

    def _add(self, topic: str, iteration: int, data: Any) -> None:
        payload = data if isinstance(data, bytes) else b"".join(data)
        self._live[topic].log(payload, log_time=iteration * S.MCAP_NS_PER_ITERATION)

    def _commit(self, iteration: int, messages: list[tuple[str, Any]]) -> None:
        if self.rate:  # paced, so a person sees the swarm move (a run is often faster than a frame)
            delay = self._last_sent + 1.0 / self.rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            self._last_sent = time.monotonic()
        for topic, data in messages:
            self._add(topic, iteration, data)
        if self._server is not None:
            self._server.broadcast_time(iteration * S.MCAP_NS_PER_ITERATION)

    def close(self, result: Result | None) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            if result is not None and self._server is not None:
                self._finish_live(result)
                if not result.interrupted:  # a Ctrl-C that ended the run ends the serving too
                    self._linger()
        finally:
            self._stop()

    def _finish_live(self, result: Result) -> None:
        """What the file gets at close: the last state (if owed), the summary, the closing event."""
        final = result.final_state
        self._write_owed(final)
        enc, i = self._enc, final.iteration
        self._add(S.TOPIC_EVENTS, i, enc.log(i, closing_event(result)))
        self._add(S.TOPIC_SUMMARY, i, enc.summary(result, self._iterations.whole))  # last: a client's cue

    def _linger(self) -> None:
        """Keep serving after the run (a late client still gets the run and the world)."""
        deadline = None if self.linger is None else time.monotonic() + self.linger
        try:
            while deadline is None or time.monotonic() < deadline:
                time.sleep(TICK)
        except KeyboardInterrupt:  # Ctrl-C ends the serving, not the finished run
            pass

    def _stop(self) -> None:
        self._writer = None
        server, self._server = self._server, None
        if server is not None:
            server.stop()
        for channel in self._live.values():
            channel.close()

    def _abort(self) -> None:
        self._stop()


def _make_listener(server: FoxgloveServer) -> Any:
    """A ``foxglove.ServerListener`` that starts the run and re-sends the static messages."""
    foxglove = _sdk()

    class Listener(foxglove.ServerListener):
        def on_subscribe(self, client: Any, channel: Any) -> None:
            if channel.topic in STATIC_TOPICS and server._static_sent:
                # A later subscriber: the run and the world were sent before it came.
                for topic, iteration, data in server._static:
                    if topic == channel.topic:
                        server._add(topic, iteration, data)
            server._subscribed.set()

    return Listener()
