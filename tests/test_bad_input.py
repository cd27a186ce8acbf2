"""Bad input on the bus, driven straight into each node's handlers (no Zenoh): whatever arrives,
a handler never raises, never lets an invalid payload touch its state, and counts the drop
per source and reason, logging each pair once."""

from __future__ import annotations

import copy
import logging
import math

import msgpack
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from agent.brain import Brain
from agent.knowledge import NodeState
from agent.node import AgentNode, NodeOptions
from deploy.inproc import trial_world
from deploy.trials import generate
from protocol.codec import MAX_PAYLOAD, DecodeError, decode, encode
from protocol.comms import BASE
from protocol.config import RunConfig
from protocol.drops import Drops
from protocol.keys import Keys
from protocol.lockstep import RadioSide
from protocol.messages import (
    AgentPose,
    Command,
    Fault,
    Frame,
    Heartbeat,
    MapSnapshot,
    Observation,
    Packet,
    RxBatch,
    Tick,
)
from protocol.transport.bus import Bus, Delivery
from radio.model import Radio
from radio.node import RadioNode, RadioOptions
from world_sim.node import WorldNode, WorldOptions
from world_sim.scenario import mission_of

KEYS = Keys("default")
CONFIG = RunConfig(seed=8, strategy="pred")
SCENARIO = generate(trial_world(CONFIG), CONFIG)
MISSION = mission_of(SCENARIO, CONFIG)
N = MISSION.n_agents


class FakeBus:
    """What a node's handlers use of its Bus: decoding with counted drops, and publishing."""

    decode = Bus.decode

    def __init__(self, name: str) -> None:
        self.drops = Drops(name)
        self.published: list[tuple[str, bytes]] = []

    def publish(self, key: str, payload: bytes) -> None:
        self.published.append((key, payload))

    def fetch(self, key: str, timeout: float = 2.0) -> bytes | None:
        return None


def world_node() -> WorldNode:
    node = WorldNode(SCENARIO, CONFIG, WorldOptions())
    node.bus = FakeBus("world")
    node.world.reset()
    return node


def radio_node() -> RadioNode:
    node = RadioNode(RadioOptions())
    node.bus = FakeBus("radio")
    node.lockstep = RadioSide(Radio(MISSION.team.c_range), MISSION.base)
    return node


def agent_node(me: int = 0) -> AgentNode:
    node = AgentNode(me, NodeOptions())
    node.bus = FakeBus(f"agent {me}")
    node.brain = Brain(me, MISSION)
    node.mission = MISSION
    node.lockstep.last_k, node.first_k = 5, 0  # running since tick 0, stepped up to tick 5
    return node


# -- payloads ----------------------------------------------------------------------------
POSES = [AgentPose(agent=i, x=10.0, y=10.0) for i in range(N)]
VALID = {
    "tick": Tick(k=9, t=1.8, poses=POSES, map_version=0),
    "obs": Observation(
        k=9,
        agent=0,
        x=10.0,
        y=10.0,
        theta=0.0,
        angle_min=0.0,
        angle_increment=0.1,
        range_max=5.0,
        ranges=b"",
    ),
    "rx": RxBatch(k=9, agent=0, frames=[]),
    "cmd": Command(k=0, agent=0, x=1.0, y=1.0),
    "tx": Frame(src=0, seq=0, k=0, payload=b"x"),
    "fault": Fault(kind="link-loss", p=0.5),
    "beat": Heartbeat(node=0, k=3, busy_s=0.1),
    "map": MapSnapshot(version=3, k=0, rows=1, cols=1, resolution=1.0, origin=(0.0, 0.0), occupied=b"\x00"),
}


def _body(msg) -> dict:
    return msgpack.unpackb(encode(msg), raw=False, strict_map_key=False)


def _mutate(body: dict, data) -> dict:
    """A valid body made invalid: a field dropped, replaced by a wrong or non-finite value, an
    extra field, a wrong type tag or schema version."""
    body = copy.deepcopy(body)
    how = data.draw(st.sampled_from(["drop", "replace", "extra", "type", "version"]))
    fields = sorted(k for k in body if k not in ("type", "v"))
    if how == "drop":
        body.pop(data.draw(st.sampled_from(fields)))
    elif how == "replace":
        bad = st.sampled_from([math.nan, math.inf, -1, -(2**40), "x", None, [1], {"a": 1}, b"\xff" * 3])
        body[data.draw(st.sampled_from(fields))] = data.draw(bad)
    elif how == "extra":
        body["zz_extra"] = 1
    elif how == "type":
        body["type"] = data.draw(st.sampled_from(["cmd", "tick", "nope", 3, None]))
    else:
        body["v"] = data.draw(st.sampled_from([0, 2, "1", None, 1.5]))
    return body


EXPECTED = {
    "beat": Heartbeat,
    "tick": Tick,
    "obs": Observation,
    "rx": RxBatch,
    "cmd": Command,
    "tx": Frame,
    "fault": Fault,
    "map": MapSnapshot,
}


def garbage(data, tag: str) -> bytes:
    """Bytes that are not a valid message of the kind `tag` expects (a mutation that happens to
    stay valid, such as dropping a field with a default, is cut short instead)."""
    raw = _garbage(data, tag)
    try:
        decode(raw, EXPECTED[tag])
    except DecodeError:
        return raw
    return raw[:-1]


def _garbage(data, tag: str) -> bytes:
    kind = data.draw(st.sampled_from(["bytes", "truncated", "mutated", "msgpack"]))
    if kind == "bytes":
        return data.draw(st.binary(max_size=200))
    raw = encode(VALID[tag])
    if kind == "truncated":
        return raw[: data.draw(st.integers(0, len(raw) - 1))]
    if kind == "msgpack":
        anything = st.recursive(
            st.none() | st.booleans() | st.integers(-(2**63), 2**63 - 1) | st.floats() | st.text(max_size=5),
            lambda kids: st.lists(kids, max_size=3) | st.dictionaries(st.text(max_size=3), kids, max_size=3),
            max_leaves=8,
        )
        return msgpack.packb(data.draw(anything), use_bin_type=True)
    return msgpack.packb(_mutate(_body(VALID[tag]), data), use_bin_type=True)


def state_of(node) -> str:
    """Everything a handler could touch, as text to compare before and after."""
    if isinstance(node, WorldNode):
        w = node.world
        return repr(
            (
                sorted(node.alive),
                sorted(node.lockstep.lost),
                node.beats,
                node.lockstep.faults,
                node.stopped,
                w.k,
                w.map_version,
                sorted(w.positions.items()),
            )
        )
    if isinstance(node, RadioNode):
        side = node.lockstep
        return repr((dict(side.frames), sorted(node.maps), side.ticks, node.ended, side.delivered))
    side = node.lockstep
    return repr((side.obs, side.rx, node.exit_code, side.last_k))


NODES = {
    "world": (world_node, {"cmd": KEYS.cmd(0), "fault": KEYS.ctl("fault"), "beat": KEYS.heartbeat(0)}),
    "radio": (radio_node, {"tick": KEYS.tick(), "tx": KEYS.radio_tx(0), "map": KEYS.map()}),
    "agent": (agent_node, {"tick": KEYS.tick(), "obs": KEYS.obs(0), "rx": KEYS.radio_rx(0)}),
}
FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def handle(node, d: Delivery):
    return node._handle(d, 0) if isinstance(node, WorldNode) else node._handle(d)


@pytest.mark.parametrize("role", list(NODES))
@FUZZ
@given(data=st.data())
def test_garbage_never_touches_a_nodes_state(role, data):
    make, keys = NODES[role]
    node = make()
    before = state_of(node)
    n = data.draw(st.integers(1, 6))
    for _ in range(n):
        tag = data.draw(st.sampled_from(sorted(keys)))
        assert handle(node, Delivery(tag, keys[tag], garbage(data, tag))) is None
    assert state_of(node) == before
    assert node.bus.drops.total == n
    assert not node.bus.published


def test_each_source_and_reason_is_logged_once(caplog):
    node = agent_node()
    with caplog.at_level(logging.WARNING, logger="relink"):
        for _ in range(50):
            node._handle(Delivery("rx", KEYS.radio_rx(0), b"\xc1garbage"))
            node._handle(Delivery("obs", KEYS.obs(0), b"\xc1"))
            node._handle(Delivery("obs", KEYS.obs(0), encode(VALID["rx"])))  # wrong type
    assert node.bus.drops.counts == {
        (KEYS.radio_rx(0), "undecodable"): 50,
        (KEYS.obs(0), "undecodable"): 50,
        (KEYS.obs(0), "wrong-type"): 50,
    }
    assert len([r for r in caplog.records if "dropping" in r.getMessage()]) == 3


def test_oversize_payload_is_dropped_before_decoding():
    node = radio_node()
    node._handle(Delivery("tx", KEYS.radio_tx(0), b"\x00" * (MAX_PAYLOAD + 1)))
    assert node.bus.drops.counts == {(KEYS.radio_tx(0), "oversize"): 1}


# -- valid messages that must still not be taken -----------------------------------------
def test_agent_ignores_what_is_not_its_own_or_is_past():
    node = agent_node(0)
    node._handle(Delivery("obs", KEYS.obs(0), encode(VALID["obs"].model_copy(update={"agent": 1}))))
    node._handle(Delivery("obs", KEYS.obs(0), encode(VALID["obs"].model_copy(update={"k": 5}))))  # stepped
    node._handle(Delivery("rx", KEYS.radio_rx(0), encode(VALID["rx"].model_copy(update={"agent": 2}))))
    node._handle(Delivery("rx", KEYS.radio_rx(0), encode(VALID["rx"].model_copy(update={"k": 3}))))
    kill_other = VALID["tick"].model_copy(update={"faults": [Fault(kind="agent-kill", agent=1)]})
    node._handle(Delivery("tick", KEYS.tick(), encode(kill_other)))  # aimed at agent 1: we live on
    assert node.lockstep.obs == {} and node.lockstep.rx == {} and node.exit_code is None
    assert node.bus.drops.counts[(KEYS.obs(0), "not-mine")] == 1
    assert node.bus.drops.counts[(KEYS.obs(0), "stale")] == 1
    assert node.bus.drops.counts[(KEYS.radio_rx(0), "not-mine")] == 1
    assert node.bus.drops.counts[(KEYS.radio_rx(0), "stale")] == 1
    node._handle(Delivery("obs", KEYS.obs(0), encode(VALID["obs"])))
    node._handle(Delivery("obs", KEYS.obs(0), encode(VALID["obs"])))  # a duplicate: kept once
    assert list(node.lockstep.obs) == [9]


def test_world_takes_a_command_only_from_its_sender_for_this_tick():
    node = world_node()
    cmd = Command(k=0, agent=3, x=1.0, y=1.0)
    assert node._handle(Delivery("cmd", KEYS.cmd(2), encode(cmd)), 0) is None  # agent 3's, on 2's key
    assert node._handle(Delivery("cmd", KEYS.cmd(3), encode(cmd)), 1) is None  # of a past tick
    assert node._handle(Delivery("cmd", KEYS.cmd(3), encode(cmd)), 0) == cmd
    assert node.bus.drops.counts == {(KEYS.cmd(2), "wrong-sender"): 1, (KEYS.cmd(3), "stale"): 1}


def test_world_ignores_a_fault_it_cannot_apply():
    node = world_node()
    node._handle(
        Delivery("fault", KEYS.ctl("fault"), encode(Fault(kind="door-close", door="no-such-door"))), 0
    )
    assert node.lockstep.faults == []


def test_radio_drops_past_ticks_foreign_and_duplicated_frames():
    node = radio_node()
    node.lockstep.delivered = 8
    node._handle(Delivery("tick", KEYS.tick(), encode(VALID["tick"].model_copy(update={"k": 8}))))
    assert node.lockstep.ticks == []
    node._handle(Delivery("tx", KEYS.radio_tx(1), encode(VALID["tx"])))  # agent 0's frame on 1's key
    frame = Frame(src=0, seq=0, k=8, payload=b"x")
    for _ in range(3):
        node._handle(Delivery("tx", KEYS.radio_tx(0), encode(frame)))  # a frame duplicated
    node._handle(Delivery("tx", KEYS.radio_tx(0), encode(frame.model_copy(update={"seq": 1}))))
    assert [f.seq for f in node.lockstep.frames[8]] == [0, 1]
    assert node.bus.drops.counts == {
        (KEYS.tick(), "stale"): 1,
        (KEYS.radio_tx(1), "wrong-sender"): 1,
        (KEYS.radio_tx(0), "duplicate"): 2,
    }


def test_reordered_ticks_are_delivered_in_order():
    node = radio_node()
    for k in (3, 2, 4):
        node._handle(Delivery("tick", KEYS.tick(), encode(VALID["tick"].model_copy(update={"k": k}))))
    assert [t.k for t in node.lockstep.ticks] == [2, 3, 4]


# -- inside a frame: the packets agents exchange -------------------------------------------
def _packet(**update) -> bytes:
    pkt = Packet(
        src=1,
        k=9,
        x=1.0,
        y=1.0,
        records=[],
        digest="",
        team=[],
        held={},
        flags={},
        missed={},
        links={},
        plan=None,
    )
    return encode(pkt.model_copy(update=update))


def test_packets_with_bad_contents_are_counted_per_source():
    kn = NodeState(0, MISSION)
    before = kn.belief.digest
    frames = [
        Frame(src=1, seq=0, k=9, payload=b"\xc1"),
        Frame(src=1, seq=1, k=9, payload=_packet(src=99)),  # a source outside the team
        Frame(src=2, seq=0, k=9, payload=_packet(src=2, records=[(10**6, 5, True, 1.0, 2)])),  # off the map
        Frame(src=2, seq=1, k=9, payload=encode(VALID["tick"])),
    ]
    heard = kn.hear_all(RxBatch(k=9, agent=0, frames=frames))
    assert [p.src for p in heard] == [2]
    assert kn.belief.digest == before  # the off-map record changed nothing
    assert kn.drops.counts == {
        ("node 1", "undecodable"): 1,
        ("node 1", "bad-source"): 1,
        ("node 2", "wrong-type"): 1,
    }
    assert BASE in kn.held


def test_nodes_of_one_process_that_hear_the_same_bytes_count_and_learn_alike():
    """One decode serves every node of a process that hears a payload: each still counts a
    bad one, and each learns from a good one what it would have learnt alone."""
    frames = [
        Frame(src=1, seq=0, k=9, payload=b"\xc1"),
        Frame(src=2, seq=0, k=9, payload=_packet(src=2, records=[(5, 5, True, 1.0, 2)])),
    ]
    alone = NodeState(3, MISSION)
    alone.hear(decode(frames[1].payload, Packet))
    nodes = [NodeState(0, MISSION), NodeState(3, MISSION)]
    for kn in nodes:
        assert [p.src for p in kn.hear_all(RxBatch(k=9, agent=kn.me, frames=frames))] == [2]
        assert kn.drops.counts == {("node 1", "undecodable"): 1}
    assert nodes[1].belief.digest == alone.belief.digest != NodeState(3, MISSION).belief.digest
    assert nodes[1].poses == alone.poses and nodes[1].held == alone.held


def test_a_heartbeat_counts_only_on_its_own_key():
    node = world_node()
    node._handle(Delivery("beat", KEYS.heartbeat(1), encode(VALID["beat"])), 0)  # agent 0's beat on 1's key
    assert node.beats == {}
    assert node.bus.drops.counts == {(KEYS.heartbeat(1), "wrong-sender"): 1}
    node._handle(Delivery("beat", KEYS.heartbeat(0), encode(VALID["beat"])), 0)
    assert list(node.beats) == [0]


def test_a_new_agent_process_joins_a_running_trial_only_with_rejoin():
    late = AgentNode(0, NodeOptions())
    late.bus = FakeBus("agent 0")
    late._handle(Delivery("tick", KEYS.tick(), encode(VALID["tick"])))  # tick 9: the trial runs
    assert late.exit_code == 2
    rejoining = AgentNode(0, NodeOptions(rejoin=True))
    rejoining.bus = FakeBus("agent 0")
    rejoining._handle(Delivery("tick", KEYS.tick(), encode(VALID["tick"])))
    assert rejoining.exit_code is None and rejoining.first_k == 9
