"""A Scenario is plain data: the map, the timed changes, the team's initial positions.

It is what `deploy` generates and what the world process loads, so it has a file form
(msgpack). Nothing in it depends on how robots plan.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import msgpack
import numpy as np

from protocol.config import RunConfig
from protocol.grid import OccupancyGrid
from protocol.mission import Mission
from world_sim.worldmap import Door, WorldMap

EventKind = Literal["door-close", "door-open", "obstacle"]
FORMAT = "relink-scenario"
FORMAT_VERSION = 1


class ScenarioError(ValueError):
    pass


@dataclass(frozen=True)
class ChangeEvent:
    t: float
    kind: EventKind
    door: str | None = None
    rect: tuple[float, float, float, float] | None = None  # x, y, w, h (m) for obstacles

    def to_dict(self) -> dict:
        return {
            "t": self.t,
            "kind": self.kind,
            "door": self.door,
            "rect": list(self.rect) if self.rect else None,
        }

    @classmethod
    def from_dict(cls, d: dict) -> ChangeEvent:
        rect = tuple(float(v) for v in d["rect"]) if d.get("rect") is not None else None
        return cls(float(d["t"]), d["kind"], d.get("door"), rect)


@dataclass(frozen=True)
class MapState:
    """Door states and obstacles: what the change events have done so far."""

    door_open: dict[str, bool]
    obstacles: tuple[tuple[float, float, float, float], ...] = ()

    def apply(self, ev: ChangeEvent) -> MapState:
        if ev.kind == "obstacle":
            return MapState(self.door_open, self.obstacles + (ev.rect,))
        return MapState({**self.door_open, ev.door: ev.kind == "door-open"}, self.obstacles)


@dataclass(frozen=True)
class Scenario:
    world: WorldMap
    events: tuple[ChangeEvent, ...]
    agents: tuple[tuple[float, float], ...]
    seed: int | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        names = {d.name for d in self.world.doors}
        for ev in self.events:
            if ev.kind in ("door-close", "door-open") and ev.door not in names:
                raise ScenarioError(f"event at t={ev.t}: unknown door {ev.door!r}")
            if ev.kind == "obstacle" and (ev.rect is None or ev.rect[2] <= 0 or ev.rect[3] <= 0):
                raise ScenarioError(f"event at t={ev.t}: an obstacle needs a rect with positive size")
        for i, p in enumerate(self.agents):
            if not self.world.prior.is_free(*p):
                raise ScenarioError(f"agent {i} starts at ({p[0]:.2f}, {p[1]:.2f}), which is not free space")

    @property
    def initial_state(self) -> MapState:
        return MapState({d.name: d.open for d in self.world.doors})

    def state_at(self, t: float) -> MapState:
        s = self.initial_state
        for ev in sorted(self.events, key=lambda e: e.t):
            if ev.t <= t:
                s = s.apply(ev)
        return s

    def grid_of(self, state: MapState) -> OccupancyGrid:
        grid = self.world.grid(state.door_open)
        if not state.obstacles:
            return grid
        occ = grid.occupied.copy()
        for rect in state.obstacles:
            rr, cc = grid.rect_cells(*rect)
            occ[rr, cc] = True
        return grid.with_occupied(occ)

    def truth_at(self, t: float) -> OccupancyGrid:
        return self.grid_of(self.state_at(t))

    @property
    def final_truth(self) -> OccupancyGrid:
        return self.truth_at(float("inf"))

    # -- file form -----------------------------------------------------------------
    def to_bytes(self) -> bytes:
        w = self.world.walls
        return msgpack.packb(
            {
                "format": FORMAT,
                "version": FORMAT_VERSION,
                "name": self.world.name,
                "shape": list(w.shape),
                "resolution": w.resolution,
                "origin": list(w.origin),
                "walls": np.packbits(w.occupied).tobytes(),
                "doors": [{"name": d.name, "rect": list(d.rect), "open": d.open} for d in self.world.doors],
                "base": list(self.world.base),
                "goal": list(self.world.goal),
                "events": [e.to_dict() for e in self.events],
                "agents": [list(p) for p in self.agents],
                "seed": self.seed,
                "meta": self.meta,
            },
            use_bin_type=True,
        )

    @classmethod
    def from_bytes(cls, data: bytes) -> Scenario:
        try:
            d = msgpack.unpackb(data, raw=False)
            if not isinstance(d, dict) or d.get("format") != FORMAT:
                raise ScenarioError("not a relink scenario file")
            if d.get("version") != FORMAT_VERSION:
                raise ScenarioError(f"scenario format version {d.get('version')!r} is not supported")
            shape = tuple(d["shape"])
            bits = np.unpackbits(np.frombuffer(d["walls"], dtype=np.uint8), count=shape[0] * shape[1])
            walls = OccupancyGrid(bits.reshape(shape).astype(bool), d["resolution"], tuple(d["origin"]))
            doors = tuple(Door(x["name"], tuple(x["rect"]), bool(x["open"])) for x in d["doors"])
            world = WorldMap(d["name"], walls, doors, tuple(d["base"]), tuple(d["goal"]))
            events = tuple(ChangeEvent.from_dict(e) for e in d["events"])
            agents = tuple(tuple(float(v) for v in p) for p in d["agents"])
            return cls(world, events, agents, d.get("seed"), d.get("meta") or {})
        except ScenarioError:
            raise
        except Exception as exc:
            raise ScenarioError(f"corrupt scenario file ({type(exc).__name__}: {exc})") from None

    def save(self, path: str | Path) -> None:
        Path(path).write_bytes(self.to_bytes())

    @classmethod
    def load(cls, path: str | Path) -> Scenario:
        try:
            data = Path(path).read_bytes()
        except OSError as exc:
            raise ScenarioError(f"{path}: {exc.strerror}") from None
        try:
            return cls.from_bytes(data)
        except ScenarioError as exc:
            raise ScenarioError(f"{path}: {exc}") from None


def mission_of(scenario: Scenario, config: RunConfig) -> Mission:
    """What the robots are told at t = 0: the prior, base, goal, start and the team's rules."""
    w = scenario.world
    doors = tuple(d.rect for d in w.doors)
    return Mission(
        w.prior,
        w.base,
        w.goal,
        scenario.agents,
        config.team,
        config.dt,
        config.strategy,
        doors,
        config.cycle_fix,
        config.fields,
    )
