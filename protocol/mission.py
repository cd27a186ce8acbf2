"""What every robot knows when the trial starts: the prior map, base, goal, the team's
initial positions and the team's parameters. Never the changes: those are the truth."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import msgpack
import numpy as np

from protocol.config import TeamConfig
from protocol.grid import OccupancyGrid


@dataclass(frozen=True)
class Mission:
    prior: OccupancyGrid
    base: tuple[float, float]
    goal: tuple[float, float]
    start: tuple[tuple[float, float], ...]  # initial position of agent i
    team: TeamConfig
    dt: float
    strategy: str
    # where the building plan has doors (x, y, w, h): a door the prior shows closed may have
    # opened, so a team does not give up on a chain before it has looked at them
    doors: tuple[tuple[float, float, float, float], ...] = ()
    cycle_fix: bool = True  # Pred: on a detected cycle, one group keeps its chain (paper Sect. 5)
    fields: str = "skfmm"  # the field engine the robots plan with (protocol.config.FIELD_BACKENDS)

    @property
    def n_agents(self) -> int:
        return len(self.start)

    @cached_property  # asked at every chain test
    def door_centres(self) -> tuple[tuple[float, float], ...]:
        return tuple((x + w / 2, y + h / 2) for x, y, w, h in self.doors)

    def to_bytes(self) -> bytes:
        return msgpack.packb(
            {
                "shape": list(self.prior.shape),
                "resolution": self.prior.resolution,
                "origin": list(self.prior.origin),
                "prior": np.packbits(self.prior.occupied).tobytes(),
                "base": list(self.base),
                "goal": list(self.goal),
                "start": [list(p) for p in self.start],
                "team": self.team.model_dump(),
                "dt": self.dt,
                "strategy": self.strategy,
                "doors": [list(d) for d in self.doors],
                "cycle_fix": self.cycle_fix,
                "fields": self.fields,
            },
            use_bin_type=True,
        )

    @classmethod
    def from_bytes(cls, data: bytes) -> Mission:
        d = msgpack.unpackb(data, raw=False)
        shape = tuple(d["shape"])
        bits = np.unpackbits(np.frombuffer(d["prior"], dtype=np.uint8), count=shape[0] * shape[1])
        prior = OccupancyGrid(bits.reshape(shape).astype(bool), d["resolution"], tuple(d["origin"]))
        return cls(
            prior=prior,
            base=tuple(d["base"]),
            goal=tuple(d["goal"]),
            start=tuple(tuple(p) for p in d["start"]),
            team=TeamConfig(**d["team"]),
            dt=d["dt"],
            strategy=d["strategy"],
            doors=tuple(tuple(float(v) for v in r) for r in d.get("doors", ())),
            cycle_fix=bool(d.get("cycle_fix", True)),
            fields=str(d.get("fields", "skfmm")),
        )
