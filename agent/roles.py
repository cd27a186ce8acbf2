"""What a node id is in a run: an agent (a Brain) or the base station. Both are a `Core` the
same node shell drives; the role, as data, says what differs around it."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from agent.base_station import BaseStation
from agent.brain import Brain
from agent.fields import FieldCache
from protocol.comms import BASE
from protocol.messages import Command, Observation, RxBatch
from protocol.mission import Mission


class Core(Protocol):
    """A node's sans-I/O core: made ready before the first tick, then stepped once a tick."""

    def prepare(self) -> None: ...

    def step(self, obs: Observation | None, inbox: RxBatch) -> tuple[Command, list[bytes]]: ...


@dataclass(frozen=True)
class Role:
    name: str  # its liveliness token's role
    label: str  # how logs and the bus call it (`{me}`: its id)
    observes: bool  # steps on its Observation and RxBatch (else on the RxBatch alone)
    telemetry: bool  # publishes Telemetry for monitors
    make: Callable[[int, Mission, FieldCache | None], Core]  # (id, mission, fields marched already)


AGENT = Role("agent", "agent {me}", observes=True, telemetry=True, make=Brain)
BASE_STATION = Role(
    "base", "base", observes=False, telemetry=False, make=lambda _me, mission, _fields: BaseStation(mission)
)


def role_of(me: int) -> Role:
    return BASE_STATION if me == BASE else AGENT
