"""The agent and base-station processes: a Brain (or the BaseStation) over Zenoh.

An agent steps once it holds both its Observation and its RxBatch of tick k, publishes its
frames on its own `radio/tx/<id>`, then its Command (which tells the world how many frames
it sent), then telemetry for monitors. The base station steps on its RxBatch alone and
answers with a Command too, so the world and the radio know its frames are out.
"""

from __future__ import annotations

import logging
import os
import signal
import time
from dataclasses import dataclass

from agent.base_station import BaseStation
from agent.brain import Brain
from protocol.codec import encode
from protocol.comms import BASE
from protocol.keys import Keys
from protocol.messages import Command, Fault, Frame, Heartbeat, Observation, RxBatch, Telemetry, Tick
from protocol.transport.bootstrap import fetch_mission
from protocol.transport.bus import BusOptions, Delivery

log = logging.getLogger("relink.agent")


@dataclass(frozen=True)
class NodeOptions:
    bus: BusOptions = BusOptions()
    startup_s: float = 60.0
    rejoin: bool = False  # join a trial already running (a lost agent restarted)


class AgentNode:
    def __init__(self, me: int, options: NodeOptions) -> None:
        self.me = me
        self.options = options
        self.keys = Keys(options.bus.run)
        self.obs: dict[int, Observation] = {}
        self.rx: dict[int, RxBatch] = {}
        self.exit_code: int | None = None
        self.last_k = -1  # the last tick stepped
        self.first_k: int | None = None  # the first tick seen
        self.tick_k = -1  # the newest tick seen

    @property
    def role(self) -> str:
        return "base" if self.me == BASE else "agent"

    def run(self) -> int:
        keys, me = self.keys, self.me
        name = "base" if me == BASE else f"agent {me}"
        with self.options.bus.open(name) as bus:
            self.bus = bus
            if me != BASE:
                bus.subscribe(keys.obs(me), "obs")
            bus.subscribe(keys.radio_rx(me), "rx")
            bus.subscribe(keys.tick(), "tick")  # for the end of the trial and faults aimed at us
            bus.watch_alive(keys.alive("world", "*"), "world")
            mission = fetch_mission(bus, keys, self.options.startup_s)
            if me != BASE and not 0 <= me < mission.n_agents:
                log.error("agent id %d: this run has agents 0..%d", me, mission.n_agents - 1)
                return 2
            self.brain = BaseStation(mission) if me == BASE else Brain(me, mission)
            if me != BASE:
                self.brain.prepare()  # before we say we are up: the world then starts the trial
            self.mission = mission
            bus.announce(keys.alive(self.role, me))
            self._turned = time.monotonic()
            bus.beat(keys.heartbeat(me), self._heartbeat)
            while self.exit_code is None:
                self._turned = time.monotonic()
                d = bus.recv(timeout=1.0)
                if d is not None:
                    self._handle(d)
                self._step_ready()
            return self.exit_code

    def _heartbeat(self) -> bytes:
        return encode(Heartbeat(node=self.me, k=self.last_k, busy_s=time.monotonic() - self._turned))

    def _handle(self, d: Delivery) -> None:
        if d.tag == "world":
            if not d.alive:
                log.error("the world process is gone; %s stops", self.role)
                self.exit_code = 1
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
            if tick.k <= self.tick_k and not tick.over:
                return  # said again (a radio restarted): its faults are suffered already
            self.tick_k = tick.k
            for fault in tick.faults:
                if fault.agent == self.me:
                    self._suffer(fault)
            if tick.over:
                self.exit_code = 0
        elif d.tag == "obs":
            obs = self.bus.decode(d, Observation)
            if obs is not None and self._mine(d, obs.agent, obs.k):
                self.obs[obs.k] = obs
        elif d.tag == "rx":
            rx = self.bus.decode(d, RxBatch)
            if rx is not None and self._mine(d, rx.agent, rx.k):
                self.rx[rx.k] = rx

    def _mine(self, d: Delivery, agent: int, k: int) -> bool:
        """For this node and a tick not yet stepped (one already stepped is a duplicate)."""
        why = "not-mine" if agent != self.me else "stale" if k <= self.last_k else None
        if why:
            self.bus.drops.add(d.key, why)
        return why is None

    def _suffer(self, fault: Fault) -> None:
        if fault.kind == "agent-kill":
            log.error("%s killed by fault injection", self.role)
            os.kill(os.getpid(), signal.SIGKILL)
        elif fault.kind == "agent-freeze" and fault.seconds:
            log.warning("%s frozen for %.1f s by fault injection", self.role, fault.seconds)
            time.sleep(fault.seconds)

    def _step_ready(self) -> None:
        ready = sorted(k for k in self.rx if self.me == BASE or k in self.obs)
        for k in ready[-1:]:  # after a stall only the newest tick matters; older ones are past
            rx = self.rx.pop(k)
            self.last_k = k
            t0 = time.perf_counter()
            if self.me == BASE:
                out = self.brain.step(k, rx)
                x, y = self.mission.base
                cmd = Command(k=k, agent=BASE, x=x, y=y, frames_sent=len(out))
            else:
                obs = self.obs.pop(k)
                cmd, out = self.brain.step(obs, rx)
                cmd = cmd.model_copy(update={"frames_sent": len(out)})
            for seq, payload in enumerate(out):
                frame = Frame(src=self.me, seq=seq, k=k, payload=payload)
                self.bus.publish(self.keys.radio_tx(self.me), encode(frame))
            self.bus.publish(self.keys.cmd(self.me), encode(cmd))
            if self.me != BASE:
                self._telemetry(cmd, (time.perf_counter() - t0) * 1000.0)
            for stale in [j for j in self.obs if j < k]:
                del self.obs[stale]
            for stale in [j for j in self.rx if j < k]:
                del self.rx[stale]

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
