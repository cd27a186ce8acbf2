"""The robot's brain, sans I/O: `step(observation, inbox) -> (command, outbox)`, the node
interface it shares with the base station (agent.roles).

The brain owns the node state (belief and team knowledge); a strategy (full, search, pred)
turns it into a waypoint and a plan to tell. It never reads a clock or a socket, so the
same inputs give the same outputs in one process or in many.
"""

from __future__ import annotations

import numpy as np

from agent.fields import FieldCache
from agent.knowledge import NodeState
from agent.strategies import make_strategy
from protocol.geometry import distance, supercover
from protocol.lidar import prepare as prepare_lidar
from protocol.messages import Command, Observation, RxBatch
from protocol.mission import Mission


class Brain:
    def __init__(self, me: int, mission: Mission, cache: FieldCache | None = None) -> None:
        """`cache`: fields are a pure function of map and source, so brains in one process
        (the in-process runner) may share one; each agent process has its own."""
        self.me = me
        self.mission = mission
        self.node = NodeState(me, mission)
        self.cache = cache if cache is not None else FieldCache(backend=mission.fields)
        if self.cache.backend != mission.fields:
            raise ValueError(f"a field cache on {self.cache.backend!r} for a mission on {mission.fields!r}")
        self.k = 0
        self.pose = tuple(mission.start[me])
        self.sent_pose = self.pose
        self.last_ranges: np.ndarray | None = None
        self.last_waypoint: tuple[float, float] | None = None
        self.strategy = make_strategy(mission.strategy, self)

    def prepare(self) -> None:
        """Do before the first tick what needs the mission alone: the lidar's beam templates
        and the strategy's plans on the prior map. An agent process starts cold, and its
        first tick would wait for them (6 of the 8 fields a Pred agent's first step
        marched); the results are the same either way."""
        m = self.mission
        prepare_lidar(m.prior, m.team.lidar_beams, m.team.v_range)
        self.strategy.prepare()

    @property
    def belief(self):
        return self.node.belief

    @property
    def t(self) -> float:
        return self.k * self.mission.dt

    def step(self, obs: Observation | None, inbox: RxBatch) -> tuple[Command, list[bytes]]:
        """One tick: sense, hear, decide; the Command says how many frames the outbox holds."""
        if obs is None:
            raise ValueError(f"agent {self.me} steps on its Observation of tick {inbox.k}")
        self.k = obs.k
        self.sent_pose = self.pose  # what the others last heard of us
        self.pose = (obs.x, obs.y)
        self.node.set_pose(obs.x, obs.y, self.t)
        if obs.revealed:
            self.belief.merge(obs.revealed)
        ranges = np.frombuffer(obs.ranges, dtype="<f4")
        self.last_ranges = ranges
        if self.strategy.senses:
            self.belief.observe(obs.x, obs.y, ranges, obs.range_max, self.t, self.me)
            self.feel_bump()
        self.node.hear_all(inbox)
        waypoint, status = self.strategy.decide()
        self.node.set_flag(status if status in ("trapped", "infeasible") else None)
        outbox = [self.node.packet_bytes(self.k, obs.x, obs.y, self.strategy.plan_to_tell())]
        self.last_waypoint = waypoint
        x, y = waypoint
        cmd = Command(k=obs.k, agent=self.me, x=x, y=y, frames_sent=len(outbox), status=status)
        return cmd, outbox

    def feel_bump(self) -> None:
        """Commanded to move and did not: the cell the move would have entered is occupied,
        whatever the scan says (a corner the lidar's samples slip past)."""
        wp = self.last_waypoint
        if wp is None or distance(self.sent_pose, self.pose) > 1e-4 or distance(self.pose, wp) < 1e-3:
            return
        here = self.belief.grid.cell_of(*self.pose)
        first_t, bumped = None, []
        for t, row, col in supercover(self.belief.grid, self.pose, wp):
            if (row, col) == here or (first_t is not None and t > first_t + 1e-9):
                if first_t is not None:
                    break
                continue
            first_t = t
            bumped.append((row, col))
        occ = self.belief.grid.occupied
        self.belief.merge(
            [
                (r, c, True, self.t, self.me)
                for r, c in bumped
                if self.belief.grid.in_bounds(r, c) and not occ[r, c]
            ]
        )
