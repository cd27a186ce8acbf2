"""`relink router`: the Zenoh router every relink process connects to, as a Python session
in router mode (zenohd is not on PyPI). It runs until SIGINT or SIGTERM."""

from __future__ import annotations

import os
import signal
import threading

from protocol.bus import SUPERVISED_ENV
from protocol.session import open_session


def run_router(listen: str) -> int:
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    session = open_session("router", listen=[listen])
    print(f"relink router: listening on {listen}", flush=True)
    launcher = os.environ.get(SUPERVISED_ENV)
    parent = os.getppid()
    try:
        while not stop.wait(1.0):
            if launcher == str(parent) and os.getppid() != parent:
                break  # the launcher is gone: nobody else will stop this router
    finally:
        session.close()
    return 0
