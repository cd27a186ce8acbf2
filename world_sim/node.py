"""The world process: drives the World core over Zenoh in the lockstep of DESIGN section 3.

It is the clock and the ground truth. Per tick: publish the Tick and every agent's
Observation, wait for every live node's Command (or the deadline), apply injected faults,
step, publish the true map when it changed and the state for monitors. When the trial ends
it publishes a last Tick marked `over` (the cue for the other processes to exit) and the
result on `sim/end`. Whom a tick waits for and what the next Tick carries is
protocol.lockstep.WorldSide's, as in the in-process run; this shell adds the clocks
(deadlines, heartbeats, liveliness) and Zenoh.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

from protocol.codec import encode
from protocol.comms import BASE
from protocol.config import RunConfig
from protocol.keys import Keys
from protocol.lockstep import BusBack, RadioRestart, WorldEvent, WorldSide
from protocol.messages import Command, Fault, Heartbeat, MapSnapshot, Resync, Stop, TrialEnd, WorldState
from protocol.results import TrialResult
from protocol.snapshot import packed
from protocol.transport.bus import BusOptions, Delivery
from world_sim.scenario import Scenario, mission_of
from world_sim.world import World

log = logging.getLogger("relink.world")


class StartupError(RuntimeError):
    """Some process of the run never showed up."""


@dataclass(frozen=True)
class WorldOptions:
    bus: BusOptions = BusOptions()
    deadline_s: float = 10.0  # a node silent this long in one tick is stalled for that tick
    hang_s: float = 2.0  # an agent whose heartbeat stops this long is hung: not waited for
    radio_wait_s: float = 30.0  # how long the trial waits for a radio that is gone to come back
    bus_wait_s: float = 30.0  # how long it waits for a bus that went down (a router restarting)
    startup_s: float = 60.0  # every process must be up by then
    realtime: float | None = None  # tick on the wall clock at this factor (gives up equivalence)


def snapshot(world: World) -> MapSnapshot:
    g = world.truth
    return MapSnapshot(
        version=world.map_version,
        k=world.k,
        rows=g.shape[0],
        cols=g.shape[1],
        resolution=g.resolution,
        origin=tuple(g.origin),
        occupied=packed(g),
    )


class WorldNode:
    def __init__(self, scenario: Scenario, config: RunConfig, options: WorldOptions) -> None:
        self.scenario = scenario
        self.config = config
        self.options = options
        self.keys = Keys(options.bus.run)
        self.world = World(scenario, config, reveal_truth=config.strategy == "full")
        self.lockstep = WorldSide(self.world.n)
        self.mission_bytes = mission_of(scenario, config).to_bytes()
        self.map_bytes = b""
        self.map_bytes_version = -1
        self.tick_bytes: bytes | None = None  # the tick being collected, once ticking
        self.alive: set[str] = set()  # liveliness tokens present
        self.beats: dict[int, tuple[float, float]] = {}  # agent -> (arrival, busy_s) of its last beat
        self.stopped = ""
        self.bus_down = False  # every token went with the router: the clock holds until it is back
        self.state_bytes = b""

    # -- the process -------------------------------------------------------------------
    def run(self) -> TrialResult:
        start = time.perf_counter()
        keys, world = self.keys, self.world
        with self.options.bus.open("world") as bus:
            self.bus = bus
            bus.serve(keys.mission(), lambda: self.mission_bytes)
            bus.serve(keys.map(), lambda: self.map_bytes)
            bus.serve(keys.tick(), lambda: self.tick_bytes)  # for a radio restarted mid-tick
            bus.subscribe(keys.cmd("*"), "cmd")
            bus.subscribe(keys.ctl("fault"), "fault")
            bus.subscribe(keys.ctl("stop"), "stop")
            bus.subscribe(keys.heartbeat("*"), "beat")
            bus.watch_alive(keys.alive_all())
            bus.announce(keys.alive("world", 0))
            tick, observations = world.reset()
            self._publish_map()
            self._await_team()
            self._publish_state([])
            up = world.n - len(self.lockstep.lost)
            log.info("%d of %d agents, base and radio are up; tick 0", up, world.n)
            period = self.config.dt / self.options.realtime if self.options.realtime else None
            while not world.done and not self.stopped:
                t0 = time.monotonic()

                def publish(tick=tick, observations=observations) -> None:
                    self.tick_bytes = encode(tick)
                    bus.publish(keys.tick(), self.tick_bytes)
                    for i, obs in observations.items():
                        if i not in self.lockstep.lost:
                            bus.publish(keys.obs(i), encode(obs))

                publish()
                stalled = self._collect(tick.k, t0, period, publish)
                tick, observations = world.step(self.lockstep.moves())
                tick = self.lockstep.next_tick(tick)
                if self.map_bytes_version != world.map_version:
                    self._publish_map()
                self._publish_state(stalled)
                if period is not None:
                    time.sleep(max(0.0, period - (time.monotonic() - t0)))
            bus.publish(keys.tick(), encode(tick.model_copy(update={"over": True})))
            result = world.result(self.config.seed, self.config.strategy, None, time.perf_counter() - start)
            bus.publish(keys.end(), encode(TrialEnd(result=result, reason=self.stopped)))
            time.sleep(0.2)  # let the end message leave before the session closes
            return result

    # -- lockstep ----------------------------------------------------------------------
    @property
    def _radio_up(self) -> bool:
        return self.keys.alive("radio", 0) in self.alive

    def _expected(self) -> set[str]:
        keys = self.keys
        return {
            keys.alive("radio", 0),
            keys.alive("base", BASE),
            *(keys.alive("agent", i) for i in range(self.world.n) if i not in self.lockstep.lost),
        }

    def _await_team(self) -> None:
        deadline = time.monotonic() + self.options.startup_s
        while not self._expected() <= self.alive:
            d = self.bus.recv(timeout=max(0.0, deadline - time.monotonic()))
            if d is None:
                gone = sorted(filter(None, map(self.keys.parse_alive, self._expected() - self.alive)))
                if all(role == "agent" for role, _ in gone):  # robots lost before they were up
                    for _, i in gone:
                        log.warning("agent %d is not up after %g s: the trial starts without it", i,
                                    self.options.startup_s)  # fmt: skip
                        self._record(self.lockstep.lose(i))
                    return
                missing = ", ".join(f"{role} {ident}" for role, ident in gone)
                raise StartupError(
                    f"not up after {self.options.startup_s:g} s: {missing} (a big team on a big map "
                    "plans its deployment before it is up: give the world a longer --startup)"
                )
            self._handle(d, None)

    def _collect(self, k: int, t0: float, period: float | None, resend: Callable[[], None]) -> list[int]:
        """Commands of tick k from every live agent and the base, until the deadline; the
        agents stalled (silent past the deadline)."""
        budget = self.options.deadline_s if period is None else min(self.options.deadline_s, period)
        deadline = t0 + budget
        self.lockstep.open(k)
        resynced: float | None = None
        while not self.stopped:
            if self.bus_down:
                if not self._await_bus(k):
                    break
                resynced, deadline = -1.0, time.monotonic() + budget
            if resynced is not None and time.monotonic() - resynced > 1.0:
                # samples of the outage may be lost: everyone says again what it sent, until the
                # tick is in (a node's subscriptions may come back after its token)
                resend()
                self._resync(k)
                resynced = time.monotonic()
            if not self._radio_up:
                if not self._await_radio(k):
                    break
                resend()  # the new radio heard nothing of this tick: say it again
                deadline = time.monotonic() + budget
            self._catch_hung(k)
            waiting = self.lockstep.waiting
            if not waiting:
                break
            now = time.monotonic()
            if now >= deadline:
                log.warning("tick %d: no command from %s within %.1f s", k, sorted(waiting), budget)
                return sorted(waiting - {BASE})
            d = self.bus.recv(timeout=min(0.25, deadline - now))  # round often: hearts may stop
            cmd = None if d is None else self._handle(d, k)
            if cmd is not None:
                self.lockstep.take(cmd)
        return []

    def _await_radio(self, k: int) -> bool:
        """The radio is gone: hold the clock (nothing steps) until one is back, or give up;
        commands of this tick that come meanwhile count."""
        log.warning("tick %d: the radio is gone; waiting up to %g s for it", k, self.options.radio_wait_s)
        deadline = time.monotonic() + self.options.radio_wait_s
        while not self._radio_up and not self.stopped:
            d = self.bus.recv(timeout=max(0.0, deadline - time.monotonic()))
            if d is None:
                self.stopped = f"the radio was gone for {self.options.radio_wait_s:g} s"
                log.error("tick %d: %s; the trial ends", k, self.stopped)
                return False
            cmd = self._handle(d, k)
            if cmd is not None:
                self.lockstep.take(cmd)
        log.warning("tick %d: a radio is back; the trial goes on", k)
        self._record([RadioRestart(k)])
        return not self.stopped

    def _await_bus(self, k: int) -> bool:
        """The bus went down (its router lost; every node's session reconnects on its own):
        hold the clock until a router is back and every node waited for has its token up
        again; an agent not back in time is lost, a radio or base not back ends the trial."""
        wait = self.options.bus_wait_s
        log.warning("tick %d: the bus is down (no router); holding the clock up to %g s", k, wait)
        deadline = time.monotonic() + wait
        while not self.stopped and not (self.bus.connected() and self._expected() <= self.alive):
            d = self.bus.recv(timeout=min(0.25, max(0.0, deadline - time.monotonic())))
            cmd = None if d is None else self._handle(d, k)
            if cmd is not None:
                self.lockstep.take(cmd)
            if d is None and time.monotonic() >= deadline:
                gone = sorted(filter(None, map(self.keys.parse_alive, self._expected() - self.alive)))
                if not self.bus.connected() or any(role != "agent" for role, _ in gone):
                    self.stopped = f"the bus was down for {wait:g} s"
                    log.error("tick %d: %s; the trial ends", k, self.stopped)
                    return False
                for _, i in gone:
                    log.warning("tick %d: agent %d is not back after the bus came back", k, i)
                    self._record(self.lockstep.lose(i))
        self.bus_down = False
        now = time.monotonic()
        self.beats = {i: (now, busy) for i, (_, busy) in self.beats.items()}  # no beat came: none could
        log.warning("tick %d: the bus is back; every node says again what it sent", k)
        self._record([BusBack(k)])
        return not self.stopped

    def _resync(self, k: int) -> None:
        self.bus.publish(self.keys.resync(), encode(Resync(k=k)))
        if self.state_bytes:
            self.bus.publish(self.keys.state(), self.state_bytes)

    def _catch_hung(self, k: int) -> None:
        """An agent whose heartbeat stopped (a stopped process) or whose main loop has been
        stuck longer than a tick's deadline is not waited for: it stays where it is, radio
        off, until its heart beats again with its loop turning."""
        now = time.monotonic()
        for i, (at, busy) in sorted(self.beats.items()):
            if i in self.lockstep.lost:
                continue
            silent, stuck = now - at, busy + (now - at)
            if silent > self.options.hang_s or stuck > self.options.deadline_s:
                why = (
                    f"no heartbeat for {silent:.1f} s"
                    if silent > self.options.hang_s
                    else f"stuck {stuck:.0f} s"
                )
                log.warning(
                    "tick %d: agent %d is not responding (%s): it stays where it is, radio off", k, i, why
                )
                self._record(self.lockstep.lose(i, hung=True))

    def _beat(self, d: Delivery) -> None:
        beat = self.bus.decode(d, Heartbeat)
        if beat is None or beat.node < 0 or beat.node >= self.world.n:
            return
        if self.keys.node_of(d.key) != beat.node:
            self.bus.drops.add(d.key, "wrong-sender")
            return
        i = beat.node
        self.beats[i] = (time.monotonic(), beat.busy_s)
        if i in self.lockstep.lost and self.keys.alive("agent", i) in self.alive and beat.busy_s < 1.0:
            # a process that was stopped and runs again, or a new one (--rejoin) for a lost agent
            log.warning("agent %d is responding again: it rejoins the trial, radio on", i)
            self._record(self.lockstep.back(i))

    def _handle(self, d: Delivery, k: int | None) -> Command | None:
        """One delivery; returns a command of tick k from the node its key names."""
        if d.tag == "alive":
            (self.alive.add if d.alive else self.alive.discard)(d.key)
            if d.cut:  # the bus went down, not the node
                self.bus_down = True
                return None
            who = self.keys.parse_alive(d.key)
            if not d.alive and who is not None and who[0] == "agent":
                lost = self.lockstep.lose(who[1])
                if lost:
                    log.warning("agent %d is gone (liveliness lost): it stays where it is, radio off", who[1])
                self._record(lost)
            return None
        if d.tag == "beat":
            self._beat(d)
            return None
        if d.tag == "stop":
            stop = self.bus.decode(d, Stop)
            if stop is not None:
                self.stopped = stop.reason or "stopped by operator"
            return None
        if d.tag == "fault":
            fault = self.bus.decode(d, Fault)
            if fault is not None:
                self._take_fault(fault)
            return None
        cmd = self.bus.decode(d, Command)
        if cmd is None:
            return None
        if self.keys.node_of(d.key) != cmd.agent:
            self.bus.drops.add(d.key, "wrong-sender")
            return None
        if k is None or cmd.k != k:  # late (after a deadline), or of no tick at all
            self.bus.drops.add(d.key, "stale")
            return None
        return cmd

    def _take_fault(self, f: Fault) -> None:
        """Record a fault as it arrives; it applies from the next tick (map faults change the
        truth in the next step, the others reach the radio and the agents in the next Tick).
        An agent-kill before tick 0 is a robot lost before the start (its process died while
        starting, say); said again, it is not recorded twice."""
        before_start = self.tick_bytes is None
        if f.kind == "agent-kill" and before_start and f.agent in self.lockstep.lost:
            return
        try:
            self.world.inject(f)
        except ValueError as exc:
            log.warning("fault %s ignored: %s", f.kind, exc)
            return
        self.lockstep.fault(f)
        if f.kind == "agent-kill" and before_start:  # no Tick yet to carry it to the agent
            self._record(self.lockstep.lose(f.agent))

    def _record(self, events: list[WorldEvent]) -> None:
        for event in events:
            self.world.inject(event)

    # -- publications ------------------------------------------------------------------
    def _publish_map(self) -> None:
        self.map_bytes = encode(snapshot(self.world))
        self.map_bytes_version = self.world.map_version
        self.bus.publish(self.keys.map(), self.map_bytes)

    def _publish_state(self, stalled: list[int]) -> None:
        w = self.world
        state = WorldState(
            k=w.k,
            t=w.t,
            max_ticks=self.config.max_ticks,
            poses=[{"agent": i, "x": p[0], "y": p[1]} for i, p in sorted(w.positions.items())],
            status=dict(w.status),
            stalled=stalled,
            dead=sorted(self.lockstep.lost),
            map_version=w.map_version,
            distance_m=w.travelled,
            groups=w.metrics.groups_final,
            outcome=w.outcome,
        )
        self.state_bytes = encode(state)
        self.bus.publish(self.keys.state(), self.state_bytes)
