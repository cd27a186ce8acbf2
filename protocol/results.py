"""The result of one trial: the interface users and checks rely on (DESIGN section 8)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict

Status = Literal["success", "infeasible", "timeout"]


class Groups(BaseModel):
    model_config = ConfigDict(extra="forbid")
    initial: int
    max: int
    final: int


class ChainLink(BaseModel):
    model_config = ConfigDict(extra="forbid")
    agent: int
    x: float
    y: float


class TrialResult(BaseModel):
    model_config = ConfigDict(extra="forbid")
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
