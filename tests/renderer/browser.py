"""Drive Debian's chromium headless through its DevTools protocol (its own WebSocket API, spoken
here with aiohttp): open a page, evaluate JavaScript in it, take a screenshot."""
from __future__ import annotations

import asyncio
import base64
import json
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
import urllib.request

import aiohttp


def chromium_path() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Browser:
    """A headless chromium showing ``url``; :meth:`evaluate` and :meth:`screenshot` talk to the page."""

    def __init__(self, url: str, width: int = 1400, height: int = 1100):
        self.port = free_port()
        self.profile = tempfile.mkdtemp(prefix="kagami-chromium-")  # removed by close()
        self.proc = subprocess.Popen(
            [chromium_path(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
             "--no-first-run", "--hide-scrollbars", f"--remote-debugging-port={self.port}",
             "--remote-allow-origins=*", f"--user-data-dir={self.profile}",
             f"--window-size={width},{height}", url],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        self.ws_url = self._page_socket(timeout=30.0)
        self._id = 0

    def _page_socket(self, timeout: float) -> str:
        give_up = time.monotonic() + timeout
        while time.monotonic() < give_up:
            try:
                listing = urllib.request.urlopen(f"http://127.0.0.1:{self.port}/json/list", timeout=2)
                targets = json.loads(listing.read())
                pages = [t for t in targets if t.get("type") == "page"]
                if pages:
                    return pages[0]["webSocketDebuggerUrl"]
            except OSError:
                pass
            time.sleep(0.3)
        raise AssertionError(f"chromium opened no DevTools page within {timeout} s")

    async def _call(self, method: str, params: dict) -> dict:
        async with aiohttp.ClientSession() as session:
            async with session.ws_connect(self.ws_url, max_msg_size=64 << 20) as ws:
                self._id += 1
                await ws.send_str(json.dumps({"id": self._id, "method": method, "params": params}))
                while True:
                    msg = await asyncio.wait_for(ws.receive(), 30.0)
                    data = json.loads(msg.data)
                    if data.get("id") == self._id:
                        if "error" in data:
                            raise AssertionError(f"{method}: {data['error']}")
                        return data["result"]

    def evaluate(self, expression: str):
        """The JSON value of a JavaScript expression evaluated in the page."""
        result = asyncio.run(self._call("Runtime.evaluate", {"expression": expression, "returnByValue": True}))
        if "exceptionDetails" in result:
            raise AssertionError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def screenshot(self) -> bytes:
        """PNG bytes of the page as shown."""
        return base64.b64decode(asyncio.run(self._call("Page.captureScreenshot", {"format": "png"}))["data"])

    def close(self) -> None:
        """Stop chromium and every process it started (they write into the profile while they
        live), then remove the profile."""
        for sig in (signal.SIGTERM, signal.SIGKILL):
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.proc.wait(timeout=5)
                break
            except subprocess.TimeoutExpired:
                continue
        give_up = time.monotonic() + 5.0
        while True:  # a helper process that outlived the browser may still be writing for a moment
            try:
                shutil.rmtree(self.profile)
                break
            except FileNotFoundError:
                break
            except OSError:
                if time.monotonic() > give_up:
                    shutil.rmtree(self.profile, ignore_errors=True)
                    break
                time.sleep(0.2)
