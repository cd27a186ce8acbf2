"""`relink router`: the Zenoh router every relink process connects to, as a Python session
in router mode (zenohd is not on PyPI). It runs until SIGINT or SIGTERM."""

from __future__ import annotations

import json
import os
import signal
import threading
from pathlib import Path

from protocol.bus import SUPERVISED_ENV
from protocol.session import open_session


def run_router(listen: str, users_file: str | None = None, acl_file: str | None = None) -> int:
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    acl = json.loads(Path(acl_file).read_text()) if acl_file else None
    session = open_session("router", listen=[listen], users_file=users_file, acl=acl)
    how = "authenticated, access-controlled" if acl else ("authenticated" if users_file else "open")
    print(f"relink router: listening on {listen} ({how})", flush=True)
    launcher = os.environ.get(SUPERVISED_ENV)
    parent = os.getppid()
    try:
        while not stop.wait(1.0):
            if launcher == str(parent) and os.getppid() != parent:
                break  # the launcher is gone: nobody else will stop this router
    finally:
        session.close()
    return 0
