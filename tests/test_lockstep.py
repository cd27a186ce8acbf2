"""The lockstep core (protocol.lockstep) that the in-process runner and the node shells both
drive, and the World's record of the events it hands on."""

from __future__ import annotations

import numpy as np
import pytest

from protocol.comms import BASE
from protocol.config import RunConfig
from protocol.grid import OccupancyGrid
from protocol.lockstep import (
    AgentBack,
    AgentLost,
    NodeSide,
    RadioRestart,
    RadioSide,
    WorldSide,
    frames_of,
)
from protocol.messages import AgentPose, Command, Fault, Observation, RxBatch, Tick
from radio.model import Radio
from world_sim.scenario import Scenario
from world_sim.world import World
from world_sim.worldmap import Door, WorldMap

OPEN = OccupancyGrid(np.zeros((100, 100), dtype=bool), 0.5, (0.0, 0.0))
BASE_AT = (1.0, 25.0)


def tick(k: int, n: int = 3, **update) -> Tick:
    poses = [AgentPose(agent=i, x=5.0 + 10.0 * i, y=25.0) for i in range(n)]
    return Tick(k=k, t=0.2 * k, poses=poses, map_version=0).model_copy(update=update)


def cmd(k: int, agent: int, frames_sent: int = 1) -> Command:
    return Command(k=k, agent=agent, x=1.0, y=1.0, frames_sent=frames_sent)


def obs(k: int, agent: int = 0) -> Observation:
    return Observation(
        k=k, agent=agent, x=1.0, y=1.0, angle_min=0.0, angle_increment=0.1, range_max=5.0, ranges=b""
    )


def test_an_outbox_is_numbered_in_the_order_said():
    frames = frames_of(BASE, 7, [b"a", b"b", b"c"])
    assert [(f.src, f.seq, f.k, f.payload) for f in frames] == [
        (BASE, 0, 7, b"a"),
        (BASE, 1, 7, b"b"),
        (BASE, 2, 7, b"c"),
    ]
    assert frames_of(2, 7, []) == []


# -- the world's side ------------------------------------------------------------------------
def test_the_world_waits_for_every_agent_not_lost_and_the_base():
    side = WorldSide(3)
    side.open(4)
    assert side.waiting == {BASE, 0, 1, 2}
    assert side.take(cmd(4, 1)) and side.take(cmd(4, BASE))
    assert not side.take(cmd(3, 0))  # of another tick
    assert not side.take(cmd(4, 7))  # of no node of the run
    side.lose(2)
    assert not side.take(cmd(4, 2))  # lost: not waited for, its command moves nobody
    assert side.waiting == {0}
    assert list(side.moves()) == [1]  # the base's command moves nobody
    side.open(5)
    assert side.waiting == {BASE, 0, 1}


def test_the_next_tick_carries_the_bases_frames_and_the_faults_stamped_with_it():
    side = WorldSide(2)
    side.open(0)
    side.take(cmd(0, 0, frames_sent=1))
    side.take(cmd(0, BASE, frames_sent=2))
    side.fault(Fault(kind="link-loss", p=0.5))
    stepped = tick(1, n=2, frames_sent={0: 1})  # as World.step makes it: agents only
    nxt = side.next_tick(stepped)
    assert nxt.frames_sent == {0: 1, BASE: 2}
    assert nxt.faults == [Fault(kind="link-loss", p=0.5, k=1)]
    side.open(1)
    assert side.next_tick(tick(2, n=2)).model_dump(include={"frames_sent", "faults"}) == {
        "frames_sent": {BASE: 0},  # a silent base: the radio waits for none of its frames
        "faults": [],  # each fault goes out once
    }


def test_a_lost_agent_goes_radio_off_in_the_next_tick_and_back_radio_on():
    side = WorldSide(3)
    assert side.lose(1, hung=True) == [AgentLost(1, hung=True), Fault(kind="radio-off", agent=1)]
    assert side.lose(1) == [] and side.lose(BASE) == [] and side.lose(9) == []
    assert side.back(0) == []
    assert [f.kind for f in side.next_tick(tick(1)).faults] == ["radio-off"]
    assert side.back(1) == [AgentBack(1), Fault(kind="radio-on", agent=1)]
    assert side.next_tick(tick(2)).faults == [Fault(kind="radio-on", agent=1, k=2)]
    assert side.lost == set()


# -- the radio's side ------------------------------------------------------------------------
def test_the_radio_holds_a_tick_until_every_announced_frame_is_in():
    side = RadioSide(Radio(30.0), BASE_AT)
    side.take_tick(tick(0))
    assert side.complete(side.pending)
    side.deliver(OPEN)
    side.take_tick(tick(1, frames_sent={0: 1, 1: 1, BASE: 1}))
    for frame in frames_of(0, 0, [b"x"]) + frames_of(1, 0, [b"y"]):
        assert side.take_frame(frame) is None
    assert not side.complete(side.pending)  # the base's frame is announced too
    assert side.take_frame(frames_of(1, 0, [b"y"])[0]) == "duplicate"
    assert side.take_frame(frames_of(BASE, 0, [b"z"])[0]) is None
    assert side.complete(side.pending)
    batches, links = side.deliver(OPEN)
    heard = {rx.agent: [f.src for f in rx.frames] for rx in batches}
    assert heard == {BASE: [0, 1], 0: [BASE, 1], 1: [BASE, 0], 2: [BASE, 0, 1]}
    assert all(rx.k == 1 for rx in batches) and links.k == 1
    assert side.take_frame(frames_of(2, 0, [b"late"])[0]) == "stale"
    assert side.take_tick(tick(1)) == "stale"


def test_ticks_wait_in_order_and_a_restarted_radio_waits_for_no_earlier_frames():
    side = RadioSide(Radio(30.0), BASE_AT)
    for k in (5, 4, 6):
        assert side.take_tick(tick(k, frames_sent={0: 1})) is None
    assert side.take_tick(tick(6)) == "duplicate"
    assert [t.k for t in side.ticks] == [4, 5, 6]
    assert side.complete(side.pending)  # joined at tick 4: those frames went to its predecessor
    side.deliver(OPEN)
    assert not side.complete(side.pending)


def test_a_ticks_faults_apply_before_its_frames_are_judged():
    side = RadioSide(Radio(30.0), BASE_AT)
    side.take_tick(tick(0))
    side.deliver(OPEN)
    side.take_tick(tick(1, frames_sent={0: 1}, faults=[Fault(kind="radio-off", agent=0, k=1)]))
    side.take_frame(frames_of(0, 0, [b"x"])[0])
    batches, _ = side.deliver(OPEN)
    assert all(rx.frames == [] for rx in batches)


# -- a node's side ---------------------------------------------------------------------------
def test_an_agent_steps_on_its_newest_whole_tick_and_drops_the_older():
    side = NodeSide(0, observes=True)
    side.take_rx(RxBatch(k=1, agent=0, frames=[]))
    assert side.due() is None  # no Observation of tick 1 yet
    side.take_obs(obs(1))
    side.take_obs(obs(2))
    side.take_rx(RxBatch(k=2, agent=0, frames=[]))
    side.take_obs(obs(3))
    got, rx = side.due()
    assert (got.k, rx.k, side.last_k) == (2, 2, 2)
    assert list(side.obs) == [3] and side.rx == {}
    assert side.take_obs(obs(2)) == "stale"
    assert side.take_obs(obs(4, agent=1)) == "not-mine"
    assert side.take_rx(RxBatch(k=4, agent=BASE, frames=[])) == "not-mine"


def test_the_base_steps_on_its_rx_batch_alone():
    side = NodeSide(BASE, observes=False)
    side.take_rx(RxBatch(k=0, agent=BASE, frames=[]))
    assert side.due() == (None, RxBatch(k=0, agent=BASE, frames=[]))


def test_a_node_suffers_the_faults_aimed_at_it_once():
    side = NodeSide(1, observes=True)
    faults = [Fault(kind="agent-freeze", agent=1, seconds=1.0, k=3), Fault(kind="agent-kill", agent=2, k=3)]
    assert side.heard(tick(3, faults=faults)) == faults[:1]
    assert side.heard(tick(3, faults=faults)) == []  # said again (a radio restarted)


# -- what the World records ------------------------------------------------------------------
@pytest.fixture
def world() -> World:
    occ = np.zeros((40, 40), dtype=bool)
    occ[:, 20:22] = True
    occ[10:18, 20:22] = False
    plan = WorldMap("w", OccupancyGrid(occ, 0.5), (Door("d", (10.0, 5.0, 1.0, 4.0), True),), (2, 2), (18, 18))
    w = World(Scenario(plan, (), ((3.0, 3.0), (4.0, 4.0)), 0), RunConfig())
    w.reset()
    return w


def test_the_world_records_each_event_as_the_result_lists_it(world):
    events = [
        Fault(kind="door-close", door="d"),
        Fault(kind="obstacle", rect=(4.0, 4.0, 1.0, 1.0)),
        Fault(kind="agent-freeze", agent=1, seconds=5.0),
        Fault(kind="partition", sides=[[0], [1, -1]]),
        AgentLost(0),
        AgentLost(1, hung=True),
        AgentBack(1),
        RadioRestart(3),
    ]
    for event in events:
        world.inject(event)
    assert [(r.kind, r.detail) for r in world.faults] == [
        ("door-close", "door=d"),
        ("obstacle", "rect=(4.0, 4.0, 1.0, 1.0)"),
        ("agent-freeze", "agent=1 seconds=5.0"),
        ("partition", "sides=[[0], [1, -1]]"),
        ("agent-dead", "agent=0"),
        ("agent-hung", "agent=1"),
        ("agent-back", "agent=1"),
        ("radio-restart", "k=3"),
    ]
    assert world.lost == {0}
    version = world.map_version
    world.step({})
    assert world.map_version == version + 1 and not world.truth.is_free(10.5, 7.0)  # the door shut


def test_a_door_the_map_lacks_is_refused_and_not_recorded(world):
    with pytest.raises(ValueError, match="unknown door"):
        world.inject(Fault(kind="door-open", door="nope"))
    assert world.faults == []
