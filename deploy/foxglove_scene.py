"""The bus as a Foxglove scene: relink's samples folded into foxglove-sdk messages (no I/O).

`Scene.take(key, payload, time_ns)` returns the (topic, message) pairs a sample makes; the
live server (deploy.foxglove_live) and the recorder (deploy.recording) publish the same pairs,
so a recording plays back in Foxglove as the live view looked. Everything is in one fixed
frame, `map` (REP-103: metres, radians, x right, y up, z up). Groups are the connected
components of the radio's links; a group is named by its lowest agent id, as its plan's
leader is, and coloured by that id. Bad payloads are counted and skipped, never fatal.

Importing this module imports foxglove-sdk: only the monitor and the recorder do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import msgpack
import numpy as np
from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CubePrimitive,
    FrameTransform,
    FrameTransforms,
    Grid,
    KeyValuePair,
    LinePrimitive,
    LinePrimitiveLineType,
    Log,
    LogLevel,
    PackedElementField,
    PackedElementFieldNumericType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneEntityDeletion,
    SceneEntityDeletionType,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector2,
    Vector3,
)
from pydantic import ValidationError

from protocol.codec import DecodeError, decode
from protocol.comms import BASE, components
from protocol.grid import OccupancyGrid
from protocol.keys import Keys
from protocol.messages import Frame, GroupPlan, LinkGraph, MapSnapshot, Telemetry, Tick, TrialEnd, WorldState
from protocol.mission import Mission
from protocol.snapshot import grid_of

FRAME = "map"
TOPICS = {
    "map": "/scene/map",  # foxglove.Grid: the true map
    "mission": "/scene/mission",  # base and goal
    "agents": "/scene/agents",  # each agent: position, heading, id, group colour
    "links": "/scene/links",  # radio links, coloured by group
    "goals": "/scene/goals",  # each group's planned goals
    "chain": "/scene/chain",  # the chain of the base's group (at the end: the result's)
    "tf": "/tf",  # map -> agent/<id>
    "log": "/log",  # faults, drops, lost agents, the result
}
SCHEMAS = {
    "map": "foxglove.Grid",
    "mission": "foxglove.SceneUpdate",
    "agents": "foxglove.SceneUpdate",
    "links": "foxglove.SceneUpdate",
    "goals": "foxglove.SceneUpdate",
    "chain": "foxglove.SceneUpdate",
    "tf": "foxglove.FrameTransforms",
    "log": "foxglove.Log",
}
# Grid cells: `occupied` (0/1) then RGBA, so the 3D panel colours walls without a colour map
GRID_FIELDS = ("occupied", "red", "green", "blue", "alpha")
FREE_RGBA, WALL_RGBA = (236, 236, 236, 255), (40, 40, 48, 255)
# tab10: distinct on the light map; group g takes PALETTE[g % 10]
PALETTE = (
    (0.12, 0.47, 0.71),
    (1.00, 0.50, 0.05),
    (0.17, 0.63, 0.17),
    (0.84, 0.15, 0.16),
    (0.58, 0.40, 0.74),
    (0.55, 0.34, 0.29),
    (0.89, 0.47, 0.76),
    (0.50, 0.50, 0.50),
    (0.74, 0.74, 0.13),
    (0.09, 0.75, 0.81),
)
LONE = (0.35, 0.35, 0.35)  # the base when no agent hears it
Z_LINK, Z_AGENT, Z_TEXT = 0.2, 0.5, 1.6


def group_rgb(group: int | None) -> tuple[float, float, float]:
    return LONE if group is None or group < 0 else PALETTE[group % len(PALETTE)]


def color(rgb: tuple[float, float, float], a: float = 1.0) -> Color:
    return Color(r=rgb[0], g=rgb[1], b=rgb[2], a=a)


def stamp(time_ns: int) -> Timestamp:
    return Timestamp(time_ns // 1_000_000_000, time_ns % 1_000_000_000)


def yaw(theta: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2))


def at(x: float, y: float, z: float = 0.0, theta: float = 0.0) -> Pose:
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=yaw(theta))


def grid_message(grid: OccupancyGrid, time_ns: int) -> Grid:
    """The map as a Grid: one cell per map cell, row-major with row = y as on the wire; the
    pose is the corner of cell (0, 0), so cell (r, c) covers the same metres as in relink."""
    occ = grid.occupied.astype(np.uint8)
    cells = np.empty(occ.shape + (len(GRID_FIELDS),), dtype=np.uint8)
    cells[..., 0] = occ
    cells[..., 1:] = np.where(occ[..., None] == 1, WALL_RGBA, FREE_RGBA)
    u8 = PackedElementFieldNumericType.Uint8
    return Grid(
        timestamp=stamp(time_ns),
        frame_id=FRAME,
        pose=at(grid.origin[0], grid.origin[1]),
        column_count=occ.shape[1],
        cell_size=Vector2(x=grid.resolution, y=grid.resolution),
        row_stride=occ.shape[1] * len(GRID_FIELDS),
        cell_stride=len(GRID_FIELDS),
        fields=[PackedElementField(name=n, offset=i, type=u8) for i, n in enumerate(GRID_FIELDS)],
        data=cells.tobytes(),
    )


def replace_all(entities: list[SceneEntity], time_ns: int) -> SceneUpdate:
    """A topic's whole scene: what is not in it any more goes."""
    gone = SceneEntityDeletion(timestamp=stamp(time_ns), type=SceneEntityDeletionType.All)
    return SceneUpdate(deletions=[gone], entities=entities)


def entity(eid: str, time_ns: int, meta: dict[str, str] | None = None, **prims) -> SceneEntity:
    kv = [KeyValuePair(key=k, value=v) for k, v in (meta or {}).items()]
    return SceneEntity(timestamp=stamp(time_ns), frame_id=FRAME, id=eid, metadata=kv, **prims)


def label(x: float, y: float, text: str, rgb=(0.0, 0.0, 0.0)) -> TextPrimitive:
    return TextPrimitive(
        pose=at(x, y, Z_TEXT),
        billboard=True,
        font_size=14.0,
        scale_invariant=True,
        color=color(rgb),
        text=text,
    )


def mission_update(mission: Mission, time_ns: int) -> SceneUpdate:
    marks = []
    for name, (x, y), rgb in (
        ("base", mission.base, (0.1, 0.1, 0.1)),
        ("goal", mission.goal, (0.8, 0.1, 0.1)),
    ):
        cube = CubePrimitive(pose=at(x, y, 0.5), size=Vector3(x=1.5, y=1.5, z=1.0), color=color(rgb))
        marks.append(
            entity(name, time_ns, {"x": f"{x:g}", "y": f"{y:g}"}, cubes=[cube], texts=[label(x, y, name)])
        )
    return replace_all(marks, time_ns)


def groups_of(nodes: list[int], edges: list[tuple[int, int]]) -> dict[int, int]:
    """Node -> group id (its component's lowest agent id); a component without agents has none."""
    adj: dict[int, set[int]] = {n: set() for n in nodes}
    for a, b in edges:
        if a in adj and b in adj:
            adj[a].add(b)
            adj[b].add(a)
    out: dict[int, int] = {}
    for comp in components(adj):
        agents = [n for n in comp if n >= 0]
        if agents:
            out.update(dict.fromkeys(comp, min(agents)))
    return out


def agents_update(
    k: int,
    poses: dict[int, tuple[float, float]],
    heading: dict[int, float],
    group: dict[int, int],
    status: dict[int, str],
    time_ns: int,
    mode: dict[int, str] | None = None,
) -> SceneUpdate:
    """Each agent: a sphere and a heading arrow in its group's colour, its id (and status
    when it is not active) above it; metadata k, group, status and mode for tools and tests."""
    out = []
    for a, (x, y) in sorted(poses.items()):
        rgb, theta, st = group_rgb(group.get(a)), heading.get(a, 0.0), status.get(a, "active")
        sphere = SpherePrimitive(pose=at(x, y, Z_AGENT), size=Vector3(x=1.2, y=1.2, z=1.2), color=color(rgb))
        arrow = ArrowPrimitive(
            pose=at(x, y, Z_AGENT, theta),
            shaft_length=1.2,
            shaft_diameter=0.25,
            head_length=0.6,
            head_diameter=0.6,
            color=color(rgb),
        )
        text = str(a) if st == "active" else f"{a} {st}"
        meta = {"k": str(k), "agent": str(a), "group": str(group.get(a, -1)), "status": st}
        meta["mode"] = (mode or {}).get(a, "")
        out.append(
            entity(f"agent/{a}", time_ns, meta, spheres=[sphere], arrows=[arrow], texts=[label(x, y, text)])
        )
    return replace_all(out, time_ns)


def links_update(
    edges: list[tuple[int, int]], where: dict[int, tuple[float, float]], group: dict[int, int], time_ns: int
) -> SceneUpdate:
    """The links that carried frames, one line list per group in the group's colour."""
    by_group: dict[int, list[Point3]] = {}
    for a, b in edges:
        if a in where and b in where:
            pts = by_group.setdefault(group.get(a, -1), [])
            pts += [Point3(x=where[n][0], y=where[n][1], z=Z_LINK) for n in (a, b)]
    lines = [
        LinePrimitive(
            type=LinePrimitiveLineType.LineList, thickness=0.3, points=pts, color=color(group_rgb(g), 0.9)
        )
        for g, pts in sorted(by_group.items())
    ]
    return replace_all([entity("links", time_ns, {"edges": str(len(edges))}, lines=lines)], time_ns)


def goals_update(plans: dict[int, GroupPlan], members: dict[int, list[int]], time_ns: int) -> SceneUpdate:
    """Each current group's plan: a cube at every goal it gives, its own members' solid, the
    goals it predicts for agents of other groups faint."""
    out = []
    for g, plan in sorted(plans.items()):
        if g not in members:
            continue
        rgb, mine = group_rgb(g), set(members[g])
        cubes, texts = [], []
        for a, (x, y) in sorted(plan.goals.items()):
            a_rgb = color(rgb, 0.85 if a in mine else 0.3)
            cubes.append(CubePrimitive(pose=at(x, y, 0.3), size=Vector3(x=0.9, y=0.9, z=0.6), color=a_rgb))
            texts.append(label(x, y, f"g{a}", rgb))
        meta = {"k": str(plan.k), "leader": str(plan.leader), "ok": str(plan.ok).lower()}
        out.append(entity(f"goals/{g}", time_ns, meta, cubes=cubes, texts=texts))
    return replace_all(out, time_ns)


def chain_update(points: list[tuple[float, float]], rgb, time_ns: int, meta: dict[str, str]) -> SceneUpdate:
    if len(points) < 2:
        return replace_all([], time_ns)
    line = LinePrimitive(
        type=LinePrimitiveLineType.LineStrip,
        thickness=0.5,
        points=[Point3(x=x, y=y, z=Z_LINK + 0.1) for x, y in points],
        color=color(rgb, 0.8),
    )
    return replace_all([entity("chain", time_ns, meta, lines=[line])], time_ns)


def log(level, message: str, time_ns: int, name: str = "relink") -> Log:
    return Log(timestamp=stamp(time_ns), level=level, message=message, name=name)


def tf_message(poses: dict[int, tuple[float, float]], heading: dict[int, float], time_ns: int):
    return FrameTransforms(
        transforms=[
            FrameTransform(
                timestamp=stamp(time_ns),
                parent_frame_id=FRAME,
                child_frame_id=f"agent/{a}",
                translation=Vector3(x=x, y=y, z=0.0),
                rotation=yaw(heading.get(a, 0.0)),
            )
            for a, (x, y) in sorted(poses.items())
        ]
    )


def _plan_in(frame: Frame) -> GroupPlan | None:
    """The plan a radio frame carries (a Packet's `plan`), validated on its own: the rest of
    the packet is the agents' business."""
    try:
        body = msgpack.unpackb(frame.payload, raw=False, strict_map_key=False)
    except Exception as exc:  # msgpack raises several unrelated types
        raise DecodeError("undecodable", type(exc).__name__) from None
    raw = body.get("plan") if isinstance(body, dict) else None
    return None if raw is None else GroupPlan.model_validate(raw)


Out = list[tuple[str, object]]


@dataclass
class Scene:
    """What the scene knows, folded from the samples seen; `take` says what to publish."""

    keys: Keys
    mission: Mission | None = None
    grid: OccupancyGrid | None = None
    map_version: int = -1
    poses: dict[int, tuple[float, float]] = field(default_factory=dict)
    heading: dict[int, float] = field(default_factory=dict)
    status: dict[int, str] = field(default_factory=dict)
    edges: list[tuple[int, int]] = field(default_factory=list)
    plans: dict[int, GroupPlan] = field(default_factory=dict)  # leader -> its newest plan
    drops: dict[str, int] = field(default_factory=dict)  # reason -> frames dropped so far
    mode: dict[int, str] = field(default_factory=dict)  # each agent's mode, from its telemetry
    lost: set[int] = field(default_factory=set)
    stalled: set[int] = field(default_factory=set)
    bad: int = 0  # samples dropped because they did not decode
    bad_keys: set[str] = field(default_factory=set)

    def take(self, key: str, payload: bytes, time_ns: int) -> Out:
        keys, node = self.keys, self.keys.node_of(key)
        try:
            if key == keys.state():
                return self._state(decode(payload, WorldState), time_ns)
            if key == keys.map():
                return self._map(decode(payload, MapSnapshot), time_ns)
            if key == keys.mission():
                self.mission = Mission.from_bytes(payload)
                return [(TOPICS["mission"], mission_update(self.mission, time_ns))]
            if key == keys.radio_links():
                return self._links(decode(payload, LinkGraph), time_ns)
            if key == keys.tick():
                return self._faults(decode(payload, Tick), time_ns)
            if node is not None and key == keys.radio_tx(node):
                plan = _plan_in(decode(payload, Frame))
                old = self.plans.get(plan.leader) if plan is not None else None
                if plan is not None and (old is None or plan.k >= old.k):
                    self.plans[plan.leader] = plan
            elif node is not None and key == keys.agent_status(node):
                tel = decode(payload, Telemetry)
                self.mode[tel.agent] = tel.mode
            elif key == keys.end():
                return self._end(decode(payload, TrialEnd), time_ns)
        except (DecodeError, ValidationError, ValueError, TypeError, KeyError) as exc:
            self.bad += 1
            if key not in self.bad_keys:  # said once a key, as the nodes log a bad source once
                self.bad_keys.add(key)
                msg = f"dropping samples on {key} that do not decode ({exc}); counted, not shown"
                return [(TOPICS["log"], log(LogLevel.Warning, msg[:200], time_ns, "monitor"))]
        return []

    def refresh(self, time_ns: int) -> Out:
        """The latched part of the scene again (map, base and goal), for viewers that came late."""
        out: Out = []
        if self.grid is not None:
            out.append((TOPICS["map"], grid_message(self.grid, time_ns)))
        if self.mission is not None:
            out.append((TOPICS["mission"], mission_update(self.mission, time_ns)))
        return out

    # -- one kind of sample each ---------------------------------------------------------
    def _map(self, snap: MapSnapshot, time_ns: int) -> Out:
        if snap.version < self.map_version:
            return []  # an older snapshot answered late
        fresh = snap.version != self.map_version
        self.grid, self.map_version = grid_of(snap), snap.version
        out: Out = [(TOPICS["map"], grid_message(self.grid, time_ns))]
        if fresh and snap.version > 0:
            out.append(
                (TOPICS["log"], log(LogLevel.Info, f"map version {snap.version} at tick {snap.k}", time_ns))
            )
        return out

    def _groups(self) -> dict[int, int]:
        return groups_of([BASE, *self.poses], self.edges)

    def _where(self) -> dict[int, tuple[float, float]]:
        where = dict(self.poses)
        if self.mission is not None:
            where[BASE] = self.mission.base
        return where

    def _state(self, s: WorldState, time_ns: int) -> Out:
        poses = {p.agent: (p.x, p.y) for p in s.poses}
        for a, (x, y) in poses.items():
            old = self.poses.get(a)
            if old is not None and (x, y) != old:  # the world's heading: the direction of the last move
                self.heading[a] = math.atan2(y - old[1], x - old[0])
        self.poses = poses
        self.status = {int(a): st for a, st in s.status.items()}
        group = self._groups()
        out: Out = [
            (
                TOPICS["agents"],
                agents_update(s.k, poses, self.heading, group, self.status, time_ns, self.mode),
            ),
            (TOPICS["tf"], tf_message(poses, self.heading, time_ns)),
            (TOPICS["links"], links_update(self.edges, self._where(), group, time_ns)),
        ]
        members: dict[int, list[int]] = {}
        for n, g in group.items():
            if n >= 0:
                members.setdefault(g, []).append(n)
        out.append((TOPICS["goals"], goals_update(self.plans, members, time_ns)))
        out.append((TOPICS["chain"], self._chain(group, time_ns)))
        for a in sorted(set(s.dead) - self.lost):
            out.append((TOPICS["log"], log(LogLevel.Error, f"tick {s.k}: agent {a} lost", time_ns)))
        self.lost |= set(s.dead)
        if set(s.stalled) != self.stalled:  # said when it changes: a loaded host stalls every tick
            who = ", ".join(map(str, sorted(s.stalled))) or "none"
            out.append((TOPICS["log"], log(LogLevel.Warning, f"tick {s.k}: stalled agents: {who}", time_ns)))
            self.stalled = set(s.stalled)
        return out

    def _chain(self, group: dict[int, int], time_ns: int) -> SceneUpdate:
        """The chain the base's group plans: base, then each relay's goal in chain order."""
        g = group.get(BASE)
        plan = self.plans.get(g) if g is not None else None
        if plan is None or self.mission is None or not plan.ok:
            return replace_all([], time_ns)
        pts = [self.mission.base, *(plan.goals[a] for a in plan.order if a in plan.goals)]
        return chain_update(
            pts, group_rgb(g), time_ns, {"k": str(plan.k), "leader": str(g), "source": "plan"}
        )

    def _links(self, graph: LinkGraph, time_ns: int) -> Out:
        self.edges = [(a, b) for a, b in graph.edges]
        totals: dict[str, int] = {}
        for counts in graph.counters.values():
            for reason, n in counts.items():
                if reason not in ("sent", "delivered"):
                    totals[reason] = totals.get(reason, 0) + n
        new = {r: n - self.drops.get(r, 0) for r, n in sorted(totals.items()) if n > self.drops.get(r, 0)}
        self.drops.update(totals)
        if not new:
            return []
        what = ", ".join(f"{n} {r}" for r, n in new.items())
        return [
            (
                TOPICS["log"],
                log(LogLevel.Warning, f"tick {graph.k}: frames dropped: {what}", time_ns, "radio"),
            )
        ]

    def _faults(self, tick: Tick, time_ns: int) -> Out:
        out: Out = []
        for f in tick.faults:
            detail = " ".join(
                f"{k}={v}" for k, v in f.model_dump(exclude={"kind", "k"}, exclude_none=True).items()
            )
            out.append(
                (
                    TOPICS["log"],
                    log(
                        LogLevel.Warning, f"tick {tick.k}: fault {f.kind} {detail}".strip(), time_ns, "fault"
                    ),
                )
            )
        return out

    def _end(self, end: TrialEnd, time_ns: int) -> Out:
        r = end.result
        mission = "-" if r.mission_time_s is None else f"{r.mission_time_s:.1f} s"
        msg = f"trial over: {r.status}, mission time {mission}, distance {r.distance_m:.0f} m"
        out: Out = [
            (TOPICS["log"], log(LogLevel.Info, msg + (f" ({end.reason})" if end.reason else ""), time_ns))
        ]
        if self.mission is not None and r.chain:
            pts = [self.mission.base, *((c.x, c.y) for c in r.chain)]
            chain = chain_update(pts, group_rgb(self._groups().get(BASE)), time_ns, {"source": "result"})
            out.append((TOPICS["chain"], chain))
        return out
