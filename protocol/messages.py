"""Messages on the bus. Each is a msgpack map with a type tag `type` and schema version `v`.

Field names are short and stable: they are the wire format that PROTOCOL.md documents.
Positions are metres in the map frame, times seconds (REP-103).
"""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field

from protocol.results import TrialResult

SCHEMA_VERSION = 1

AgentStatus = Literal["active", "arrived", "infeasible", "trapped"]

# One change record: row, col, occupied, observation time (s), observer (agent id, -1 base,
# -2 the world itself for revealed truth).
CellRecord = tuple[int, int, bool, float, int]


class Message(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    TYPE: ClassVar[str] = ""


class AgentPose(Message):
    TYPE: ClassVar[str] = "pose"
    agent: int = Field(ge=0)
    x: float
    y: float


FaultKind = Literal[
    "door-close",
    "door-open",
    "obstacle",
    "link-loss",
    "jam",
    "partition",
    "radio-off",
    "radio-on",
    "radio-clear",
    "agent-kill",
    "agent-freeze",
    "router-restart",
]


class Fault(Message):
    """An injected fault (`relink inject`, on ctl/fault). The world stamps it with the tick it
    applies from (`k`) and hands it on in that Tick, so the radio applies it in step; map faults
    change the true map, agent faults are acted on by the agent process itself."""

    TYPE: ClassVar[str] = "fault"
    kind: FaultKind
    door: str | None = None
    rect: tuple[float, float, float, float] | None = None  # obstacle x, y, w, h (m)
    p: float | None = Field(None, ge=0.0, le=1.0)  # link-loss probability
    zone: tuple[float, float, Annotated[float, Field(gt=0)]] | None = None  # jam centre x, y, radius
    sides: list[list[int]] | None = None  # partition: node ids on each side
    agent: int | None = Field(None, ge=-1)
    seconds: float | None = Field(None, gt=0)  # agent-freeze duration
    k: int | None = Field(None, ge=0)


class Tick(Message):
    """Start of tick k: true poses, the true map's version, how many frames each node (the
    base as -1) sent during tick k-1, so the radio knows when it holds them all, and the
    injected faults that apply from tick k (agents act on their own agent-kill/freeze here)."""

    TYPE: ClassVar[str] = "tick"
    k: int = Field(ge=0)
    t: float = Field(ge=0)
    poses: list[AgentPose]
    map_version: int = Field(ge=0)
    frames_sent: dict[int, Annotated[int, Field(ge=0)]] = {}
    faults: list[Fault] = []
    over: bool = False  # the trial has ended (the result follows on sim/end): nodes exit


class Observation(Message):
    """What agent `agent` senses at tick k: its true pose (localisation is assumed) and a
    lidar scan as float32 little-endian ranges (inf = no return), beam i at angle
    angle_min + i * angle_increment. `revealed` carries true map changes for the Full
    baseline only (the truth reaches Full agents as data, never by import)."""

    TYPE: ClassVar[str] = "obs"
    k: int = Field(ge=0)
    agent: int = Field(ge=0)
    x: float
    y: float
    theta: float = 0.0
    angle_min: float
    angle_increment: float
    range_max: float = Field(gt=0)
    ranges: bytes
    revealed: list[CellRecord] | None = None


class Command(Message):
    """A node's answer for tick k: where to move, how many frames it sent, its status. The
    base station (agent -1) answers too, so the world knows its frames are out; it never moves."""

    TYPE: ClassVar[str] = "cmd"
    k: int = Field(ge=0)
    agent: int = Field(ge=-1)
    x: float
    y: float
    frames_sent: int = Field(0, ge=0)
    status: AgentStatus = "active"


class Frame(Message):
    """A radio frame: the payload is opaque to the radio."""

    TYPE: ClassVar[str] = "frame"
    src: int = Field(ge=-1)
    seq: int = Field(ge=0)
    k: int = Field(ge=0)
    payload: bytes


class RxBatch(Message):
    """Every frame agent `agent` hears at tick k, in canonical order (src, seq)."""

    TYPE: ClassVar[str] = "rx"
    k: int = Field(ge=0)
    agent: int = Field(ge=-1)
    frames: list[Frame]


# Last known pose of an agent: agent, x, y, time (s) of the pose.
PoseEntry = tuple[int, float, float, float]


class GroupPlan(Message):
    """A group's plan, computed by its leader (the lowest id in the group) and relayed to the
    members. `digest` names the information it was computed from; `routes` holds each
    member's legs (x, y, target): interceptions of agent `target` first, the chain goal
    last with target -1; `goals` is every agent's chain goal under this plan (predictions
    included) and `order` the chain order from the base."""

    TYPE: ClassVar[str] = "plan"
    leader: int = Field(ge=0)
    k: int = Field(ge=0)
    digest: str
    ok: bool
    reason: str | None = None
    routes: dict[int, list[tuple[float, float, int]]] = {}
    goals: dict[int, tuple[float, float]] = {}
    order: list[int] = []


class Packet(Message):
    """What a node says on the radio each tick: its pose; the change records its listeners
    may lack, and per observer the time they start after (a listener holding less of that
    observer has a gap before them); its team knowledge (last known pose of every agent, the
    records each agent is known to hold as a version vector observer -> the time up to which
    it holds every record, flags such as trapped or infeasible, when an agent was last looked
    for and not found, when one was last found silent where it had to be heard: its radio
    taken for dead until it is heard again); and its group's plan."""

    TYPE: ClassVar[str] = "pkt"
    src: int = Field(ge=-1)
    k: int = Field(ge=0)
    x: float
    y: float
    records: list[CellRecord] = []
    since: dict[int, float] = {}  # observer -> the time its records here start after (-1: all)
    digest: str = ""
    team: list[PoseEntry] = []
    held: dict[int, dict[int, float]] = {}
    flags: dict[int, str] = {}
    missed: dict[int, float] = {}  # agent -> when an interception found it missing (s)
    silent: dict[int, float] = {}  # agent -> when it was not heard where it had to be heard (s)
    links: dict[int, tuple[float, list[int]]] = {}  # node -> (time, nodes it heard directly then)
    plan: GroupPlan | None = None


class MapSnapshot(Message):
    """The true occupancy grid at `version` (np.packbits of the row-major bool grid, row = y);
    published on every change and answered on query, so the radio filters on the map as it is."""

    TYPE: ClassVar[str] = "map"
    version: int = Field(ge=0)
    k: int = Field(ge=0)
    rows: int = Field(gt=0)
    cols: int = Field(gt=0)
    resolution: float = Field(gt=0)
    origin: tuple[float, float]
    occupied: bytes


class WorldState(Message):
    """The world after tick k, for monitors: poses, each agent's reported status, progress."""

    TYPE: ClassVar[str] = "state"
    k: int = Field(ge=0)
    t: float = Field(ge=0)
    max_ticks: int = Field(ge=1)
    poses: list[AgentPose]
    status: dict[int, str]
    stalled: list[int] = []  # agents whose command missed this tick's deadline
    dead: list[int] = []
    map_version: int = Field(ge=0)
    distance_m: float = Field(ge=0)
    groups: int = Field(ge=0)
    outcome: str | None = None


class TrialEnd(Message):
    """The trial is over: the world's result (DESIGN section 8). Every node exits on it."""

    TYPE: ClassVar[str] = "end"
    result: TrialResult
    reason: str = ""


class LinkGraph(Message):
    """What the radio did in tick k: the directed links that carried frames, and counters
    per directed link "src>dst" (cumulative: sent, delivered, and drops by reason)."""

    TYPE: ClassVar[str] = "links"
    k: int = Field(ge=0)
    edges: list[tuple[int, int]]
    latency_ms: float = Field(0.0, ge=0)  # wall time from holding all frames to the batches out
    counters: dict[str, dict[str, int]] = {}


class Telemetry(Message):
    """An agent's tap for monitors (never read by another agent): mode, waypoint, status."""

    TYPE: ClassVar[str] = "telemetry"
    k: int = Field(ge=0)
    agent: int = Field(ge=0)
    x: float
    y: float
    waypoint: tuple[float, float]
    status: AgentStatus
    mode: str = ""
    step_ms: float = Field(0.0, ge=0)


class Heartbeat(Message):
    """A node is alive and its main loop is turning: sent every half second from a thread of
    its own, so a process that is stopped (SIGSTOP) falls silent and one whose main loop is
    stuck says for how long (`busy_s`). Liveliness alone sees neither."""

    TYPE: ClassVar[str] = "beat"
    node: int = Field(ge=-1)
    k: int = Field(ge=-1)  # the last tick it stepped (-1: none yet)
    busy_s: float = Field(0.0, ge=0)  # since its main loop last came round


class Resync(Message):
    """The bus was down (every router gone) and is back: the world held the clock at tick k
    and every node has its token up again. Samples sent during the outage may be lost, so each
    node says again what it sent since its last step (frames, command; the radio its last
    delivery); the receivers drop what they already hold, so nothing counts twice."""

    TYPE: ClassVar[str] = "resync"
    k: int = Field(ge=0)


class Stop(Message):
    """The operator ends the trial now (on ctl/stop); the result says why."""

    TYPE: ClassVar[str] = "stop"
    reason: str = Field("stopped by operator", max_length=200)


MESSAGE_TYPES: dict[str, type[Message]] = {
    m.TYPE: m
    for m in (
        AgentPose,
        Tick,
        Observation,
        Command,
        Frame,
        RxBatch,
        Packet,
        GroupPlan,
        Fault,
        MapSnapshot,
        WorldState,
        TrialEnd,
        LinkGraph,
        Telemetry,
        Heartbeat,
        Resync,
        Stop,
    )
}
