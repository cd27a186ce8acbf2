"""`relink router`: the Zenoh router every relink process connects to, as a Python session
in router mode (zenohd is not on PyPI). It runs until SIGINT or SIGTERM."""

from __future__ import annotations

import ctypes
import json
import os
import signal
import time
from collections.abc import Sequence
from pathlib import Path

from protocol.transport.bus import SUPERVISED_ENV
from protocol.transport.security import Credentials, Tls, linked_routers
from protocol.transport.session import SessionError, ensure_listenable, open_session


def _acl(path: str) -> dict:
    try:
        acl = json.loads(Path(path).read_text())
    except OSError as exc:
        raise SessionError(f"--acl {path}: cannot read ({exc.strerror})") from None
    except ValueError as exc:
        raise SessionError(f"--acl {path}: not JSON ({exc})") from None
    if not isinstance(acl, dict):
        raise SessionError(f"--acl {path}: expected a JSON object (a Zenoh access_control block)")
    return acl


def _zids_at(connect: Sequence[str], credentials: Credentials | None, tls: Tls | None) -> list[str]:
    """The ids of the routers at `connect`, asked over an authenticated client session: the
    access control of this router must know them, for a link it opens carries no user."""
    session = open_session("client", connect, credentials=credentials, tls=tls, timeout=30.0)
    try:
        return [str(z) for z in session.info.routers_zid()]
    finally:
        session.close()


MALLOC_ARENAS = 1
_M_ARENA_MAX = -8  # glibc's mallopt parameter


def _few_malloc_arenas() -> None:
    """glibc gives each thread that allocates at once an arena of its own and seldom returns
    their freed pages, so a router's Zenoh threads grew its memory with every session that came
    and went (bench/router_churn.py: +7 MB in 180 rounds of 11 sessions, +1.3 MB with one
    arena). A MALLOC_ARENA_MAX of the user's wins; elsewhere than glibc, nothing to do."""
    if "MALLOC_ARENA_MAX" in os.environ:
        return
    try:
        libc = ctypes.CDLL(None)
        libc.mallopt(_M_ARENA_MAX, MALLOC_ARENAS)
    except (OSError, AttributeError):
        pass


def run_router(
    listen: str,
    users_file: str | None = None,
    acl_file: str | None = None,
    tls: Tls | None = None,
    connect: Sequence[str] = (),
    credentials: Credentials | None = None,
) -> int:
    """Serve `listen`; with `connect`, link with the routers there (Zenoh routes between them),
    authenticating as `credentials` (the run's `router` user) where they check users."""
    # a plain flag: the handler runs in the main thread between bytecodes, and an Event's set()
    # there can wait for the lock that the same thread's wait() holds (a router that never ends)
    stopped: list[int] = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, _frame: stopped.append(signum))
    _few_malloc_arenas()  # before Zenoh starts its threads
    acl = _acl(acl_file) if acl_file else None
    if users_file and not os.access(users_file, os.R_OK):
        raise SessionError(f"--users {users_file}: cannot read the user list")
    ensure_listenable(listen)
    if acl is not None and connect:
        acl = linked_routers(acl, _zids_at(connect, credentials, tls))
    session = open_session(
        "router", connect, [listen], users_file=users_file, acl=acl, tls=tls, credentials=credentials
    )
    how = "authenticated, access-controlled" if acl else ("authenticated" if users_file else "open")
    linked = f", linked to {', '.join(connect)}" if connect else ""
    print(f"relink router: listening on {listen} ({how}){linked}", flush=True)
    launcher = os.environ.get(SUPERVISED_ENV)
    parent = os.getppid()
    try:
        while not stopped:
            time.sleep(0.05)  # a stop is taken within this
            if launcher == str(parent) and os.getppid() != parent:
                break  # the launcher is gone: nobody else will stop this router
    finally:
        session.close()
    return 0
