"""The agent and base-station processes: a node's core (a Brain, or the BaseStation) over Zenoh.

A node steps once it holds its tick k whole (protocol.lockstep.NodeSide: an agent its
Observation and its RxBatch, the base its RxBatch alone), publishes its frames on its own
`radio/tx/<id>`, then its Command (which tells the world how many frames it sent), then, an
agent, telemetry for monitors. What differs between the two is data: agent.roles.Role.
"""

from __future__ import annotations

import logging
import os
import signal
import time
from dataclasses import dataclass

from agent.brain import Brain
from agent.fields import FieldCache, release_threads
from agent.roles import role_of
from protocol.codec import encode
from protocol.comms import BASE
from protocol.keys import Keys
from protocol.lockstep import NodeSide, frames_of
from protocol.messages import Command, Fault, Heartbeat, Observation, Resync, RxBatch, Telemetry, Tick
from protocol.mission import Mission
from protocol.transport.bootstrap import fetch_mission
from protocol.transport.bus import BusOptions, Delivery, WorldWatch

log = logging.getLogger("relink.agent")

# fields marched for this run before this process began, by backend: a process forked from
# one that made them (deploy.forkserver) starts with them, and its first plan marches none
_warm: dict[str, FieldCache] = {}


def warm(mission: Mission) -> None:
    """Make here what every agent of `mission` makes before its first tick (the lidar's beam
    templates, the fields of the strategy's plans on the prior), for processes forked from
    this one: fields are a pure function of map and source, so a plan is the same either way."""
    brain = Brain(0, mission)
    brain.prepare()
    release_threads()  # a process that forks has no thread but its own
    _warm[mission.fields] = brain.cache


@dataclass(frozen=True)
class NodeOptions:
    bus: BusOptions = BusOptions()
    startup_s: float = 60.0
    rejoin: bool = False  # join a trial already running (a lost agent restarted)


class AgentNode:
    def __init__(self, me: int, options: NodeOptions) -> None:
        self.me = me
        self.role = role_of(me)
        self.name = self.role.label.format(me=me)
        self.options = options
        self.keys = Keys(options.bus.run)
        self.lockstep = NodeSide(me, observes=self.role.observes)
        self.exit_code: int | None = None
        self.first_k: int | None = None  # the first tick seen
        self.world = WorldWatch()
        self.sent: list[tuple[str, bytes]] = []  # what the last step published, said again on a resync

    def run(self) -> int:
        keys, me = self.keys, self.me
        with self.options.bus.open(self.name) as bus:
            self.bus = bus
            if self.role.observes:
                bus.subscribe(keys.obs(me), "obs")
            bus.subscribe(keys.radio_rx(me), "rx")
            bus.subscribe(keys.tick(), "tick")  # for the end of the trial and faults aimed at us
            bus.subscribe(keys.resync(), "resync")
            bus.watch_alive(keys.alive("world", "*"), "world")
            mission = fetch_mission(bus, keys, self.options.startup_s)
            if me not in (BASE, *range(mission.n_agents)):
                log.error("node id %d: this run has agents 0..%d and the base -1", me, mission.n_agents - 1)
                return 2
            self.brain = self.role.make(me, mission, _warm.get(mission.fields))
            self.brain.prepare()  # before we say we are up: the world then starts the trial
            bus.announce(keys.alive(self.role.name, me))
            self._turned = time.monotonic()
            bus.beat(keys.heartbeat(me), self._heartbeat)
            while self.exit_code is None:
                self._turned = time.monotonic()
                d = bus.recv(timeout=1.0)
                if d is not None:
                    self._handle(d)
                self._step_ready()
                if self.exit_code is None and (why := self.world.ended(time.monotonic())):
                    log.error("%s; %s stops", why, self.name)
                    self.exit_code = 1
            return self.exit_code

    def _heartbeat(self) -> bytes:
        return encode(Heartbeat(node=self.me, k=self.lockstep.last_k, busy_s=time.monotonic() - self._turned))

    def _handle(self, d: Delivery) -> None:
        if d.tag == "world":
            self.world.take(d, time.monotonic())
        elif d.tag == "resync":
            if self.bus.decode(d, Resync) is not None:
                for key, payload in self.sent:  # the receivers drop what they hold already
                    self.bus.publish(key, payload)
        elif d.tag == "tick":
            tick = self.bus.decode(d, Tick)
            if tick is None:
                return
            if self.first_k is None:
                self.first_k = tick.k
                if tick.k > 0 and not self.options.rejoin and not tick.over:
                    log.error("the trial is at tick %d already: join a running trial with --rejoin", tick.k)
                    self.exit_code = 2
                    return
                if tick.k > 0:
                    log.info("rejoining at tick %d: the belief comes from the neighbours met", tick.k)
            for fault in self.lockstep.heard(tick):
                self._suffer(fault)
            if tick.over:
                self.exit_code = 0
        elif d.tag == "obs":
            obs = self.bus.decode(d, Observation)
            if obs is not None:
                self._drop(d, self.lockstep.take_obs(obs))
        elif d.tag == "rx":
            rx = self.bus.decode(d, RxBatch)
            if rx is not None:
                self._drop(d, self.lockstep.take_rx(rx))

    def _drop(self, d: Delivery, why: str | None) -> None:
        if why is not None:
            self.bus.drops.add(d.key, why)

    def _suffer(self, fault: Fault) -> None:
        if fault.kind == "agent-kill":
            log.error("%s killed by fault injection", self.name)
            os.kill(os.getpid(), signal.SIGKILL)
        elif fault.kind == "agent-freeze" and fault.seconds:
            log.warning("%s frozen for %.1f s by fault injection", self.name, fault.seconds)
            time.sleep(fault.seconds)

    def _step_ready(self) -> None:
        due = self.lockstep.due()
        if due is None:
            return
        t0 = time.perf_counter()
        cmd, out = self.brain.step(*due)
        tx = self.keys.radio_tx(self.me)
        self.sent = [(tx, encode(frame)) for frame in frames_of(self.me, cmd.k, out)]
        self.sent.append((self.keys.cmd(self.me), encode(cmd)))
        for key, payload in self.sent:
            self.bus.publish(key, payload)
        if self.role.telemetry:
            self._telemetry(cmd, (time.perf_counter() - t0) * 1000.0)

    def _telemetry(self, cmd: Command, step_ms: float) -> None:
        b = self.brain
        tel = Telemetry(
            k=cmd.k,
            agent=self.me,
            x=b.pose[0],
            y=b.pose[1],
            waypoint=(cmd.x, cmd.y),
            status=cmd.status,
            mode=b.strategy.mode(cmd.status),
            step_ms=step_ms,
        )
        self.bus.publish(self.keys.agent_status(self.me), encode(tel))


def run_node(me: int, options: NodeOptions) -> int:
    return AgentNode(me, options).run()
