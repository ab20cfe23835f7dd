"""The live view's web server: one page, one WebSocket, inside the live-view process.

aiohttp (HTTP and WebSocket in one asyncio library) runs on its own thread with its own event
loop, so the bus loop never waits for a browser.  Routes:

- ``/``: the page (self-contained: HTML, CSS and JS inline, nothing from the internet);
- ``/ws``: the push channel.  The server sends ``{"type": "image", "stream", ...meta}`` (text) then
  the JPEG (binary), and a stream's next picture only after the browser acknowledged the last one
  (``{"type": "ack", "stream"}``): one picture in flight per stream, newest wins, so a slow browser
  never builds a backlog; and no camera picture while a room picture is in flight, so the room
  never waits behind a camera in a busy browser.  Status (services, events, what is missing) goes
  as ``{"type": "status"}`` twice a second.  The browser reports ``{"type": "latency", "stream", "samples_ms"}``:
  its receive time minus the picture's capture ``stamp_ns``;
- ``/stats.json``: those latencies (p50/p90 per stream) and the number of browsers;
- ``/snapshot.jpg``: the newest room picture.
"""
from __future__ import annotations

import asyncio
import json
import logging
import sys
import threading
import time

from kagami.runtime.errors import ConfigError

from .hub import LiveHub
from .page import PAGE

log = logging.getLogger(__name__)

STATUS_PERIOD_S = 0.5
# The server's thread shares the GIL with the bus loop (decoding frames, drawing camera overlays).
# At every socket call the server gives the GIL up and then waits up to Python's switch interval
# (5 ms by default) to get it back: several times per picture sent.
GIL_SWITCH_S = 0.0005


class _Client(dict):
    """One browser: its socket, its wake-up event, streams in flight, versions sent, send times."""

    def __init__(self, ws):
        super().__init__(ws=ws, wake=asyncio.Event(), inflight=set(), sent={}, last={})

    __hash__ = object.__hash__
    __eq__ = object.__eq__


class LiveServer:
    """Serve ``hub`` on ``host:port`` from a background thread.

    Args:
        hub: the pictures and status to show.
        host, port: where to listen (port 0: any free port; :attr:`port` tells which).
        camera_fps: at most this many pictures per second per camera stream, per browser.
    """

    def __init__(self, hub: LiveHub, host: str = "127.0.0.1", port: int = 8080, camera_fps: float = 15.0):
        self.hub = hub
        self.host = host
        self.port = port
        self.camera_period = 1.0 / camera_fps if camera_fps > 0 else 0.0
        self._loop: asyncio.AbstractEventLoop | None = None
        self._wake_pending = False
        self._thread: threading.Thread | None = None
        self._runner = None
        self._clients: set = set()

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/"

    # --- lifecycle --------------------------------------------------------------------------
    def start(self, timeout_s: float = 10.0) -> str:
        """Start listening; returns the page's address.  Raises ConfigError when the port is taken."""
        ready, failure = threading.Event(), []

        def main():
            loop = asyncio.new_event_loop()
            self._loop = loop
            asyncio.set_event_loop(loop)
            try:
                loop.run_until_complete(self._serve())
            except OSError as exc:
                failure.append(exc)
                ready.set()
                return
            ready.set()
            loop.run_forever()
            loop.run_until_complete(self._runner.cleanup())
            loop.close()

        self._thread = threading.Thread(target=main, name="live-view", daemon=True)
        self._thread.start()
        if not ready.wait(timeout_s):
            raise ConfigError(f"the live view did not start on {self.host}:{self.port} within {timeout_s} s")
        if failure:
            raise ConfigError(f"the live view cannot listen on {self.host}:{self.port} ({failure[0]}); "
                              "set another port with --set live-view.web_port=N (0: any free port)")
        self.hub.set_waker(self._wake_from_bus)
        sys.setswitchinterval(min(sys.getswitchinterval(), GIL_SWITCH_S))
        return self.url

    def stop(self) -> None:
        self.hub.set_waker(None)
        if self._loop is not None and self._thread is not None and self._thread.is_alive():
            for client in list(self._clients):
                asyncio.run_coroutine_threadsafe(client["ws"].close(), self._loop)
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(timeout=3.0)

    async def _serve(self) -> None:
        from aiohttp import web

        app = web.Application()
        app.router.add_get("/", self._page)
        app.router.add_get("/ws", self._ws)
        app.router.add_get("/stats.json", self._stats)
        app.router.add_get("/snapshot.jpg", self._snapshot)
        self._runner = web.AppRunner(app, access_log=None)
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.host, self.port, reuse_address=True)
        await site.start()
        self.port = site._server.sockets[0].getsockname()[1]

    def _wake_from_bus(self) -> None:
        """Called by the bus loop at every new picture or status: one wake of the server's loop is
        scheduled at a time (each ``call_soon_threadsafe`` writes to the loop's self-pipe; a picture
        put while a wake is pending is sent by that wake)."""
        if self._wake_pending:
            return
        self._wake_pending = True
        self._loop.call_soon_threadsafe(self._wake_all)

    def _wake_all(self) -> None:
        self._wake_pending = False    # first: a picture put from now on schedules the next wake
        for client in self._clients:
            client["wake"].set()

    # --- handlers ---------------------------------------------------------------------------
    async def _page(self, request):
        from aiohttp import web

        return web.Response(text=PAGE, content_type="text/html", headers={"Cache-Control": "no-store"})

    async def _stats(self, request):
        from aiohttp import web

        return web.json_response({"latency": self.hub.latency(), "clients": len(self._clients),
                                  "streams": self.hub.versions()})

    async def _snapshot(self, request):
        from aiohttp import web

        got = self.hub.image("room")
        if got is None:
            return web.Response(status=503, text="no room picture yet: is the renderer running (kagami status)?")
        return web.Response(body=got[1], content_type="image/jpeg")

    async def _ws(self, request):
        from aiohttp import WSMsgType, web

        # no permessage-deflate: the pictures are JPEG (nothing to gain) and aiohttp deflates large
        # messages in a worker thread, a hop and a copy per picture on the render loop's two cores
        ws = web.WebSocketResponse(heartbeat=10.0, max_msg_size=1 << 20, compress=False)
        await ws.prepare(request)
        client = _Client(ws)
        self._clients.add(client)
        self.hub.clients = len(self._clients)
        sender = asyncio.ensure_future(self._send_loop(client))
        try:
            async for msg in ws:
                if msg.type != WSMsgType.TEXT:
                    continue
                try:
                    data = json.loads(msg.data)
                except ValueError:
                    log.warning("live view: a browser sent something that is not JSON; ignored")
                    continue
                if not isinstance(data, dict):
                    continue
                if data.get("type") == "ack":
                    client["inflight"].discard(data.get("stream"))
                    client["wake"].set()
                elif data.get("type") == "latency" and isinstance(data.get("samples_ms"), list):
                    self.hub.add_latency(str(data.get("stream")), data["samples_ms"])
        finally:
            sender.cancel()
            self._clients.discard(client)
            self.hub.clients = len(self._clients)
        return ws

    async def _send_loop(self, client: dict) -> None:
        ws, next_status = client["ws"], 0.0
        try:
            while not ws.closed:
                try:
                    await asyncio.wait_for(client["wake"].wait(), timeout=STATUS_PERIOD_S)
                except asyncio.TimeoutError:
                    pass
                client["wake"].clear()
                now = time.monotonic()
                soonest = STATUS_PERIOD_S
                # the room first: a camera picture encoded and sent before it would delay it
                for name, version in sorted(self.hub.versions().items(), key=lambda kv: kv[0] != "room"):
                    if name in client["inflight"] or client["sent"].get(name) == version:
                        continue
                    if name != "room" and "room" in client["inflight"]:
                        continue    # the browser is busy with the room: camera pictures wait for its ack
                    if name.startswith("camera/"):
                        wait = client["last"].get(name, 0.0) + self.camera_period - now
                        if wait > 0:
                            soonest = min(soonest, wait)
                            continue
                    got = self.hub.image(name)
                    if got is None or got[1] is None:
                        continue
                    version, jpeg, meta = got
                    if isinstance(meta.get("stamp_ns"), int):
                        self.hub.add_sent(name, (time.time_ns() - meta["stamp_ns"]) * 1e-6)
                    await ws.send_str(json.dumps({"type": "image", "stream": name, "version": version, **meta}))
                    await ws.send_bytes(jpeg)
                    client["inflight"].add(name)
                    client["sent"][name], client["last"][name] = version, now
                if now >= next_status:  # every period: the latency figures change even when status does not
                    _, doc = self.hub.status()
                    await ws.send_str(json.dumps({"type": "status", **doc, "latency": self.hub.latency()},
                                                 default=str))
                    next_status = now + STATUS_PERIOD_S
                if soonest < STATUS_PERIOD_S:
                    self._loop.call_later(soonest, client["wake"].set)
        except (ConnectionError, RuntimeError, asyncio.CancelledError):
            return
