"""The result of one trial: the interface users and checks rely on (DESIGN section 8)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict

Status = Literal["success", "infeasible", "timeout"]


class Groups(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    initial: int
    max: int
    final: int


class ChainLink(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    agent: int
    x: float
    y: float


class FaultRecord(BaseModel):
    """An injected fault as the world recorded it: when it applied and what it was."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    k: int
    t: float
    kind: str
    detail: str = ""


class TrialResult(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    seed: int
    strategy: str
    solvable: bool | None
    status: Status
    mission_time_s: float | None
    reconnection_time_s: float | None
    distance_m: float
    groups: Groups
    chain: list[ChainLink]
    ticks: int
    wall_s: float
    faults: list[FaultRecord] = []  # only in runs with injected faults

    def as_json(self) -> dict:
        """The result object of DESIGN section 8, plus `faults` when any were injected."""
        return self.model_dump(exclude=set() if self.faults else {"faults"})
