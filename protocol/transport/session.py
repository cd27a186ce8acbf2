"""The one place a Zenoh session is configured: mode, endpoints, no multicast scouting.

Every relink process is a client of one router (`relink router`), so all traffic takes one
known path and nothing is discovered behind the user's back.
"""

from __future__ import annotations

import errno
import json
import os
import socket
import time
from collections.abc import Sequence
from pathlib import Path

import zenoh

from protocol.transport.security import Credentials, Tls

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


def free_loopback_endpoint() -> str:
    """A TCP endpoint on 127.0.0.1 with a port nobody listens on now (tests, benchmarks)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


class SessionError(RuntimeError):
    """The bus cannot be reached or an endpoint is unusable: one line for the user."""


def ensure_listenable(endpoint: str) -> None:
    """Refuse at once a tcp/ or tls/ endpoint whose port another process listens on (another
    run's router, say): a router started there would fail, and its clients would wait for a
    bus that is someone else's. Ports only lingering from a closed connection pass."""
    proto, _, address = endpoint.partition("/")
    host, sep, port = address.rpartition(":")
    if proto not in ("tcp", "tls") or not sep or not port.isdigit():
        return
    host = host.strip("[]") or "0.0.0.0"
    try:
        infos = socket.getaddrinfo(host, int(port), type=socket.SOCK_STREAM)
    except OSError as exc:
        raise SessionError(f"endpoint {endpoint}: cannot resolve {host!r} ({exc.strerror})") from None
    family, kind, _, _, where = infos[0]
    with socket.socket(family, kind) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(where)
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise SessionError(
                    f"{endpoint}: port {port} is in use (another relink run or router listens there); "
                    "pick a free one with --listen"
                ) from None
            raise SessionError(f"{endpoint}: cannot listen there ({exc.strerror})") from None


ZENOH_CONFIG_ENV = "ZENOH_CONFIG"  # Zenoh's own variable: a site's configuration file (JSON5)


def site_config() -> zenoh.Config:
    """The site's Zenoh configuration (the file `ZENOH_CONFIG` names: lease, shared memory,
    TLS it has, ...), or Zenoh's defaults. `session_config` sets over it what relink must keep:
    the mode, the endpoints, no scouting, authentication and access control.

    Shared memory is off unless the site's file names it: relink's samples are a few kB, and
    Zenoh's shared memory maps a 16 MB pool of every process on the host into each of its
    peers (half of an agent's resident memory, for nothing the bus needs)."""
    path = os.environ.get(ZENOH_CONFIG_ENV)
    text = ""
    if not path:
        conf = zenoh.Config()
    else:
        try:
            conf = zenoh.Config.from_file(path)
            text = Path(path).read_text(errors="replace")
        except (zenoh.ZError, OSError) as exc:
            why = str(exc).split(" at /")[0].strip().splitlines()[0] if str(exc) else type(exc).__name__
            raise SessionError(f"{ZENOH_CONFIG_ENV}={path}: not a Zenoh configuration ({why})") from None
    if "shared_memory" not in text:
        conf.insert_json5(SHARED_MEMORY, "false")
    return conf


SHARED_MEMORY = "transport/shared_memory/enabled"


def session_config(
    mode: str = "client",
    connect: Sequence[str] = (),
    listen: Sequence[str] = (),
    credentials: Credentials | None = None,
    users_file: str | None = None,
    acl: dict | None = None,
    tls: Tls | None = None,
) -> zenoh.Config:
    """A client authenticates with `credentials`; a router checks them against `users_file`
    (USER:PASSWORD lines) and enforces `acl` (a Zenoh `access_control` block). With `tls` the
    endpoints are tls/ ones: the router shows its certificate, clients check it with the CA."""
    if mode not in ("client", "peer", "router"):
        raise SessionError(f"session mode {mode!r}: use client, peer or router")
    for ep in (*connect, *listen):
        if "/" not in ep:
            raise SessionError(f"endpoint {ep!r}: expected PROTO/ADDRESS, e.g. {DEFAULT_ENDPOINT}")
    conf = site_config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    # a site file's endpoints are not every node's: relink's own replace them
    conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    auth = {}
    if credentials is not None:
        auth.update(user=credentials.user, password=credentials.password)
    if users_file is not None:
        auth["dictionary_file"] = str(users_file)
    if auth:
        conf.insert_json5("transport/auth/usrpwd", json.dumps(auth))
    if acl is not None:
        conf.insert_json5("access_control", json.dumps(acl))
    if tls is not None:
        plain = [ep for ep in (*connect, *listen) if not ep.startswith("tls/")]
        if plain:
            raise SessionError(f"endpoint {plain[0]}: with TLS certificates use a tls/HOST:PORT endpoint")
        conf.insert_json5("transport/link/tls", json.dumps(tls.link_config(mode)))
    return conf


def open_session(
    mode: str = "client",
    connect: Sequence[str] = (),
    listen: Sequence[str] = (),
    timeout: float = 10.0,
    credentials: Credentials | None = None,
    users_file: str | None = None,
    acl: dict | None = None,
    tls: Tls | None = None,
) -> zenoh.Session:
    """Open a session; a client retries until the router answers or `timeout` passes (a
    router or peer that cannot listen fails at once)."""
    zenoh.try_init_log_from_env()  # RUST_LOG=debug, say, shows Zenoh's own log
    conf_args = (mode, tuple(connect), tuple(listen))
    deadline = time.monotonic() + (timeout if mode == "client" else 0.0)
    while True:
        try:
            return zenoh.open(session_config(*conf_args, credentials, users_file, acl, tls))
        except zenoh.ZError as exc:
            if time.monotonic() >= deadline:
                where = ", ".join((*connect, *listen)) or "(no endpoint)"
                why = str(exc).split(" at /")[0].rstrip(". ")  # drop the Rust source location
                if credentials is not None:
                    why += f" (as {credentials.user!r}: is the router up, are the credentials right?)"
                raise SessionError(f"cannot open a zenoh {mode} session on {where}: {why}") from None
            time.sleep(0.2)
