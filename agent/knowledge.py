"""What a node knows and says: its belief and its team knowledge, merged from every packet
heard and told in every packet sent. Agents and the base station share this one core.

Team knowledge: every agent's last known pose and its time, the records each agent is
known to hold (a version vector: observer -> newest record time), each agent's flag
(trapped, infeasible) as fresh as its pose, and when an agent was looked for and missed.
All of it merges by "newer wins", so the order in which packets arrive does not matter.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from agent.belief import Belief
from agent.memo import Recent
from protocol.codec import DecodeError, decode, encode_body
from protocol.drops import Drops
from protocol.messages import GroupPlan, Packet, PoseEntry, RxBatch
from protocol.mission import Mission

_KEPT = 256  # entries each per-process memo below keeps, the least recently used dropped first
_DECODED: Recent = Recent(_KEPT)  # payload -> Packet
_PLAN_BODIES: Recent = Recent(_KEPT)  # id(plan) -> (plan, its body)


def _kept(memo: Recent, key, make: Callable):
    hit = memo.get(key)
    if hit is None:
        hit = memo[key] = make()
    return hit


def decode_packet(payload: bytes) -> Packet:
    """`decode(payload, Packet)`, once per payload in a process: the nodes of the in-process
    run hear the same bytes from a sender, and one decode serves them all (a Packet is frozen,
    and no node changes what it holds). Bad payloads raise each time, for each to count."""
    return _kept(_DECODED, payload, lambda: decode(payload, Packet))


def _plan_body(plan: GroupPlan) -> dict:
    """`plan.model_dump()`, once per plan: a plan is told tick after tick unchanged (a GroupPlan
    is frozen, and the entry holds the plan, so no other object takes its id while kept)."""
    return _kept(_PLAN_BODIES, id(plan), lambda: (plan, plan.model_dump(mode="python")))[1]


class Pose(NamedTuple):
    """Where an agent was last known to be, and when (s)."""

    x: float
    y: float
    t: float


class NodeState:
    def __init__(self, me: int, mission: Mission) -> None:
        self.me = me
        self.mission = mission
        self.belief = Belief(mission.prior, watch=self.door_cells())
        n = mission.n_agents
        self.poses: dict[int, Pose] = {
            i: Pose(float(p[0]), float(p[1]), 0.0) for i, p in enumerate(mission.start)
        }
        self.held: dict[int, dict[int, float]] = {i: {} for i in range(-1, n)}
        self.flags: dict[int, str] = {}
        self.missed: dict[int, float] = {}
        self.silent: dict[int, float] = {}  # when an agent was found silent where it had to be heard
        self.heard: set[int] = set()  # agents something was heard of since the start
        self.neighbours: set[int] = set()  # nodes heard directly during the last tick
        self.plans: dict[int, GroupPlan] = {}  # newest plan heard from each leader
        self.links: dict[int, tuple[float, list[int]]] = {}  # node -> (time, its direct neighbours)
        self.drops = Drops(f"node {me}")  # bad packets, per sender and reason

    def set_pose(self, x: float, y: float, t: float) -> None:
        if self.me >= 0:
            self.poses[self.me] = Pose(float(x), float(y), float(t))

    def set_flag(self, status: str | None) -> None:
        if status is None:
            self.flags.pop(self.me, None)
        else:
            self.flags[self.me] = status

    def hear_all(self, inbox: RxBatch) -> list[Packet]:
        self.neighbours = set()
        heard = []
        for frame in inbox.frames:
            try:
                pkt = decode_packet(frame.payload)
            except DecodeError as exc:
                self.drops.add(f"node {frame.src}", exc.reason)
                continue
            if pkt.src == self.me or not (-1 <= pkt.src < self.mission.n_agents):
                self.drops.add(f"node {frame.src}", "bad-source")
                continue
            self.neighbours.add(pkt.src)
            self.hear(pkt)
            heard.append(pkt)
        return heard

    def hear(self, pkt: Packet) -> None:
        n = self.mission.n_agents
        if pkt.records:
            self.belief.merge(pkt.records, pkt.since, pkt.held.get(pkt.src, {}))
        for agent, x, y, t in pkt.team:
            if agent == self.me or not 0 <= agent < n:
                continue
            if t > self.poses[agent].t or (agent not in self.heard and t >= self.poses[agent].t):
                self.heard.add(agent)
                self.poses[agent] = Pose(x, y, t)
                if agent in pkt.flags:
                    self.flags[agent] = pkt.flags[agent]
                else:
                    self.flags.pop(agent, None)
        for agent, vv in pkt.held.items():
            if agent == self.me or agent not in self.held:
                continue
            mine = self.held[agent]
            for o, t in vv.items():
                if t > mine.get(o, -1.0):
                    mine[o] = t
        for node, (t, nbrs) in pkt.links.items():
            if node != self.me and -1 <= node < n and t > self.links.get(node, (-1.0, []))[0]:
                self.links[node] = (t, list(nbrs))
        for mine, theirs in ((self.missed, pkt.missed), (self.silent, pkt.silent)):
            for agent, t in theirs.items():
                if 0 <= agent < n and t > mine.get(agent, -1.0):
                    mine[agent] = t
        if pkt.plan is not None:
            old = self.plans.get(pkt.plan.leader)
            if old is None or pkt.plan.k > old.k:
                self.plans[pkt.plan.leader] = pkt.plan

    def team_entries(self) -> list[PoseEntry]:
        return [(a, x, y, t) for a, (x, y, t) in sorted(self.poses.items())]

    def packet(self, k: int, x: float, y: float, plan: GroupPlan | None = None) -> Packet:
        """This tick's packet: records that any neighbour may lack, and all team knowledge."""
        return Packet(**self._packet_fields(k, x, y), plan=plan)

    def packet_bytes(self, k: int, x: float, y: float, plan: GroupPlan | None = None) -> bytes:
        """`encode(self.packet(k, x, y, plan))`, the same bytes, at under half the cost: the
        fields are built in the form the model would give them back."""
        body = self._packet_fields(k, x, y)
        body["plan"] = None if plan is None else _plan_body(plan)
        return encode_body(Packet, body)

    def _packet_fields(self, k: int, x: float, y: float) -> dict:
        self.held[self.me] = dict(self.belief.held)
        self.links[self.me] = (k * self.mission.dt, sorted(self.neighbours))
        horizon: dict[int, float] = {}
        if self.neighbours:
            observers = set(self.belief.held)
            for o in observers:
                horizon[o] = min(self.held.get(j, {}).get(o, -1.0) for j in self.neighbours)
            records = self.belief.newer_than(horizon)
        else:
            records = []
        sent = {rec[4] for rec in records}
        since = {o: h for o, h in horizon.items() if h >= 0 and o in sent}
        return {
            "src": self.me,
            "k": k,
            "x": float(x),
            "y": float(y),
            "records": records,
            "since": since,
            "digest": self.belief.digest,
            "team": self.team_entries(),
            # the node's own dicts: the model copies what it validates, and the bytes are
            # packed before the node changes anything
            "held": {a: v for a, v in self.held.items() if v},
            "flags": self.flags,
            "missed": self.missed,
            "silent": self.silent,
            "links": self.links,
        }

    def connected(self, t: float, dt: float) -> set[int]:
        """The agents this node is connected to now, from the link reports relayed to it.

        Reports travel one hop per tick, so a node d hops away is believed connected when its
        own report is at most d ticks old: the component found is the current one, give or
        take the tick the news takes to cross it.
        """
        reach = {self.me: 0}
        frontier = [self.me]
        depth = 0
        while frontier:
            nxt = []
            for u in frontier:
                if u == self.me:
                    nbrs = self.neighbours
                else:
                    tu, nbrs = self.links.get(u, (-1.0, []))
                    if t - tu > (depth + 1) * dt + 1e-9:
                        continue
                for v in nbrs:
                    if v not in reach:
                        reach[v] = depth + 1
                        nxt.append(v)
            frontier = nxt
            depth += 1
        return {a for a in reach if a >= 0}

    def is_silent(self, agent: int) -> bool:
        """Found silent since its last news: its radio is taken for dead until it is heard."""
        return self.silent.get(agent, -1.0) > self.poses[agent].t

    def missed_since_news(self, agent: int, grace: float = 0.0) -> bool:
        """Looked for and not found since its last news (and `grace` s after it): where it
        was last known, or was predicted to be, it is not."""
        return self.missed.get(agent, -1.0) > self.poses[agent].t + grace

    def position(self, agent: int) -> tuple[float, float]:
        x, y, _ = self.poses[agent]
        return (x, y)

    def each_door_cells(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The cells of each door of the building plan, door by door."""
        if not hasattr(self, "_doors"):
            grid = self.mission.prior
            self._doors = [grid.rect_cells(*rect) for rect in self.mission.doors]
        return self._doors

    def door_cells(self) -> tuple[np.ndarray, np.ndarray]:
        doors = self.each_door_cells()
        rows = [r for r, _ in doors]
        cols = [c for _, c in doors]
        if not rows:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        return np.concatenate(rows), np.concatenate(cols)
