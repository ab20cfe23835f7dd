"""The live view's server over a real socket: the page is self-contained, pictures and status
arrive on the WebSocket, one picture in flight per stream (newest wins for a slow browser), camera
pictures wait while a room picture is in flight, and the latencies a browser reports come back as
figures."""
from __future__ import annotations

import asyncio
import json
import re
import time
import urllib.request

import aiohttp
import pytest

from kagami.renderer.hub import LiveHub
from kagami.renderer.web import LiveServer
from kagami.runtime.errors import ConfigError


@pytest.fixture
def live():
    hub = LiveHub()
    server = LiveServer(hub, port=0, camera_fps=1000.0)
    server.start()
    yield hub, server
    server.stop()


def test_the_page_needs_nothing_from_the_internet(live):
    _, server = live
    page = urllib.request.urlopen(server.url, timeout=5).read().decode()
    assert "<script>" in page and "/ws" in page
    assert not re.search(r"""(src|href)=["']?(https?:)?//""", page), "no asset from elsewhere"


async def _receive(ws, n, timeout=5.0):
    out, pending = [], None
    while len(out) < n:
        msg = await asyncio.wait_for(ws.receive(), timeout)
        if msg.type == aiohttp.WSMsgType.TEXT:
            data = json.loads(msg.data)
            if data["type"] == "image":
                pending = data
            else:
                out.append(data)
        elif msg.type == aiohttp.WSMsgType.BINARY:
            out.append({**pending, "bytes": msg.data})
    return out


def test_one_picture_in_flight_per_stream_and_the_newest_next(live):
    hub, server = live
    stamp = time.time_ns()
    hub.put_image("room", b"first", {"seq": 1, "stamp_ns": stamp})
    hub.put_status({"services": [{"service": "capture", "state": "running"}], "events": [], "missing": ["x"]})

    async def main():
        async with aiohttp.ClientSession() as session:
            async with session.ws_connect(server.url + "ws") as ws:
                got = await _receive(ws, 2)
                images = [g for g in got if g["type"] == "image"]
                assert images and images[0]["bytes"] == b"first" and images[0]["seq"] == 1
                for seq in range(2, 8):           # a slow browser: six pictures while it holds the first
                    hub.put_image("room", f"pic{seq}".encode(), {"seq": seq, "stamp_ns": stamp})
                await asyncio.sleep(0.3)
                more = [g for g in await _receive(ws, 1) if g["type"] == "image"]
                assert not more, "nothing is sent before the browser acknowledged the last picture"
                await ws.send_str(json.dumps({"type": "ack", "stream": "room"}))
                while True:
                    got = await _receive(ws, 1)
                    if got[0]["type"] == "image":
                        break
                assert got[0]["bytes"] == b"pic7", "the newest picture, the ones between are skipped"
                status = [g for g in await _receive(ws, 2) if g["type"] == "status"]
                assert status and status[0]["services"][0]["service"] == "capture" and status[0]["missing"] == ["x"]
                await ws.send_str(json.dumps({"type": "latency", "stream": "room", "samples_ms": [10, 20, 30, "x"]}))
                await ws.send_str("not json")
                await asyncio.sleep(0.2)

    asyncio.run(main())
    stats = json.loads(urllib.request.urlopen(server.url + "stats.json", timeout=5).read())
    room = stats["latency"]["room"]
    assert {k: room[k] for k in ("n", "p50_ms", "p90_ms")} == {"n": 3, "p50_ms": 20.0, "p90_ms": 28.0}
    # the server's share: when the pictures were ready in the hub, and sent, after their capture stamp
    assert room["at_ready_p50_ms"] >= 0 and room["at_send_p50_ms"] >= 0, room
    assert urllib.request.urlopen(server.url + "snapshot.jpg", timeout=5).read() == b"pic7"


def test_a_camera_picture_waits_while_a_room_picture_is_in_flight(live):
    hub, server = live
    stamp = time.time_ns()
    hub.put_image("room", b"room1", {"seq": 1, "stamp_ns": stamp})

    async def main():
        async with aiohttp.ClientSession() as session:
            async with session.ws_connect(server.url + "ws") as ws:
                got = [g for g in await _receive(ws, 2) if g["type"] == "image"]
                assert got and got[0]["stream"] == "room"
                hub.put_image("camera/cam0", b"cam1", {"seq": 1, "stamp_ns": stamp})
                await asyncio.sleep(0.3)
                early = [g for g in await _receive(ws, 1) if g["type"] == "image"]
                assert not early, "no camera picture while the browser has not acknowledged the room"
                await ws.send_str(json.dumps({"type": "ack", "stream": "room"}))
                while True:
                    got = await _receive(ws, 1)
                    if got[0]["type"] == "image":
                        break
                assert got[0]["stream"] == "camera/cam0" and got[0]["bytes"] == b"cam1"

    asyncio.run(main())


def test_a_taken_port_is_a_clear_error(live):
    _, server = live
    other = LiveServer(LiveHub(), port=server.port)
    with pytest.raises(ConfigError, match="live-view.web_port"):
        other.start()
