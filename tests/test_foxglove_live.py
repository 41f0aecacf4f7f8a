"""psoviz run --foxglove: a real WebSocket client subscribes to the live run and decodes the swarm."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import socket
import struct
import subprocess
import sys

import numpy as np
import pytest

from psoviz.formats.mcap import schema as S
from psoviz.formats.mcap.encode import Encoders

from helpers import SCENARIOS

pytestmark = pytest.mark.slow
# foxglove-sdk 0.30 negotiates "foxglove.sdk.v1"; earlier servers spoke "foxglove.websocket.v1".
SUBPROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]
MESSAGE_DATA = 1  # the protocol's binary opcode: u32 subscription id, u64 log time, payload


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def _watch(port: int, seconds: float = 60.0) -> tuple[str, dict[str, list[tuple[int, bytes]]]]:
    """Connect, subscribe to every advertised channel, collect messages until the run's summary."""
    import websockets

    for _ in range(200):  # the server starts once the process has imported and planned the optimum
        try:
            ws = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=SUBPROTOCOLS, max_size=None)
            break
        except (OSError, websockets.exceptions.InvalidHandshake):
            await asyncio.sleep(0.1)
    else:
        raise AssertionError("the Foxglove server never listened")
    async with ws:
        topics: dict[int, str] = {}
        while not topics:
            message = json.loads(await asyncio.wait_for(ws.recv(), seconds))
            if message["op"] == "advertise":
                topics = {c["id"]: c["topic"] for c in message["channels"]}
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": i, "channelId": c} for i, c in enumerate(topics)]}))
        by_subscription = dict(enumerate(topics.values()))
        received: dict[str, list[tuple[int, bytes]]] = {}
        while S.TOPIC_SUMMARY not in received:
            frame = await asyncio.wait_for(ws.recv(), seconds)
            if isinstance(frame, bytes) and frame[0] == MESSAGE_DATA:
                subscription, log_time = struct.unpack_from("<IQ", frame, 1)
                received.setdefault(by_subscription[subscription], []).append((log_time, frame[13:]))
        return ws.subprotocol, received


def test_a_websocket_client_subscribes_and_decodes_the_live_swarm(tmp_path) -> None:
    port = _free_port()
    process = subprocess.Popen(
        [sys.executable, "-m", "psoviz", "run", str(SCENARIOS / "no_obstacle.yaml"), "--particles", "12",
         "--iterations", "15", "--no-rrd", "--no-mcap", "--quiet", "--foxglove", "--foxglove-port", str(port),
         "--foxglove-rate", "50"],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        subprotocol, received = asyncio.run(_watch(port))
    except BaseException:
        process.kill()
        print(process.communicate(timeout=30)[1])
        raise
    os.killpg(process.pid, signal.SIGINT)  # it serves until Ctrl-C after the run
    out, err = process.communicate(timeout=30)
    assert subprotocol in SUBPROTOCOLS
    assert process.returncode == 0, err
    assert f"ws://127.0.0.1:{port}" in err
    Swarm = Encoders.load().ps["Swarm"]
    swarms = []
    for log_time, payload in received[S.TOPIC_SWARM]:
        message = Swarm()
        message.ParseFromString(payload)
        assert log_time == message.iteration * S.MCAP_NS_PER_ITERATION
        swarms.append(message)
    assert [m.iteration for m in swarms] == list(range(16))  # waited for the client: every iteration
    last = swarms[-1]
    assert (last.particles, len(last.positions)) == (12, 12 * last.waypoints * 2)
    assert np.isfinite(np.array(last.costs)).all()
    from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

    cloud = PointCloud()
    cloud.ParseFromString(received[S.TOPIC_POINTS][-1][1])
    assert len(cloud.data) == cloud.point_stride * 12 * last.waypoints
    paths = SceneUpdate()
    paths.ParseFromString(received[S.TOPIC_SCENE_PATHS][-1][1])
    assert paths.entities[0].id == "swarm/paths"
    assert S.TOPIC_RUN in received and S.TOPIC_SCENE_WORLD in received  # sent once the client subscribed


def test_a_port_in_use_is_one_line_exit_2(tmp_path) -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        done = subprocess.run(
            [sys.executable, "-m", "psoviz", "run", str(SCENARIOS / "no_obstacle.yaml"), "--iterations", "3",
             "--no-rrd", "--no-mcap", "--quiet", "--foxglove", "--foxglove-port", str(port)],
            cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith("psoviz: error: cannot serve Foxglove on 127.0.0.1:") and done.stderr.count("\n") == 1
