"""`relink inject` and `relink faults run`: an operator's faults, sent to a running system on
`ctl/fault`. The world stamps each with the tick it applies from and records it in the result.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from deploy.faults import due
from protocol.codec import encode
from protocol.keys import Keys
from protocol.messages import Fault, WorldState
from protocol.transport.bus import Bus
from protocol.transport.security import Credentials, Tls


class InjectError(RuntimeError):
    """No running system to inject into, or a fault it cannot take: one line."""


def parse_sides(text: str) -> list[list[int]]:
    """`0,1,2/3,4` -> [[0, 1, 2], [3, 4]] (node -1 is the base station)."""
    try:
        sides = [[int(v) for v in part.split(",") if v.strip()] for part in text.split("/")]
    except ValueError:
        raise InjectError(f"partition {text!r}: expected ids like 0,1,2/3,4,-1") from None
    if len(sides) < 2 or not all(sides):
        raise InjectError(f"partition {text!r}: give at least two non-empty sides separated by '/'")
    return sides


def _await_world(bus: Bus, keys: Keys, timeout: float) -> None:
    bus.watch_alive(keys.alive("world", "*"), "world")
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        d = bus.recv(timeout=max(0.0, deadline - time.monotonic()))
        if d is not None and d.tag == "world" and d.alive:
            return
    raise InjectError(f"no world of run {keys.run!r} is alive on this router")


def inject(
    connect: Sequence[str],
    run: str,
    faults: Sequence[Fault],
    timeout: float = 5.0,
    credentials: Credentials | None = None,
    tls: Tls | None = None,
) -> None:
    keys = Keys(run)
    with Bus("inject", connect, credentials=credentials, tls=tls) as bus:
        _await_world(bus, keys, timeout)
        for fault in faults:
            bus.publish(keys.ctl("fault"), encode(fault))
        time.sleep(0.2)  # let the samples leave before the session closes


def run_timeline(
    connect: Sequence[str],
    run: str,
    timeline: Sequence[tuple[float, Fault]],
    timeout: float = 30.0,
    credentials: Credentials | None = None,
    tls: Tls | None = None,
) -> int:
    """Send each fault when the world's clock reaches its time; returns how many were sent."""
    keys = Keys(run)
    sent = 0
    with Bus("faults", connect, credentials=credentials, tls=tls) as bus:
        _await_world(bus, keys, timeout)
        bus.subscribe(keys.state(), "state")
        bus.subscribe(keys.end(), "end")
        while sent < len(timeline):
            d = bus.recv(timeout=timeout)
            if d is None or d.tag == "end" or (d.tag == "world" and not d.alive):
                break
            if d.tag != "state" or (state := bus.decode(d, WorldState)) is None:
                continue
            now = due(timeline, sent, state.t)
            for _, fault in timeline[sent:now]:
                bus.publish(keys.ctl("fault"), encode(fault))
                print(f"t={state.t:.1f} s: {fault.kind}", flush=True)
            sent = now
        time.sleep(0.2)
    return sent
