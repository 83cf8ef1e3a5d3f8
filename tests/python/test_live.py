"""The live view (issue 24, item 2): `hd2 servo --live` serves its /tf, /scene and /joints over
the Foxglove WebSocket protocol while it runs. A real WebSocket client connects, subscribes and
decodes the messages with Foxglove's official schemas; the frames are the log's. No timing is
asserted (deadline misses with and without a client are measured in BENCHMARKS.md)."""

import asyncio
import json
import os
import re
import struct
import subprocess

import pytest

from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap_check import read_all
from websockets.asyncio.client import connect

HD2 = os.environ.get("HD2_BIN") or os.path.join(
    os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "target", "release", "hd2"
)


async def watch(port, topics, want):
    """Subscribes to `topics` and returns the first `want[topic]` decoded messages of each."""
    got = {t: [] for t in topics}
    async with connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], max_size=None) as ws:
        channels = {}
        while not set(topics) <= set(channels):
            m = json.loads(await asyncio.wait_for(ws.recv(), 10))
            if m["op"] == "advertise":
                channels.update({c["topic"]: c for c in m["channels"]})
        ids = {i + 1: t for i, t in enumerate(topics)}
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": i, "channelId": channels[t]["id"]} for i, t in ids.items()]}))
        types = {"/tf": FrameTransforms, "/scene": SceneUpdate}
        while any(len(got[t]) < want[t] for t in topics):
            m = await asyncio.wait_for(ws.recv(), 10)
            if isinstance(m, bytes) and m[0] == 0x01:
                sub, _ = struct.unpack_from("<IQ", m, 1)
                msg = types[ids[sub]]()
                msg.ParseFromString(m[13:])
                got[ids[sub]].append(msg)
    return channels, got


@pytest.mark.parametrize("command, log", [("servo", "servo.mcap"), ("track", "track.mcap")])
def test_a_websocket_client_receives_tf_and_scene(tmp_path, command, log):
    # `track --live` is paced to real time: 3 s of trajectory take 3 s.
    p = subprocess.Popen([HD2, command, "--duration", "3", "--live", "127.0.0.1:0", "--quiet",
                          "--out", str(tmp_path)], stderr=subprocess.PIPE, text=True)
    try:
        line = ""
        while "ws://" not in line:
            line = p.stderr.readline()
            assert line, "the server never said where it listens"
        port = int(re.search(r"ws://[^:]+:(\d+)", line).group(1))
        channels, got = asyncio.run(watch(port, ["/tf", "/scene"], {"/tf": 5, "/scene": 1}))
    finally:
        rest = p.communicate(timeout=120)[1]
    assert p.returncode == 0, rest
    assert channels["/tf"]["schemaName"] == "foxglove.FrameTransforms"
    assert channels["/scene"]["schemaName"] == "foxglove.SceneUpdate"
    assert all(c["encoding"] == "protobuf" for c in channels.values())
    # The live frames are the log's: the same parent → child tree.
    logged = next(d for topic, _, d, _ in read_all(tmp_path / log) if topic == "/tf")
    tree = {(f.parent_frame_id, f.child_frame_id) for f in logged.transforms}
    for tf in got["/tf"]:
        assert {(f.parent_frame_id, f.child_frame_id) for f in tf.transforms} == tree
        assert all(abs(f.rotation.w) <= 1.0 for f in tf.transforms)
    ids = {e.id for e in got["/scene"][0].entities}
    assert "handle" in ids and "A/q1_link" in ids and "B/q1_link" in ids
    if command == "servo":
        assert "live view closed" in rest


def test_a_bad_live_address_is_a_usage_error(tmp_path):
    r = subprocess.run([HD2, "servo", "--duration", "0.01", "--live", "nowhere", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--live nowhere: expected HOST:PORT" in r.stderr, r.stderr
