"""The thin Zenoh shell every node shares: one inbox, cached publishers, liveliness, drops.

Zenoh calls back on its own threads; a callback here only appends to the node's inbox, and
the node's single main thread does all decoding, stepping and publishing. That keeps every
core single-threaded and the order of work explicit.
"""

from __future__ import annotations

import logging
import math
import os
import queue
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TypeVar

import zenoh

from protocol.codec import DecodeError, decode
from protocol.drops import Drops
from protocol.messages import Message
from protocol.transport.security import Credentials, Tls
from protocol.transport.session import open_session

M = TypeVar("M", bound=Message)
log = logging.getLogger("relink.bus")
SUPERVISED_ENV = "RELINK_LAUNCHER_PID"  # set by the launcher for its children


@dataclass(frozen=True)
class BusOptions:
    """How a node process gets onto the bus: the run id its keys are scoped by, the router
    endpoints, its credential (None: an open bus) and the CA of a TLS router (None: plain TCP)."""

    run: str = "default"
    connect: tuple[str, ...] = ()
    credentials: Credentials | None = None
    tls: Tls | None = None

    def open(self, name: str) -> Bus:
        return Bus(name, self.connect, credentials=self.credentials, tls=self.tls)


@dataclass(frozen=True)
class Delivery:
    """One thing that reached the node: a sample on a subscribed key, or a liveliness change
    (`alive` False when the token went away; `cut` when this node had no router at that
    moment: the bus went down, which says nothing of the token's owner)."""

    tag: str
    key: str
    payload: bytes = b""
    alive: bool = True
    cut: bool = False
    at: float = field(default_factory=time.monotonic)  # when it arrived (a busy reader takes it later)


CUT_GRACE_S = 0.25  # a token's loss and its router's: reported within this of each other
BUS_WAIT_S = 60.0  # how long a node waits for a bus that went down (a router restarting)


class WorldWatch:
    """A node's view of the world's liveliness token: the world gone ends the node; the bus
    gone (its router lost, which takes every token with it) only pauses it, for at most
    `patience_s`, while the router restarts and the session reconnects on its own."""

    def __init__(self, patience_s: float = BUS_WAIT_S) -> None:
        self.patience_s = patience_s
        self.down_since: float | None = None  # when the bus went down, while it is
        self.world_gone = False

    def take(self, d: Delivery, now: float) -> None:
        if d.alive:
            self.down_since = None
        elif d.cut:
            self.down_since = now
            log.warning("the bus is down (no router): waiting up to %g s for it", self.patience_s)
        else:
            self.world_gone = True

    def ended(self, now: float) -> str | None:
        """Why the node stops now, or None."""
        if self.world_gone:
            return "the world process is gone"
        if self.down_since is not None and now - self.down_since > self.patience_s:
            return f"the bus was down for {self.patience_s:g} s"
        return None


class Bus:
    def __init__(
        self,
        name: str,
        connect: Sequence[str] = (),
        mode: str = "client",
        listen: Sequence[str] = (),
        credentials: Credentials | None = None,
        tls: Tls | None = None,
    ) -> None:
        self.name = name
        self.mode = mode
        self.session = open_session(mode, connect, listen, credentials=credentials, tls=tls)
        self.inbox: queue.Queue[Delivery] = queue.Queue()
        self.drops = Drops(name)
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._entities: list = []
        self._stop = threading.Event()
        self._beating: threading.Thread | None = None
        self._parent = os.getppid() if os.environ.get(SUPERVISED_ENV) == str(os.getppid()) else None
        self._router_lost_at = -math.inf  # when a router's transport last closed
        self._changes: dict[str, int] = {}  # liveliness changes seen per key
        self._lock = threading.Lock()
        if mode == "client":
            self._entities.append(self.session.info.declare_transport_events_listener(self._on_transport))

    def _on_transport(self, event: zenoh.TransportEvent) -> None:
        if event.kind == zenoh.SampleKind.DELETE and event.transport.whatami == zenoh.WhatAmI.ROUTER:
            self._router_lost_at = time.monotonic()

    # -- receiving ---------------------------------------------------------------------
    def subscribe(self, key: str, tag: str) -> None:
        put = self.inbox.put

        def on_sample(sample: zenoh.Sample) -> None:
            put(Delivery(tag, str(sample.key_expr), sample.payload.to_bytes()))

        self._entities.append(self.session.declare_subscriber(key, on_sample))

    def watch_alive(self, key: str, tag: str = "alive") -> None:
        """Liveliness tokens under `key`: present ones now (history), then every change. A
        loss is delivered CUT_GRACE_S late, marked `cut` when a router's transport closed
        within that time of it (a lost router takes every token with it, and Zenoh reports
        the two in either order), and not at all when the token came back meanwhile."""
        put = self.inbox.put

        def on_change(sample: zenoh.Sample) -> None:
            name, at = str(sample.key_expr), time.monotonic()
            with self._lock:
                seen = self._changes[name] = self._changes.get(name, 0) + 1
            if sample.kind == zenoh.SampleKind.PUT:
                put(Delivery(tag, name))
                return

            def judged() -> None:
                with self._lock:
                    if self._changes[name] != seen:
                        return  # back already, or gone again (that loss is judged on its own)
                put(Delivery(tag, name, alive=False, cut=abs(self._router_lost_at - at) <= CUT_GRACE_S))

            later = threading.Timer(CUT_GRACE_S, judged)
            later.daemon = True
            later.start()

        self._entities.append(self.session.liveliness().declare_subscriber(key, on_change, history=True))

    def recv(self, timeout: float | None) -> Delivery | None:
        """The next delivery, or None after `timeout` s. A process the launcher supervises
        exits here once its launcher is gone, so no child outlives a killed launcher."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            left = 1.0 if deadline is None else min(1.0, deadline - time.monotonic())
            try:
                return self.inbox.get(timeout=max(0.0, left))
            except queue.Empty:
                if self._parent is not None and os.getppid() != self._parent:
                    raise SystemExit(f"{self.name}: the launcher is gone; exiting") from None
                if deadline is not None and time.monotonic() >= deadline:
                    return None

    def connected(self) -> bool:
        """A router is reachable now (a client's session reconnects on its own after a loss;
        a router or peer is its own bus)."""
        return self.mode != "client" or bool(list(self.session.info.routers_zid()))

    def decode(self, delivery: Delivery, expected: type[M]) -> M | None:
        """The message, or None after counting the drop against the key it came on."""
        try:
            return decode(delivery.payload, expected)
        except DecodeError as exc:
            self.drops.add(delivery.key, exc.reason)
            return None

    # -- sending -----------------------------------------------------------------------
    def publish(self, key: str, payload: bytes) -> None:
        pub = self._publishers.get(key)
        if pub is None:
            # lockstep traffic must never be dropped under load: block instead
            pub = self.session.declare_publisher(
                key, congestion_control=zenoh.CongestionControl.BLOCK, reliability=zenoh.Reliability.RELIABLE
            )
            self._publishers[key] = pub
        pub.put(payload)

    def announce(self, key: str) -> None:
        """Declare a liveliness token: others see this node alive until it closes or dies."""
        self._entities.append(self.session.liveliness().declare_token(key))

    def serve(self, key: str, answer: Callable[[], bytes | None]) -> None:
        """Answer queries on `key` (runs on a Zenoh thread: `answer` must only read)."""

        def on_query(query: zenoh.Query) -> None:
            data = answer()
            if data is not None:
                query.reply(key, data)

        self._entities.append(self.session.declare_queryable(key, on_query))

    def fetch(self, key: str, timeout: float = 2.0) -> bytes | None:
        for reply in self.session.get(key, timeout=timeout):
            if reply.ok is not None:
                return reply.ok.payload.to_bytes()
        return None

    def beat(self, key: str, payload: Callable[[], bytes], period_s: float = 0.5) -> None:
        """Publish `payload()` on `key` every `period_s` from a thread of its own, until closed."""
        pub = self.session.declare_publisher(key)
        self._entities.append(pub)

        def loop() -> None:
            while not self._stop.wait(period_s):
                try:
                    pub.put(payload())
                except zenoh.ZError:
                    return

        self._beating = threading.Thread(target=loop, name=f"{self.name} heartbeat", daemon=True)
        self._beating.start()

    # -- lifetime ----------------------------------------------------------------------
    def close(self) -> None:
        self._stop.set()
        if self._beating is not None:
            self._beating.join()
        if self.session.is_closed():
            return
        for ent in [*self._entities, *self._publishers.values()]:
            try:
                ent.undeclare()
            except zenoh.ZError:
                pass
        self._entities.clear()
        self._publishers.clear()
        self.session.close()

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
