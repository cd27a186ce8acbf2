"""The base station: a static radio node that relays and merges like an agent, never
moves and never plans."""

from __future__ import annotations

from collections import Counter

from agent.belief import Belief
from protocol.codec import DecodeError, decode, encode
from protocol.comms import BASE
from protocol.messages import Packet, RxBatch
from protocol.mission import Mission


class BaseStation:
    def __init__(self, mission: Mission) -> None:
        self.mission = mission
        self.belief = Belief(mission.prior)
        self.dropped: Counter[str] = Counter()

    def step(self, k: int, inbox: RxBatch) -> list[bytes]:
        for frame in inbox.frames:
            try:
                pkt = decode(frame.payload, Packet)
            except DecodeError as exc:
                self.dropped[exc.reason] += 1
                continue
            if pkt.records:
                self.belief.merge(pkt.records)
        x, y = self.mission.base
        return [encode(Packet(src=BASE, k=k, x=x, y=y, digest=self.belief.digest))]
