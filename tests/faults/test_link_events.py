"""A subscriber whose link events nobody reads (connected to endpoints no one binds yet: about ten
CONNECT_RETRIED a second each) must still close, and keep receiving: libzmq stops at 1000 queued
events, and ``disable_monitor`` then blocked for ever with the GIL held (it froze a fault test)."""
from __future__ import annotations

import subprocess
import sys

import pytest

SCRIPT = """
import time
from kagami.runtime.bus import Subscriber
from kagami.runtime.security import Security
sub = Subscriber([f"tcp://127.0.0.1:{29400 + i}" for i in range(30)], ["x"],
                 security=Security(max_message_bytes=1 << 20))
time.sleep(8)       # about 2400 link events, none read
sub.close()
print("closed")
"""


@pytest.mark.slow
def test_a_subscriber_with_unread_link_events_still_closes():
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "closed" in out.stdout, out.stderr[-2000:]
