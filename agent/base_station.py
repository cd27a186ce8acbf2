"""The base station: a static radio node that relays and merges like an agent, never
moves and never plans."""

from __future__ import annotations

from agent.knowledge import NodeState
from protocol.comms import BASE
from protocol.messages import RxBatch
from protocol.mission import Mission


class BaseStation:
    def __init__(self, mission: Mission) -> None:
        self.mission = mission
        self.node = NodeState(BASE, mission)

    @property
    def belief(self):
        return self.node.belief

    def step(self, k: int, inbox: RxBatch) -> list[bytes]:
        self.node.hear_all(inbox)
        x, y = self.mission.base
        return [self.node.packet_bytes(k, x, y)]
