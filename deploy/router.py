"""`relink router`: the Zenoh router every relink process connects to, as a Python session
in router mode (zenohd is not on PyPI). It runs until SIGINT or SIGTERM."""

from __future__ import annotations

import signal
import threading

from protocol.session import open_session


def run_router(listen: str) -> int:
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    session = open_session("router", listen=[listen])
    print(f"relink router: listening on {listen}", flush=True)
    try:
        stop.wait()
    finally:
        session.close()
    return 0
