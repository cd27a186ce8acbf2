"""The World core, the ground truth: gymnasium-style `reset()` and `step(commands)`.

Agents move toward their commanded waypoint at most `speed * dt` per tick and stop at the
last free position before a true obstacle. Change events apply at their time. Each tick
every agent gets an Observation: its true pose and a lidar scan of the true map (plus, for
the Full baseline only, the true changes as data).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from protocol.config import RunConfig
from protocol.geometry import advance, distance
from protocol.lidar import angle_increment, angle_min, cast
from protocol.lockstep import AgentBack, AgentLost, WorldEvent
from protocol.messages import AgentPose, CellRecord, Command, Fault, Observation, Tick
from protocol.results import ChainLink, FaultRecord, Groups, TrialResult
from world_sim.metrics import MetricsTracker
from world_sim.scenario import ChangeEvent, Scenario

WORLD_OBSERVER = -2  # observer id of records the world reveals to the Full baseline
CONCLUDED = ("infeasible", "trapped")


def detail_of(event: WorldEvent) -> str:
    """The text a record of the result gives an event: a fault's fields but its kind and
    tick (`door=d3`, `agent=2 seconds=5.0`), an agent's id, a restart's tick."""
    if isinstance(event, Fault):
        fields = event.model_dump(exclude={"kind", "k"}, exclude_none=True)
        return " ".join(f"{name}={value}" for name, value in fields.items())
    return event.detail


class World:
    def __init__(self, scenario: Scenario, config: RunConfig, reveal_truth: bool = False) -> None:
        self.scenario = scenario
        self.config = config
        self.reveal_truth = reveal_truth
        self.n = len(scenario.agents)
        self.metrics = MetricsTracker(
            config.team.c_range, scenario.world.base, scenario.world.goal, config.team.goal_tolerance
        )

    # -- gymnasium-style verbs ----------------------------------------------------------
    def reset(self) -> tuple[Tick, dict[int, Observation]]:
        self.k = 0
        self.positions = {i: (float(p[0]), float(p[1])) for i, p in enumerate(self.scenario.agents)}
        self.heading = dict.fromkeys(self.positions, 0.0)
        self.travelled = 0.0
        self.status: dict[int, str] = dict.fromkeys(self.positions, "active")
        self.state = self.scenario.initial_state
        self.truth = self.scenario.grid_of(self.state)
        self.map_version = 0
        self.changed_cells: set[tuple[int, int]] = set()
        self._events = sorted(self.scenario.events, key=lambda e: e.t)
        self._next_event = 0
        self.faults: list[FaultRecord] = []
        self.lost: set[int] = set()  # agents whose process is gone or hung: they relay nothing
        self.outcome: str | None = None
        self.end_time: float | None = None
        self._apply_events()
        self._scan_cache: dict[int, tuple] = {}
        self._account()
        return self._tick({}), self._observations()

    def step(self, commands: Mapping[int, Command]) -> tuple[Tick, dict[int, Observation]]:
        if self.done:
            raise RuntimeError("step() after the trial ended; call reset()")
        limit = self.config.team.speed * self.config.dt
        for i, cmd in sorted(commands.items()):
            if cmd.k != self.k or cmd.agent != i:
                continue  # a stale or misaddressed command moves nobody
            self.status[i] = cmd.status
            self._move(i, (cmd.x, cmd.y), limit)
        concluded = all(self.status[i] in CONCLUDED for i in self.positions if i not in self.lost)
        conclude_time = self.t
        self.k += 1
        self._apply_events()
        self._account()
        if not self.done and concluded:
            self.outcome, self.end_time = "infeasible", conclude_time
        if not self.done and self.k >= self.config.max_ticks:
            self.outcome, self.end_time = "timeout", None
        frames_sent = {i: c.frames_sent for i, c in sorted(commands.items())}
        return self._tick(frames_sent), self._observations()

    def inject(self, event: WorldEvent) -> None:
        """Record an event of the run now, as the result's `faults` list it: an injected fault
        (a door or obstacle changes the truth on the next step; the others are the radio's
        and the agents'), an agent lost or back (a lost one relays nothing in the chain), a
        radio restart. A door fault naming no door of the map raises ValueError, unrecorded."""
        change = self._change_of(event)
        self.faults.append(FaultRecord(k=self.k, t=self.t, kind=event.kind, detail=detail_of(event)))
        if isinstance(event, AgentLost):
            self.lost.add(event.agent)
        elif isinstance(event, AgentBack):
            self.lost.discard(event.agent)
        if change is not None:
            pending = self._events[self._next_event :]
            at = self._next_event + sum(1 for e in pending if e.t <= change.t)
            self._events.insert(at, change)

    def _change_of(self, event: WorldEvent) -> ChangeEvent | None:
        """The change of the map a fault makes, now."""
        if not isinstance(event, Fault):
            return None
        if event.kind in ("door-close", "door-open") and event.door is not None:
            if event.door not in self.scenario.world.door_names:
                raise ValueError(f"unknown door {event.door!r}")
            return ChangeEvent(self.t, event.kind, door=event.door)
        if event.kind == "obstacle" and event.rect is not None:
            return ChangeEvent(self.t, "obstacle", rect=event.rect)
        return None

    # -- internals ---------------------------------------------------------------------
    @property
    def t(self) -> float:
        return self.k * self.config.dt

    @property
    def done(self) -> bool:
        return self.outcome is not None

    def _move(self, i: int, target: tuple[float, float], limit: float) -> None:
        if not (math.isfinite(target[0]) and math.isfinite(target[1])):
            return
        p = self.positions[i]
        d = distance(p, target)
        if d <= 1e-12:
            return
        if d > limit:
            f = limit / d
            target = (p[0] + f * (target[0] - p[0]), p[1] + f * (target[1] - p[1]))
        new = advance(self.truth, p, target)
        moved = distance(p, new)
        if moved > 0:
            self.heading[i] = math.atan2(new[1] - p[1], new[0] - p[0])
        self.travelled += moved
        self.positions[i] = new

    def _apply_events(self) -> None:
        applied = False
        while self._next_event < len(self._events) and self._events[self._next_event].t <= self.t + 1e-9:
            self.state = self.state.apply(self._events[self._next_event])
            self._next_event += 1
            applied = True
        if applied:
            new = self.scenario.grid_of(self.state)
            diff = np.argwhere(new.occupied != self.truth.occupied)
            self.changed_cells.update(map(tuple, diff.tolist()))
            self.truth = new
            self.map_version += 1
            self._revealed_version = -1

    def _account(self) -> None:
        working = {i: p for i, p in self.positions.items() if i not in self.lost}
        if self.metrics.update(self.t, self.truth, working) and self.outcome is None:
            self.outcome, self.end_time = "success", self.t

    def _tick(self, frames_sent: dict[int, int]) -> Tick:
        poses = [AgentPose(agent=i, x=p[0], y=p[1]) for i, p in sorted(self.positions.items())]
        return Tick(k=self.k, t=self.t, poses=poses, map_version=self.map_version, frames_sent=frames_sent)

    def _revealed(self) -> list[CellRecord] | None:
        if not self.reveal_truth or getattr(self, "_revealed_version", None) == self.map_version:
            return None
        self._revealed_version = self.map_version
        occ = self.truth.occupied
        return [(r, c, bool(occ[r, c]), self.t, WORLD_OBSERVER) for r, c in sorted(self.changed_cells)]

    def _observations(self) -> dict[int, Observation]:
        team = self.config.team
        revealed = self._revealed()
        out = {}
        for i, (x, y) in sorted(self.positions.items()):
            key = (x, y, self.map_version)
            cached = self._scan_cache.get(i)
            if cached is not None and cached[0] == key:
                ranges = cached[1]
            else:
                ranges = cast(self.truth, x, y, team.lidar_beams, team.v_range).astype("<f4").tobytes()
                self._scan_cache[i] = (key, ranges)
            out[i] = Observation(
                k=self.k,
                agent=i,
                x=x,
                y=y,
                theta=self.heading[i],
                angle_min=angle_min(team.lidar_beams),
                angle_increment=angle_increment(team.lidar_beams),
                range_max=team.v_range,
                ranges=ranges,
                revealed=revealed,
            )
        return out

    def result(self, seed: int, strategy: str, solvable: bool | None, wall_s: float) -> TrialResult:
        m = self.metrics
        status = self.outcome or "timeout"
        return TrialResult(
            seed=seed,
            strategy=strategy,
            solvable=solvable,
            status=status,
            mission_time_s=m.mission_time,
            reconnection_time_s=m.reconnection_time,
            distance_m=self.travelled,
            groups=Groups(initial=m.groups_initial or 0, max=m.groups_max, final=m.groups_final),
            chain=[ChainLink(agent=a, x=x, y=y) for a, x, y in m.chain],
            ticks=self.k,
            wall_s=wall_s,
            faults=list(self.faults),
        )
