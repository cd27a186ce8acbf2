"""The base station: a static radio node that relays and merges like an agent, never
moves and never plans. It steps like a Brain (agent.roles), on its RxBatch alone."""

from __future__ import annotations

from agent.knowledge import NodeState
from protocol.comms import BASE
from protocol.messages import Command, Observation, RxBatch
from protocol.mission import Mission


class BaseStation:
    def __init__(self, mission: Mission) -> None:
        self.mission = mission
        self.node = NodeState(BASE, mission)

    @property
    def belief(self):
        return self.node.belief

    def prepare(self) -> None:
        """Nothing to make ahead: the base never plans."""

    def step(self, obs: Observation | None, inbox: RxBatch) -> tuple[Command, list[bytes]]:
        """Hear, then tell: a Command at its own position, so the world and the radio know
        its frames are out (it has no sensors: `obs` is None)."""
        self.node.hear_all(inbox)
        x, y = self.mission.base
        outbox = [self.node.packet_bytes(inbox.k, x, y)]
        return Command(k=inbox.k, agent=BASE, x=x, y=y, frames_sent=len(outbox)), outbox
