"""Run configuration: the paper's setting (Sect. 5.1) as validated defaults."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

Strategy = Literal["full", "search", "pred"]
STRATEGIES: tuple[str, ...] = ("full", "search", "pred")
# the distance-field engine the robots plan with: scikit-fmm (the reference) or the compiled one
FieldBackend = Literal["skfmm", "fast"]
FIELD_BACKENDS: tuple[str, ...] = ("skfmm", "fast")
REFERENCE_FIELDS: FieldBackend = "skfmm"  # what a trial is made and judged on, whatever the robots use
DEFAULT_FIELDS: FieldBackend = REFERENCE_FIELDS  # the robots' engine unless a run says otherwise


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class TeamConfig(_Strict):
    n_agents: int = Field(7, ge=1, le=500)
    c_range: float = Field(30.0, gt=0, description="communication range, m (line of sight needed)")
    v_range: float = Field(30.0, gt=0, description="lidar range, m")
    speed: float = Field(2.0, gt=0, description="maximum speed, m/s")
    lidar_beams: int = Field(720, ge=8, le=4096)
    goal_tolerance: float = Field(0.5, gt=0, description="an agent this close to the goal is at it, m")


class TrialConfig(_Strict):
    """How the trial generator changes the world (paper Sect. 5.1)."""

    closures: int = Field(3, ge=0)
    openings: int = Field(5, ge=0)
    obstacles: int = Field(5, ge=0)
    obstacle_min: float = Field(1.0, gt=0, description="smallest obstacle side, m")
    obstacle_max: float = Field(4.0, gt=0, description="largest obstacle side, m")
    clearance: float = Field(3.0, ge=0, description="obstacles keep this far from base, goal, robots, m")
    placement: Literal["deployment", "uniform"] = "deployment"
    # "paper": the closures and obstacles fall on the routes a chain takes (the paper's share of
    # unsolvable trials); "default": anywhere
    profile: Literal["default", "paper"] = "default"

    @model_validator(mode="after")
    def _sizes(self) -> TrialConfig:
        if self.obstacle_min > self.obstacle_max:
            raise ValueError("obstacle_min must not exceed obstacle_max")
        return self


class RadioConfig(_Strict):
    """What the radio does on top of range and line of sight (the emulator's settings)."""

    loss: float = Field(0.0, ge=0.0, le=1.0, description="probability a receiver misses a frame")
    latency: int = Field(0, ge=0, description="extra ticks a frame spends in the air")
    bandwidth: int | None = Field(None, gt=0, description="payload bytes a sender may send per tick")


class RunConfig(_Strict):
    seed: int = Field(0, ge=0)
    strategy: Strategy = "pred"
    map: str = "office"
    dt: float = Field(0.2, gt=0, description="tick length, s")
    time_limit: float = Field(600.0, gt=0, description="a trial ends as timeout after this, s")
    base: tuple[float, float] = (5.0, 5.0)
    goal: tuple[float, float] = (80.0, 80.0)
    team: TeamConfig = TeamConfig()
    trial: TrialConfig = TrialConfig()
    radio: RadioConfig = RadioConfig()
    cycle_fix: bool = True  # Pred: break mutual interceptions (paper, end of Sect. 5)
    fields: FieldBackend = DEFAULT_FIELDS  # the robots' field engine; the trial is made on the reference

    @property
    def max_ticks(self) -> int:
        return int(round(self.time_limit / self.dt))
