"""The robot's brain, sans I/O: `step(observation, inbox) -> (command, outbox)`.

The brain owns the belief and the team knowledge; a strategy (full, search, pred) turns them
into a waypoint. It never reads a clock or a socket, so the same inputs give the same
outputs in one process or in many.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from agent.belief import Belief
from agent.fields import FieldCache
from agent.strategies import make_strategy
from protocol.codec import DecodeError, decode, encode
from protocol.messages import Command, Observation, Packet, RxBatch
from protocol.mission import Mission


class Brain:
    def __init__(self, me: int, mission: Mission) -> None:
        self.me = me
        self.mission = mission
        self.belief = Belief(mission.prior)
        self.cache = FieldCache()
        # last known position of every agent and the tick it is from
        self.poses: dict[int, tuple[float, float]] = {i: tuple(p) for i, p in enumerate(mission.start)}
        self.pose_tick: dict[int, int] = {i: 0 for i in range(mission.n_agents)}
        self.dropped: Counter[str] = Counter()
        self.k = 0
        self.pose = tuple(mission.start[me])
        self.sent_pose = self.pose
        self.strategy = make_strategy(mission.strategy, self)

    @property
    def t(self) -> float:
        return self.k * self.mission.dt

    def step(self, obs: Observation, inbox: RxBatch) -> tuple[Command, list[bytes]]:
        self.k = obs.k
        self.sent_pose = self.pose  # what the others last heard of us
        self.pose = (obs.x, obs.y)
        self.poses[self.me], self.pose_tick[self.me] = self.pose, obs.k
        if obs.revealed:
            self.belief.merge(obs.revealed)
        if self.strategy.senses:
            ranges = np.frombuffer(obs.ranges, dtype="<f4")
            self.belief.observe(obs.x, obs.y, ranges, obs.range_max, self.t, self.me)
        for frame in inbox.frames:
            try:
                pkt = decode(frame.payload, Packet)
            except DecodeError as exc:
                self.dropped[exc.reason] += 1
                continue
            self.hear(pkt)
        waypoint, status = self.strategy.decide()
        out = self.strategy.packet()
        cmd = Command(
            k=obs.k, agent=self.me, x=waypoint[0], y=waypoint[1], frames_sent=len(out), status=status
        )
        return cmd, [encode(p) for p in out]

    def hear(self, pkt: Packet) -> None:
        if 0 <= pkt.src < self.mission.n_agents and pkt.src != self.me:
            if pkt.k >= self.pose_tick.get(pkt.src, -1):
                self.poses[pkt.src], self.pose_tick[pkt.src] = (pkt.x, pkt.y), pkt.k
        if pkt.records:
            self.belief.merge(pkt.records)
        self.strategy.heard(pkt)

    def own_packet(self, **fields) -> Packet:
        return Packet(
            src=self.me, k=self.k, x=self.pose[0], y=self.pose[1], digest=self.belief.digest, **fields
        )
