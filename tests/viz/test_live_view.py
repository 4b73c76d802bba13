"""The live view: a plain WebSocket client (the Foxglove app needs the internet, which these
machines lack) speaks the SDK's protocol to it, sees the channels advertised and gets messages."""

from __future__ import annotations

import asyncio
import json
import struct

import pytest

from m3lab.errors import ConfigError
from m3lab.viz.events import RobotState
from m3lab.viz.foxglove_sink import FoxgloveOutputs
from tests.viz.conftest import lab_events

websockets = pytest.importorskip("websockets")

SUBPROTOCOL = "foxglove.sdk.v1"  # what foxglove-sdk's server speaks (foxglove/tests/test_server.py)
WANT = {  # topic -> schema: the robots' poses, the tiles, the scans, the images, each robot's state
    "/robots/1/pose/true": "foxglove.PoseInFrame", "/robots/1/pose/estimated": "foxglove.PoseInFrame",
    "/tf": "foxglove.FrameTransform", "/tiles": "foxglove.SceneUpdate", "/robots/2/scan": "foxglove.LaserScan",
    "/cameras/overhead-1/image": "foxglove.RawImage", "/cameras/kinect/image": "foxglove.RawImage",
    "/robots/1/state": None,
}


async def _client(port: int, emit_more) -> tuple[dict, dict[str, int]]:
    """Connect, collect the advertised channels, subscribe to all, let `emit_more` log, and count
    the messages that arrive per topic (binary frames: opcode 1, subscription id, log time, data)."""
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL]) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        info = json.loads(await asyncio.wait_for(ws.recv(), 5))
        assert info["op"] == "serverInfo" and info["name"] == "m3lab"
        channels: dict[int, dict] = {}
        while set(WANT) - {c["topic"] for c in channels.values()}:
            msg = json.loads(await asyncio.wait_for(ws.recv(), 5))
            if msg["op"] == "advertise":
                channels.update({c["id"]: c for c in msg["channels"]})
        subs = {i: c["topic"] for i, c in enumerate(channels.values(), start=1)}
        ids = {c["topic"]: cid for cid, c in channels.items()}
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": i, "channelId": ids[t]}
                                                                       for i, t in subs.items()]}))
        await asyncio.sleep(0.3)  # the server applies the subscription
        await asyncio.get_running_loop().run_in_executor(None, emit_more)
        counts: dict[str, int] = {}
        try:
            while True:
                frame = await asyncio.wait_for(ws.recv(), 1.5)
                if isinstance(frame, bytes):
                    opcode, sub = struct.unpack_from("<BI", frame)
                    assert opcode == 1
                    counts[subs[sub]] = counts.get(subs[sub], 0) + 1
        except asyncio.TimeoutError:
            pass
        return {c["topic"]: c for c in channels.values()}, counts


def test_a_websocket_client_sees_the_channels_and_gets_messages(sim_events):
    structure, events, _ = sim_events
    lab = lab_events()
    with FoxgloveOutputs(structure, live_port=0) as live:
        assert live.live_port and live.live_port > 0
        for e in [*events.events[:40], *lab]:  # every channel advertised before the client comes
            live.emit(e)

        def emit_more() -> None:
            for e in [*events.events[40:], *lab]:
                live.emit(e)

        channels, counts = asyncio.run(_client(live.live_port, emit_more))
    for topic, schema in WANT.items():
        assert topic in channels, topic
        if schema is not None:
            assert channels[topic]["schemaName"] == schema and channels[topic]["encoding"] == "protobuf"
    assert channels["/robots/1/state"]["encoding"] == "json"
    for topic in WANT:
        assert counts.get(topic, 0) > 0, f"no message on {topic}: {counts}"
    assert counts["/robots/1/pose/true"] == 20 and counts["/robots/2/scan"] == 20


def test_a_port_in_use_is_one_line(sim_events):
    structure, _, _ = sim_events
    with FoxgloveOutputs(structure, live_port=0) as first:
        with pytest.raises(ConfigError, match=f"--live-view {first.live_port}: cannot listen"):
            FoxgloveOutputs(structure, live_port=first.live_port)
        first.emit(RobotState(0.0, "1", "idle"))
