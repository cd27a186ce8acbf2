"""The radio emulator process: the Radio core over Zenoh.

Per tick k it waits for the Tick (poses, map version, how many frames each node sent during
k-1), for all those frames and for the true map of that version, then hands every node its
RxBatch and publishes the link graph. Agents hear each other only through here. The frames
and Ticks held, when a Tick is complete and the delivery are protocol.lockstep.RadioSide's,
as in the in-process run; this shell adds the true maps, the patience and Zenoh.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from protocol.codec import DecodeError, decode, encode
from protocol.grid import OccupancyGrid
from protocol.keys import Keys
from protocol.lockstep import RadioSide
from protocol.messages import Frame, MapSnapshot, Resync, Tick
from protocol.snapshot import grid_of
from protocol.transport.bootstrap import fetch_mission
from protocol.transport.bus import BusOptions, Delivery, WorldWatch
from radio.model import Radio, RadioSettings

log = logging.getLogger("relink.radio")
RESTART_WAIT_S = 1.0  # how long a restarted radio waits for frames it may never have been sent


@dataclass(frozen=True)
class RadioOptions:
    bus: BusOptions = BusOptions()
    seed: int = 0  # of the loss process
    settings: RadioSettings = RadioSettings()
    frame_wait_s: float = 10.0  # a frame the Tick announced and that never came is given up


class RadioNode:
    def __init__(self, options: RadioOptions) -> None:
        self.options = options
        self.keys = Keys(options.bus.run)
        self.maps: dict[int, OccupancyGrid] = {}
        self.ended = False
        self.joined_k = -1  # the tick being collected when it started (a restart mid-trial)
        self.world = WorldWatch()
        self.sent: list[tuple[str, bytes]] = []  # the last delivery, said again on a resync
        self.waited_since: float | None = None  # since when the next Tick has waited

    def run(self) -> int:
        keys = self.keys
        with self.options.bus.open("radio") as bus:
            self.bus = bus
            bus.subscribe(keys.tick(), "tick")
            bus.subscribe(keys.radio_tx("*"), "tx")
            bus.subscribe(keys.map(), "map")
            bus.subscribe(keys.resync(), "resync")
            bus.watch_alive(keys.alive("world", "*"), "world")
            mission = fetch_mission(bus, keys)
            radio = Radio(
                mission.team.c_range,
                ideal=mission.strategy == "full",
                settings=self.options.settings,
                rng=np.random.default_rng(self.options.seed),
            )
            self.lockstep = RadioSide(radio, mission.base)
            snap = bus.fetch(keys.map())
            if snap:
                self._take_map(decode(snap, MapSnapshot))
            bus.announce(keys.alive("radio", 0))
            current = bus.fetch(keys.tick())  # restarted mid-trial: the tick now being collected
            if current:
                self._handle(Delivery("tick", keys.tick(), current))
                pending = self.lockstep.pending
                self.joined_k = pending.k if pending is not None else -1
            while not self.ended:
                d = bus.recv(timeout=0.5)
                if d is not None:
                    self._handle(d)
                if why := self.world.ended(time.monotonic()):
                    log.error("%s; the radio stops", why)
                    return 1
                if self.world.down_since is not None:
                    self.waited_since = None  # no patience is spent while the bus is down
                while (tick := self.lockstep.pending) is not None and self._ready(tick):
                    self._deliver(tick)
                    self.waited_since = None
                if self.lockstep.pending is not None and self.waited_since is None:
                    self.waited_since = time.monotonic()
            return 0

    def _handle(self, d: Delivery) -> None:
        if d.tag == "world":
            self.world.take(d, time.monotonic())
        elif d.tag == "resync":
            if self.bus.decode(d, Resync) is not None:
                for key, payload in self.sent:  # the nodes drop what they hold already
                    self.bus.publish(key, payload)
                self.waited_since = None  # the frames lost in the outage are being said again
        elif d.tag == "tick":
            tick = self.bus.decode(d, Tick)
            if tick is not None and tick.over:
                self.ended = True
            elif tick is not None:
                self._drop(d, self.lockstep.take_tick(tick))
        elif d.tag == "map":
            snap = self.bus.decode(d, MapSnapshot)
            if snap is not None:
                self._take_map(snap)
        elif d.tag == "tx":
            frame = self.bus.decode(d, Frame)
            if frame is None:
                return
            if self.keys.node_of(d.key) != frame.src:
                self.bus.drops.add(d.key, "wrong-sender")
            else:
                self._drop(d, self.lockstep.take_frame(frame))

    def _drop(self, d: Delivery, why: str | None) -> None:
        if why is not None:
            self.bus.drops.add(d.key, why)

    def _take_map(self, snap: MapSnapshot) -> None:
        self.maps[snap.version] = grid_of(snap)

    def _ready(self, tick: Tick) -> bool:
        if tick.map_version not in self.maps:
            if self.waited_since is not None and time.monotonic() - self.waited_since > 1.0:
                data = self.bus.fetch(self.keys.map())
                if data:
                    try:
                        self._take_map(decode(data, MapSnapshot))
                    except DecodeError:
                        pass
            return False
        if self.lockstep.complete(tick):
            return True
        # the frames of the tick it joined in may have been sent before it listened: wait briefly
        patience = self.options.frame_wait_s if tick.k - 1 > self.joined_k else RESTART_WAIT_S
        if self.waited_since is not None and time.monotonic() - self.waited_since > patience:
            log.warning("tick %d: gave up waiting for frames %s", tick.k, dict(tick.frames_sent))
            return True
        return False

    def _deliver(self, tick: Tick) -> None:
        t0 = time.perf_counter()
        grid = self.maps[tick.map_version]
        for old in [v for v in self.maps if v < tick.map_version]:
            del self.maps[old]
        batches, links = self.lockstep.deliver(grid)
        self.sent = [(self.keys.radio_rx(rx.agent), encode(rx)) for rx in batches]
        latency_ms = (time.perf_counter() - t0) * 1000.0
        links = links.model_copy(update={"latency_ms": latency_ms})
        self.sent.append((self.keys.radio_links(), encode(links)))
        for key, payload in self.sent:
            self.bus.publish(key, payload)


def run_radio(options: RadioOptions) -> int:
    return RadioNode(options).run()
