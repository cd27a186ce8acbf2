"""msgpack codec: exact round trips, and DecodeError (only DecodeError) for anything invalid."""

from __future__ import annotations

import copy
import math
import struct

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from protocol.codec import MAX_PAYLOAD, DecodeError, decode, encode
from protocol.messages import (
    MESSAGE_TYPES,
    SCHEMA_VERSION,
    AgentPose,
    Command,
    Fault,
    Frame,
    GroupPlan,
    Heartbeat,
    LinkGraph,
    MapSnapshot,
    Message,
    Observation,
    Packet,
    Resync,
    RxBatch,
    Stop,
    Telemetry,
    Tick,
    TrialEnd,
    WorldState,
)
from protocol.results import ChainLink, FaultRecord, Groups, TrialResult

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# --------------------------------------------------------------------------- strategies

FINITE = st.floats(allow_nan=False, allow_infinity=False)
NONNEG = st.floats(min_value=0.0, allow_nan=False, allow_infinity=False)
POSITIVE = st.floats(min_value=0.0, exclude_min=True, allow_nan=False, allow_infinity=False)
U63 = st.integers(0, 2**63 - 1)
I64 = st.integers(-(2**63), 2**63 - 1)
AGENT = st.integers(0, 2**31)
NODE = st.integers(-1, 2**31)
RECORD = st.tuples(I64, I64, st.booleans(), FINITE, I64)
SCAN = st.lists(st.floats(width=32, allow_nan=False), max_size=40).map(
    lambda xs: np.asarray(xs, dtype="<f4").tobytes()
)

POSE = st.builds(AgentPose, agent=AGENT, x=FINITE, y=FINITE)
FRAME = st.builds(Frame, src=NODE, seq=U63, k=U63, payload=st.binary(max_size=64))
_XY = st.tuples(FINITE, FINITE)
PLAN = st.builds(
    GroupPlan,
    leader=AGENT,
    k=U63,
    digest=st.text(max_size=8),
    ok=st.booleans(),
    reason=st.none() | st.text(max_size=8),
    routes=st.dictionaries(AGENT, st.lists(st.tuples(FINITE, FINITE, NODE), max_size=3), max_size=2),
    goals=st.dictionaries(AGENT, _XY, max_size=2),
    order=st.lists(AGENT, max_size=3),
)
STRATEGIES: dict[type[Message], st.SearchStrategy] = {
    AgentPose: POSE,
    Tick: st.builds(
        Tick,
        k=U63,
        t=NONNEG,
        poses=st.lists(POSE, max_size=5),
        map_version=U63,
        frames_sent=st.dictionaries(AGENT, U63, max_size=5),
    ),
    Observation: st.builds(
        Observation,
        k=U63,
        agent=AGENT,
        x=FINITE,
        y=FINITE,
        theta=FINITE,
        angle_min=FINITE,
        angle_increment=FINITE,
        range_max=POSITIVE,
        ranges=st.one_of(SCAN, st.binary(max_size=32)),
        revealed=st.none() | st.lists(RECORD, max_size=5),
    ),
    Command: st.builds(
        Command,
        k=U63,
        agent=AGENT,
        x=FINITE,
        y=FINITE,
        frames_sent=U63,
        status=st.sampled_from(["active", "arrived", "infeasible", "trapped"]),
    ),
    Frame: FRAME,
    RxBatch: st.builds(RxBatch, k=U63, agent=NODE, frames=st.lists(FRAME, max_size=4)),
    GroupPlan: PLAN,
    Packet: st.builds(
        Packet,
        src=NODE,
        k=U63,
        x=FINITE,
        y=FINITE,
        records=st.lists(RECORD, max_size=5),
        digest=st.text(),
        team=st.lists(st.tuples(AGENT, FINITE, FINITE, FINITE), max_size=3),
        held=st.dictionaries(AGENT, st.dictionaries(NODE, FINITE, max_size=2), max_size=2),
        flags=st.dictionaries(AGENT, st.sampled_from(["trapped", "infeasible"]), max_size=2),
        plan=st.none() | PLAN,
    ),
    Fault: st.builds(
        Fault,
        kind=st.sampled_from(["door-close", "jam", "partition", "agent-freeze", "link-loss"]),
        door=st.none() | st.text(max_size=6),
        rect=st.none() | st.tuples(FINITE, FINITE, FINITE, FINITE),
        p=st.none() | st.floats(0.0, 1.0),
        zone=st.none() | st.tuples(FINITE, FINITE, POSITIVE),
        sides=st.none() | st.lists(st.lists(NODE, max_size=3), max_size=2),
        agent=st.none() | NODE,
        seconds=st.none() | POSITIVE,
        k=st.none() | U63,
    ),
    MapSnapshot: st.builds(
        MapSnapshot,
        version=U63,
        k=U63,
        rows=st.integers(1, 2**31),
        cols=st.integers(1, 2**31),
        resolution=POSITIVE,
        origin=_XY,
        occupied=st.binary(max_size=32),
    ),
    WorldState: st.builds(
        WorldState,
        k=U63,
        t=NONNEG,
        max_ticks=st.integers(1, 2**31),
        poses=st.lists(POSE, max_size=3),
        status=st.dictionaries(AGENT, st.sampled_from(["active", "arrived"]), max_size=3),
        stalled=st.lists(AGENT, max_size=2),
        dead=st.lists(AGENT, max_size=2),
        map_version=U63,
        distance_m=NONNEG,
        groups=st.integers(0, 100),
        outcome=st.none() | st.sampled_from(["success", "timeout"]),
    ),
    TrialEnd: st.builds(
        TrialEnd,
        result=st.builds(
            TrialResult,
            seed=U63,
            strategy=st.sampled_from(["full", "pred"]),
            solvable=st.none() | st.booleans(),
            status=st.sampled_from(["success", "infeasible", "timeout"]),
            mission_time_s=st.none() | NONNEG,
            reconnection_time_s=st.none() | NONNEG,
            distance_m=NONNEG,
            groups=st.builds(
                Groups, initial=st.integers(0, 9), max=st.integers(0, 9), final=st.integers(0, 9)
            ),
            chain=st.lists(st.builds(ChainLink, agent=AGENT, x=FINITE, y=FINITE), max_size=3),
            ticks=U63,
            wall_s=NONNEG,
            faults=st.lists(
                st.builds(FaultRecord, k=U63, t=NONNEG, kind=st.text(max_size=6), detail=st.text(max_size=6)),
                max_size=2,
            ),
        ),
        reason=st.text(max_size=8),
    ),
    LinkGraph: st.builds(
        LinkGraph,
        k=U63,
        edges=st.lists(st.tuples(NODE, NODE), max_size=4),
        latency_ms=NONNEG,
        counters=st.dictionaries(st.text(max_size=5), st.dictionaries(st.text(max_size=5), U63, max_size=2)),
    ),
    Telemetry: st.builds(
        Telemetry,
        k=U63,
        agent=AGENT,
        x=FINITE,
        y=FINITE,
        waypoint=_XY,
        status=st.sampled_from(["active", "trapped"]),
        mode=st.text(max_size=8),
        step_ms=NONNEG,
    ),
    Stop: st.builds(Stop, reason=st.text(max_size=200)),
    Resync: st.builds(Resync, k=st.integers(0, 2**63 - 1)),
    Heartbeat: st.builds(Heartbeat, node=NODE, k=st.integers(-1, 2**63 - 1), busy_s=NONNEG),
}
ANY_MESSAGE = st.one_of(*STRATEGIES.values())
_PLAN = GroupPlan(
    leader=0,
    k=3,
    digest="d",
    ok=True,
    routes={0: [(1.0, 2.0, 3), (3.0, 4.0, -1)]},
    goals={0: (3.0, 4.0)},
    order=[0],
)

# one hand-written valid instance of every type (every optional field set)
SAMPLES: dict[type[Message], Message] = {
    AgentPose: AgentPose(agent=1, x=1.5, y=-2.0),
    Tick: Tick(k=3, t=0.6, poses=[AgentPose(agent=0, x=1.0, y=2.0)], map_version=2, frames_sent={0: 1, 1: 0}),
    Observation: Observation(
        k=3,
        agent=0,
        x=1.0,
        y=2.0,
        theta=0.1,
        angle_min=-math.pi,
        angle_increment=math.pi / 4,
        range_max=30.0,
        ranges=np.array([1.0, np.inf] * 4, dtype="<f4").tobytes(),
        revealed=[(1, 2, True, 0.4, -2)],
    ),
    Command: Command(k=3, agent=0, x=1.0, y=2.0, frames_sent=2, status="arrived"),
    Frame: Frame(src=0, seq=7, k=3, payload=b"\x00\xffpayload"),
    RxBatch: RxBatch(k=3, agent=1, frames=[Frame(src=0, seq=7, k=2, payload=b"ab")]),
    GroupPlan: _PLAN,
    Packet: Packet(
        src=-1,
        k=3,
        x=5.0,
        y=5.0,
        records=[(1, 2, False, 0.2, 0)],
        digest="abc",
        team=[(0, 1.0, 2.0, 0.4)],
        held={0: {0: 0.4, -1: 0.2}},
        flags={2: "trapped"},
        plan=_PLAN,
    ),
    Fault: Fault(
        kind="jam",
        door="d1",
        rect=(1.0, 2.0, 3.0, 4.0),
        p=0.3,
        zone=(10.0, 10.0, 5.0),
        sides=[[0, 1], [2, -1]],
        agent=2,
        seconds=1.5,
        k=4,
    ),
    MapSnapshot: MapSnapshot(
        version=2, k=3, rows=2, cols=4, resolution=0.5, origin=(0.0, 0.0), occupied=b"\xf0"
    ),
    WorldState: WorldState(
        k=3,
        t=0.6,
        max_ticks=3000,
        poses=[AgentPose(agent=0, x=1.0, y=2.0)],
        status={0: "active"},
        stalled=[0],
        dead=[1],
        map_version=1,
        distance_m=3.5,
        groups=2,
        outcome="success",
    ),
    TrialEnd: TrialEnd(
        result=TrialResult(
            seed=1,
            strategy="pred",
            solvable=True,
            status="success",
            mission_time_s=30.2,
            reconnection_time_s=12.0,
            distance_m=250.0,
            groups=Groups(initial=3, max=3, final=1),
            chain=[ChainLink(agent=0, x=1.0, y=2.0)],
            ticks=152,
            wall_s=3.2,
            faults=[FaultRecord(k=5, t=1.0, kind="door-close", detail="door=d1")],
        ),
        reason="stopped",
    ),
    LinkGraph: LinkGraph(
        k=3, edges=[(-1, 0)], latency_ms=0.4, counters={"-1>0": {"sent": 3, "delivered": 2}}
    ),
    Telemetry: Telemetry(
        k=3, agent=0, x=1.0, y=2.0, waypoint=(3.0, 4.0), status="active", mode="chain", step_ms=2.5
    ),
    Stop: Stop(reason="enough"),
    Resync: Resync(k=41),
    Heartbeat: Heartbeat(node=2, k=7, busy_s=0.3),
}


def test_strategies_cover_every_message_type():
    assert set(STRATEGIES) == set(MESSAGE_TYPES.values()) == set(SAMPLES)
    assert all(MESSAGE_TYPES[m.TYPE] is m for m in STRATEGIES)


def _body(msg: Message) -> dict:
    return msgpack.unpackb(encode(msg), raw=False, strict_map_key=False)


def _pack(obj) -> bytes:
    return msgpack.packb(obj, use_bin_type=True)


def _envelope_keys() -> tuple[str, str]:
    """The wire's type-tag and schema-version keys: the two keys that are not model fields."""
    body = _body(AgentPose(agent=0, x=0.0, y=0.0))
    extra = {k: v for k, v in body.items() if k not in AgentPose.model_fields}
    (tag,) = [k for k, v in extra.items() if v == AgentPose.TYPE]
    (ver,) = [k for k, v in extra.items() if k != tag]
    assert extra[ver] == SCHEMA_VERSION
    return tag, ver


TAG, VER = _envelope_keys()


def _valid_body(cls: type[Message]) -> dict:
    """The wire body of SAMPLES[cls], checked to decode as is: the control that keeps a
    rejection test from passing for some unrelated reason."""
    body = _body(SAMPLES[cls])
    assert decode(_pack(body)) == SAMPLES[cls], "the unmodified sample does not decode"
    return body


def _decode_or_error(data, expected=None):
    """The decoded message or the DecodeError; any other exception escapes and fails the test."""
    try:
        return decode(data, expected)
    except DecodeError as exc:
        return exc


def _float_bits(obj):
    """Every float in a dumped message, as its 8 bytes, in a stable order."""
    if isinstance(obj, float):
        return [struct.pack("<d", obj)]
    if isinstance(obj, dict):
        return [bits for k in sorted(obj, key=repr) for bits in _float_bits(obj[k])]
    if isinstance(obj, (list, tuple)):
        return [bits for v in obj for bits in _float_bits(v)]
    return []


# --------------------------------------------------------------------------- round trips


@pytest.mark.parametrize("cls", list(STRATEGIES), ids=lambda c: c.TYPE)
@SETTINGS
@given(data=st.data())
def test_round_trip_is_exact(cls, data):
    msg = data.draw(STRATEGIES[cls])
    wire = encode(msg)
    assert isinstance(wire, bytes)
    out = decode(wire)
    assert type(out) is cls
    assert out == msg
    assert decode(wire, expected=cls) == msg
    assert encode(out) == wire
    assert _float_bits(out.model_dump()) == _float_bits(msg.model_dump())


def test_round_trip_keeps_float_bits_and_bytes():
    cmd = decode(encode(Command(k=0, agent=0, x=-0.0, y=5e-324)))
    assert math.copysign(1.0, cmd.x) == -1.0 and cmd.y == 5e-324
    big = decode(encode(Packet(src=0, k=0, x=1.7976931348623157e308, y=-1.7976931348623157e308)))
    assert (big.x, big.y) == (1.7976931348623157e308, -1.7976931348623157e308)
    third = decode(encode(AgentPose(agent=0, x=0.1, y=1 / 3)))
    assert third.x.hex() == (0.1).hex() and third.y.hex() == (1 / 3).hex()

    scan = np.array([0.25, np.inf, 29.75, 1e-45], dtype="<f4")
    obs = SAMPLES[Observation].model_copy(update={"ranges": scan.tobytes()})
    back = decode(encode(obs))
    assert isinstance(back.ranges, bytes)
    np.testing.assert_array_equal(np.frombuffer(back.ranges, dtype="<f4"), scan)

    inner = encode(SAMPLES[Command])  # a payload that is itself a message stays opaque bytes
    frame = decode(encode(Frame(src=0, seq=0, k=0, payload=inner)))
    assert frame.payload == inner and isinstance(frame.payload, bytes)
    assert decode(encode(Frame(src=0, seq=0, k=0, payload=b""))).payload == b""


def test_tick_time_survives_the_wire():
    """Tick's time field `t` must not collide with the wire envelope."""
    tick = Tick(k=4, t=0.8, poses=[], map_version=0)
    assert decode(encode(tick)) == tick


def test_wire_body_has_tag_and_version():
    for cls, msg in SAMPLES.items():
        body = _body(msg)
        assert body[TAG] == cls.TYPE and body[VER] == SCHEMA_VERSION


def test_decode_accepts_bytes_like():
    wire = encode(SAMPLES[Packet])
    assert decode(bytearray(wire)) == SAMPLES[Packet]
    assert decode(memoryview(wire)) == SAMPLES[Packet]


# --------------------------------------------------------------------------- rejections


def _reason(data, expected=None) -> str:
    with pytest.raises(DecodeError) as info:
        decode(data, expected)
    assert type(info.value) is DecodeError
    return info.value.reason


@pytest.mark.parametrize("data", ["text", None, 42, [1, 2], {"t": "cmd"}])
def test_not_bytes(data):
    assert _reason(data) == "not-bytes"


@pytest.mark.parametrize("cls", list(SAMPLES), ids=lambda c: c.TYPE)
def test_truncated_and_padded(cls):
    wire = encode(SAMPLES[cls])
    for n in range(len(wire)):
        assert _reason(wire[:n]) == "undecodable", f"prefix of {n} bytes"
    assert _reason(wire + b"\x00") == "undecodable"
    assert _reason(wire + wire) == "undecodable"


@pytest.mark.parametrize("obj", [[1, 2], 3, "cmd", None, True, 1.5, b"\x81", [{TAG: "cmd", VER: 1}]])
def test_not_a_map(obj):
    assert _reason(_pack(obj)) == "not-a-map"


@pytest.mark.parametrize("tag", ["nope", "", "CMD", 5, None, b"cmd", ["cmd"], "missing"])
def test_unknown_type_tag(tag):
    body = _valid_body(Command)
    if tag == "missing":
        del body[TAG]
    else:
        body[TAG] = tag
    assert _reason(_pack(body)) == "unknown-type"


@pytest.mark.parametrize("version", [0, 2, -1, SCHEMA_VERSION + 1, "1", None, [1], "missing", True, 1.0])
def test_wrong_schema_version(version):
    body = _valid_body(Command)
    if version == "missing":
        del body[VER]
    else:
        body[VER] = version
    assert _reason(_pack(body)) == "schema-version"


def _required(cls: type[Message]) -> list[str]:
    """Wire names of the required fields."""
    return [
        f.serialization_alias or f.alias or name for name, f in cls.model_fields.items() if f.is_required()
    ]


@pytest.mark.parametrize(
    "cls, field", [(c, f) for c in SAMPLES for f in _required(c)], ids=lambda x: getattr(x, "TYPE", x)
)
def test_missing_field(cls, field):
    body = _valid_body(cls)
    del body[field]
    assert _reason(_pack(body)) == "invalid"


@pytest.mark.parametrize("cls", list(SAMPLES), ids=lambda c: c.TYPE)
@pytest.mark.parametrize("key", ["zz", "T", 7])
def test_extra_field(cls, key):
    body = _valid_body(cls)
    body[key] = 1
    assert _reason(_pack(body)) == "invalid"


def test_extra_field_in_nested_models():
    body = _valid_body(Tick)
    body["poses"][0]["extra"] = 0
    assert _reason(_pack(body)) == "invalid"
    body = _valid_body(RxBatch)
    body["frames"][0][TAG] = "frame"
    assert _reason(_pack(body)) == "invalid"


def _float_paths(cls: type[Message]) -> list[tuple]:
    """Paths (into the wire body of SAMPLES[cls]) of every float, nested ones included."""
    paths = []

    def walk(obj, path):
        if isinstance(obj, float):
            paths.append(path)
        elif isinstance(obj, dict):
            for k, v in obj.items():
                walk(v, (*path, k))
        elif isinstance(obj, list):
            for i, v in enumerate(obj):
                walk(v, (*path, i))

    body = _body(SAMPLES[cls])
    for k in (TAG, VER):
        body.pop(k)
    walk(body, ())
    return paths


def _set(body, path, value):
    for p in path[:-1]:
        body = body[p]
    body[path[-1]] = value


NONFINITE_CASES = [(c, p) for c in SAMPLES for p in _float_paths(c)]


@pytest.mark.parametrize("cls, path", NONFINITE_CASES, ids=[f"{c.TYPE}:{p}" for c, p in NONFINITE_CASES])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_floats(cls, path, value):
    body = _valid_body(cls)
    _set(body, path, value)
    assert _reason(_pack(body)) == "invalid"


def test_non_finite_cases_cover_nested_floats():
    paths = {(c, p) for c, p in NONFINITE_CASES}
    assert (Tick, ("poses", 0, "x")) in paths
    assert (Packet, ("records", 0, 3)) in paths
    assert (Observation, ("revealed", 0, 3)) in paths


NEGATIVE_CASES = [
    (Tick, "k", -1),
    (Tick, "t", -0.2),
    (Tick, "map_version", -1),
    (Observation, "k", -1),
    (Observation, "agent", -1),
    (Observation, "range_max", 0.0),
    (Command, "k", -1),
    (Command, "agent", -2),  # -1 is the base station
    (Command, "frames_sent", -1),
    (Frame, "k", -1),
    (Frame, "seq", -1),
    (Frame, "src", -2),
    (RxBatch, "k", -1),
    (RxBatch, "agent", -2),
    (Packet, "k", -1),
    (Packet, "src", -2),
    (AgentPose, "agent", -1),
]


@pytest.mark.parametrize(
    "cls, field, value", NEGATIVE_CASES, ids=[f"{c.TYPE}.{f}" for c, f, _ in NEGATIVE_CASES]
)
def test_negative_ticks_and_ids(cls, field, value):
    _valid_body(cls)
    bad = SAMPLES[cls].model_copy(update={field: value})  # model_copy does not validate
    assert _reason(encode(bad)) == "invalid"


def test_negative_frame_count_in_tick():
    """Tick.frames_sent counts frames, like Command.frames_sent (which is ge=0)."""
    _valid_body(Tick)
    bad = SAMPLES[Tick].model_copy(update={"frames_sent": {0: -1}})
    assert _reason(encode(bad)) == "invalid"


@pytest.mark.parametrize("cls", list(SAMPLES), ids=lambda c: c.TYPE)
def test_wrong_expected_type(cls):
    wire = encode(SAMPLES[cls])
    assert decode(wire, expected=cls) == SAMPLES[cls]
    for other in SAMPLES:
        if other is not cls:
            assert _reason(wire, other) == "wrong-type"


def test_oversize():
    assert _reason(b"\x00" * (MAX_PAYLOAD + 1)) == "oversize"
    # a valid frame exactly at the limit decodes, one byte more does not
    probe = 70_000  # big enough for the bin32 header
    overhead = len(encode(Frame(src=0, seq=0, k=0, payload=b"x" * probe))) - probe
    at_limit = Frame(src=0, seq=0, k=0, payload=b"x" * (MAX_PAYLOAD - overhead))
    wire = encode(at_limit)
    assert len(wire) == MAX_PAYLOAD
    assert decode(wire) == at_limit
    over = encode(Frame(src=0, seq=0, k=0, payload=b"x" * (MAX_PAYLOAD - overhead + 1)))
    assert _reason(over) == "oversize"
    assert _reason(bytearray(over)) == "oversize"


# --------------------------------------------------------------------------- fuzz


def _check_outcome(out, expected=None):
    if isinstance(out, DecodeError):
        assert type(out) is DecodeError and isinstance(out.reason, str) and out.reason
        return
    assert isinstance(out, Message)
    if expected is not None:
        assert type(out) is expected
    # whatever got through is a valid message that survives its own round trip
    assert decode(encode(out)) == out


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300), st.sampled_from([None, *SAMPLES]))
def test_fuzz_random_bytes(data, expected):
    _check_outcome(_decode_or_error(data, expected), expected)


@settings(max_examples=100, deadline=None)
@given(ANY_MESSAGE, st.data())
def test_fuzz_corrupted_encodings(msg, data):
    wire = bytearray(encode(msg))
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(wire) - 1))
        wire[i] = data.draw(st.integers(0, 255))
    _check_outcome(_decode_or_error(bytes(wire)))


_SCALAR = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**63), 2**64 - 1),
    st.floats(),  # NaN and infinities included
    st.text(max_size=8),
    st.binary(max_size=8),
    st.sampled_from(["t", "v", "type", "k", "x", *MESSAGE_TYPES]),
)
_KEY = st.one_of(
    st.text(max_size=4), st.integers(-5, 5), st.sampled_from(["t", "v", "type", "k", "agent", "x"])
)
_OBJ = st.recursive(
    st.one_of(_SCALAR, st.builds(msgpack.ExtType, st.integers(0, 127), st.binary(max_size=12))),
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(_KEY, kids, max_size=4),
    max_leaves=20,
)


@settings(max_examples=300, deadline=None)
@given(_OBJ, st.sampled_from([None, *SAMPLES]))
def test_fuzz_random_msgpack_objects(obj, expected):
    _check_outcome(_decode_or_error(_pack(obj), expected), expected)


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(list(SAMPLES)), st.data())
def test_fuzz_mutated_message_bodies(cls, data):
    """Valid bodies with a few fields dropped, replaced by arbitrary objects, or added."""
    body = copy.deepcopy(_body(SAMPLES[cls]))
    for _ in range(data.draw(st.integers(1, 3))):
        target = body
        # sometimes dig into a nested container
        while isinstance(target, (dict, list)) and target and data.draw(st.booleans()):
            keys = list(target) if isinstance(target, dict) else list(range(len(target)))
            child = target[data.draw(st.sampled_from(keys))]
            if not isinstance(child, (dict, list)) or not child:
                break
            target = child
        if isinstance(target, dict) and target:
            key = data.draw(st.sampled_from(list(target)) | _KEY)
            if key in target and data.draw(st.booleans()):
                del target[key]
            else:
                target[key] = data.draw(_OBJ)
        elif isinstance(target, list) and target:
            target[data.draw(st.integers(0, len(target) - 1))] = data.draw(_OBJ)
    wire = msgpack.packb(body, use_bin_type=True)
    expected = data.draw(st.sampled_from([None, cls]))
    _check_outcome(_decode_or_error(wire, expected), expected)
