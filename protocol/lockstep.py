"""The lockstep tick of DESIGN section 3, written once and without I/O (the h11 style): each
side is fed what reached it and says what to do next. The in-process runner and the world
and radio processes drive the same `frames_of`, `WorldSide` and `RadioSide`, so the two runs
cannot choreograph a tick differently; an agent or base process adds `NodeSide`, which in one
process, where every input of a tick is at hand when it steps, has nothing to decide.

- `frames_of`: a node's outbox of tick k as numbered radio frames;
- `WorldSide`: whose Command the world waits for in tick k, and what Tick k+1 carries beyond
  the World core's own (the base's frame count, the faults taken during tick k);
- `RadioSide`: the frames and Ticks the radio holds, when a Tick's frames are all in, and
  the delivery itself (the Tick's faults, the poses with the base's, `Radio.step`);
- `NodeSide`: an agent's or the base's Observations and RxBatches, and the tick it steps next.

Timing (deadlines, patience, heartbeats) stays in the shells: a core here never reads a clock.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import ClassVar, Protocol

from protocol.comms import BASE
from protocol.grid import OccupancyGrid
from protocol.messages import Command, Fault, Frame, LinkGraph, Observation, RxBatch, Tick


def frames_of(src: int, k: int, outbox: Sequence[bytes]) -> list[Frame]:
    """Node `src`'s outbox of tick k as frames, numbered in the order said: (src, seq) names a
    frame, so the radio drops a duplicate and orders every inbox by it."""
    return [Frame(src=src, seq=seq, k=k, payload=payload) for seq, payload in enumerate(outbox)]


# -- what the world records besides injected faults ------------------------------------------
@dataclass(frozen=True)
class AgentLost:
    """An agent the world stops waiting for: its process is gone, or `hung` (silent or stuck)."""

    agent: int
    hung: bool = False

    @property
    def kind(self) -> str:
        return "agent-hung" if self.hung else "agent-dead"

    @property
    def detail(self) -> str:
        return f"agent={self.agent}"


@dataclass(frozen=True)
class AgentBack:
    """A lost agent that answers again (the same process resumed, or a new one that rejoined)."""

    agent: int
    kind: ClassVar[str] = "agent-back"

    @property
    def detail(self) -> str:
        return f"agent={self.agent}"


@dataclass(frozen=True)
class RadioRestart:
    """A radio process came back while the world held the clock at tick k."""

    k: int
    kind: ClassVar[str] = "radio-restart"

    @property
    def detail(self) -> str:
        return f"k={self.k}"


@dataclass(frozen=True)
class BusBack:
    """The bus came back (a router restarted) while the world held the clock at tick k."""

    k: int
    kind: ClassVar[str] = "bus-back"

    @property
    def detail(self) -> str:
        return f"k={self.k}"


WorldEvent = Fault | AgentLost | AgentBack | RadioRestart | BusBack  # what World.inject records


# -- the world's side ------------------------------------------------------------------------
class WorldSide:
    """Whose Command the world waits for in tick k (every agent not lost, and the base), and
    the part of Tick k+1 the World core cannot know: the base never moves, so its frame count
    comes from here, and faults reach the radio and the agents stamped into the next Tick."""

    def __init__(self, n_agents: int) -> None:
        self.agents = range(n_agents)
        self.lost: set[int] = set()  # agents not waited for: gone, or hung
        self.faults: list[Fault] = []  # taken during this tick, for the next Tick
        self.k = -1
        self.commands: dict[int, Command] = {}

    def open(self, k: int) -> None:
        """Collect the Commands of tick k."""
        self.k, self.commands = k, {}

    @property
    def waiting(self) -> set[int]:
        return {BASE, *self.agents} - self.lost - set(self.commands)

    def take(self, cmd: Command) -> bool:
        """Hold a Command of tick k from a node waited for; False when it is not one."""
        if cmd.k != self.k or cmd.agent in self.lost or cmd.agent not in (BASE, *self.agents):
            return False
        self.commands[cmd.agent] = cmd
        return True

    def moves(self) -> dict[int, Command]:
        """The agents' Commands of tick k, for `World.step` (the base's moves nobody)."""
        return {i: cmd for i, cmd in sorted(self.commands.items()) if i != BASE}

    def fault(self, fault: Fault) -> None:
        """A fault the world has taken: the radio applies it, and the agent it names acts on
        it, from the next Tick on."""
        self.faults.append(fault)

    def lose(self, agent: int, hung: bool = False) -> list[WorldEvent]:
        """Stop waiting for an agent; its radio goes off from the next Tick. Returns what the
        World records (nothing when it is lost already or is no agent)."""
        if agent not in self.agents or agent in self.lost:
            return []
        self.lost.add(agent)
        off = Fault(kind="radio-off", agent=agent)
        self.fault(off)
        return [AgentLost(agent, hung), off]

    def back(self, agent: int) -> list[WorldEvent]:
        """Wait for a lost agent again; its radio comes on from the next Tick."""
        if agent not in self.lost:
            return []
        self.lost.discard(agent)
        on = Fault(kind="radio-on", agent=agent)
        self.fault(on)
        return [AgentBack(agent), on]

    def next_tick(self, tick: Tick) -> Tick:
        """Tick k+1 as `World.step` made it, with the base's frames of tick k (0 when it was
        silent: the radio then waits for none) and the faults taken, stamped with k+1."""
        base = self.commands.get(BASE)
        sent = {**tick.frames_sent, BASE: base.frames_sent if base is not None else 0}
        faults = [f.model_copy(update={"k": tick.k}) for f in self.faults]
        self.faults = []
        return tick.model_copy(update={"frames_sent": sent, "faults": faults})


# -- the radio's side ------------------------------------------------------------------------
class Air(Protocol):
    """What the radio side needs of the radio core (radio.model.Radio)."""

    def apply(self, fault: Fault) -> bool: ...

    def step(
        self,
        k: int,
        frames: Iterable[Frame],
        positions: Mapping[int, tuple[float, float]],
        grid: OccupancyGrid,
    ) -> tuple[dict[int, list[Frame]], LinkGraph]: ...


class RadioSide:
    """The frames of every tick as they come, the Ticks in order of k, and the delivery of
    the next Tick once it holds every frame that Tick announces: frames sent during k-1,
    judged on the poses of tick k (the base's added: it is no pose of the World's)."""

    def __init__(self, radio: Air, base: tuple[float, float]) -> None:
        self.radio = radio
        self.base = base
        self.frames: dict[int, list[Frame]] = defaultdict(list)  # by the tick they were sent in
        self.ticks: list[Tick] = []  # to deliver, in order of k
        self.delivered = -1  # the last tick delivered

    def take_frame(self, frame: Frame) -> str | None:
        """Hold a frame; or the reason it is dropped (its tick is delivered, or it is held)."""
        if frame.k < self.delivered:
            return "stale"
        if any(f.seq == frame.seq and f.src == frame.src for f in self.frames.get(frame.k, ())):
            return "duplicate"
        self.frames[frame.k].append(frame)
        return None

    def take_tick(self, tick: Tick) -> str | None:
        """Queue a Tick; or the reason it is dropped (delivered already, or queued)."""
        if tick.k <= self.delivered:
            return "stale"
        if any(t.k == tick.k for t in self.ticks):
            return "duplicate"
        self.ticks = sorted([*self.ticks, tick], key=lambda t: t.k)
        return None

    @property
    def pending(self) -> Tick | None:
        """The next Tick to deliver."""
        return self.ticks[0] if self.ticks else None

    def complete(self, tick: Tick) -> bool:
        """Every frame of tick k-1 that `tick.frames_sent` announces is held; or the radio
        started mid-trial, and the frames before went to its predecessor."""
        if self.delivered < 0 and tick.k > 0:
            return True
        have = Counter(f.src for f in self.frames.get(tick.k - 1, ()))
        return all(have[src] >= n for src, n in tick.frames_sent.items())

    def deliver(self, grid: OccupancyGrid) -> tuple[list[RxBatch], LinkGraph]:
        """Deliver the pending Tick on `grid`, the true map of its version: apply its faults,
        then step the radio; one RxBatch per node (empty ones too) and the link graph."""
        tick = self.ticks.pop(0)
        self.delivered = tick.k
        for fault in tick.faults:
            self.radio.apply(fault)
        positions = {p.agent: (p.x, p.y) for p in tick.poses}
        positions[BASE] = self.base
        frames = self.frames.pop(tick.k - 1, [])
        for old in [k for k in self.frames if k < tick.k - 1]:
            del self.frames[old]
        inboxes, links = self.radio.step(tick.k, frames, positions, grid)
        return [RxBatch(k=tick.k, agent=node, frames=inbox) for node, inbox in inboxes.items()], links


# -- an agent's or the base's side -----------------------------------------------------------
class NodeSide:
    """What node `me` holds of each tick, and which tick it steps next: the newest it holds
    whole (an agent needs its Observation and its RxBatch, the base its RxBatch alone); after
    a stall only the newest matters, older ones are past."""

    def __init__(self, me: int, observes: bool) -> None:
        self.me = me
        self.observes = observes
        self.obs: dict[int, Observation] = {}
        self.rx: dict[int, RxBatch] = {}
        self.last_k = -1  # the last tick stepped
        self.tick_k = -1  # the newest Tick heard

    def _refuse(self, node: int, k: int) -> str | None:
        """For another node, or of a tick already stepped (a duplicate, or late)."""
        return "not-mine" if node != self.me else "stale" if k <= self.last_k else None

    def take_obs(self, obs: Observation) -> str | None:
        """Hold an Observation; or the reason it is dropped."""
        why = self._refuse(obs.agent, obs.k)
        if why is None:
            self.obs[obs.k] = obs
        return why

    def take_rx(self, rx: RxBatch) -> str | None:
        """Hold an RxBatch; or the reason it is dropped."""
        why = self._refuse(rx.agent, rx.k)
        if why is None:
            self.rx[rx.k] = rx
        return why

    def heard(self, tick: Tick) -> list[Fault]:
        """The faults aimed at this node in a Tick heard for the first time; none in a Tick
        said again (a radio restarted), whose faults it has suffered already."""
        if tick.k <= self.tick_k:
            return []
        self.tick_k = tick.k
        return [f for f in tick.faults if f.agent == self.me]

    def due(self) -> tuple[Observation | None, RxBatch] | None:
        """The next step's inputs (no Observation for a node that takes none), taken out with
        everything older; None while no tick is held whole."""
        whole = [k for k in self.rx if not self.observes or k in self.obs]
        if not whole:
            return None
        k = max(whole)
        self.last_k = k
        rx, obs = self.rx.pop(k), self.obs.pop(k, None)
        for old in [j for j in self.obs if j < k]:
            del self.obs[old]
        for old in [j for j in self.rx if j < k]:
            del self.rx[old]
        return obs, rx
