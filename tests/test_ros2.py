"""ROS 2 over rmw_zenoh with no ROS installed: the format against rmw_zenoh's documented examples,
CDR round trips of every message the bridge publishes (rosbags), the bridge seen by a plain
Zenoh subscriber, and a recording exported as a rosbag2 and read back."""

from __future__ import annotations

import json
import math
import threading
import time

import numpy as np
import pytest
import zenoh
from procs import free_endpoint

from deploy.ros2 import convert
from deploy.ros2.convert import Messages, Translator, typestore
from deploy.ros2.format import (
    BEST_EFFORT,
    TRANSIENT_LOCAL,
    FormatError,
    Node,
    Qos,
    attachment,
    dds_type_name,
    gid_of,
    parse_attachment,
    topic_key,
)
from protocol.codec import encode
from protocol.config import TeamConfig
from protocol.grid import OccupancyGrid
from protocol.keys import Keys
from protocol.messages import AgentPose, LinkGraph, MapSnapshot, Observation, Tick, TrialEnd
from protocol.mission import Mission
from protocol.results import ChainLink, Groups, TrialResult
from protocol.snapshot import packed
from protocol.transport.bus import Bus
from protocol.transport.session import open_session

# ros2/rmw_zenoh docs/design.md at commit 2feea92b2e423b74ae2a4c0171c56ac851db45af, copied verbatim.
STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
# section "Topic and Service name mapping to Zenoh key expressions"
CHATTER_KEY = "0/chatter/std_msgs::msg::dds_::String_/" + STRING_HASH
CHATTER_NS_KEY = "0/robot1/chatter/std_msgs::msg::dds_::String_/" + STRING_HASH
# section "Graph Cache" (the examples' domain is 2, though the text says ROS_DOMAIN_ID=0)
LISTENER_NODE = "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
TALKER_PUB = (
    "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/"
    "std_msgs::msg::dds_::String_/" + STRING_HASH + "/::,7:,:,:,,"
)


@pytest.fixture(scope="module")
def store():
    return typestore()


# -- the format, against the documented examples -------------------------------------------------


def test_the_type_hash_is_the_documented_one(store):
    assert store.hash_rihs01("std_msgs/msg/String") == STRING_HASH


def test_topic_keys_are_the_documented_ones(store):
    h = store.hash_rihs01("std_msgs/msg/String")
    assert topic_key(0, "/chatter", "std_msgs/msg/String", h) == CHATTER_KEY
    assert topic_key(0, "/robot1/chatter", "std_msgs/msg/String", h) == CHATTER_NS_KEY
    assert dds_type_name("nav_msgs/msg/OccupancyGrid") == "nav_msgs::msg::dds_::OccupancyGrid_"
    with pytest.raises(FormatError):
        topic_key(0, "/", "std_msgs/msg/String", h)
    with pytest.raises(FormatError):
        dds_type_name("String")


def test_liveliness_tokens_are_the_documented_ones(store):
    h = store.hash_rihs01("std_msgs/msg/String")
    assert Node(2, "aac3178e146ba6f1fc6e6a4085e77f21", "listener").token() == LISTENER_NODE
    talker = Node(2, "8b20917502ee955ac4476e0266340d5c", "talker")
    assert talker.publisher_token(10, "/chatter", "std_msgs/msg/String", h, Qos(depth=7)) == TALKER_PUB


def test_the_qos_of_map_and_clock_in_a_token():
    assert Qos(durability=TRANSIENT_LOCAL, depth=1).keyexpr == ":1:,1:,:,:,,"
    assert Qos(reliability=BEST_EFFORT, depth=1).keyexpr == "2::,1:,:,:,,"
    assert Qos().keyexpr == "::,:,:,:,,"  # all of rmw_zenoh's defaults


def test_the_attachment_is_zenoh_ext_serialisation_of_seq_stamp_gid():
    from zenoh.ext import Int64, z_serialize

    gid = bytes(range(16))
    data = attachment(7, 1_700_000_000_123_456_789, gid)
    assert data == z_serialize((Int64(7), Int64(1_700_000_000_123_456_789), gid)).to_bytes()
    assert len(data) == 33 and data[16] == 16  # design.md "Publishers": 8 + 8 + 1 + 16 bytes
    assert parse_attachment(data) == (7, 1_700_000_000_123_456_789, gid)
    with pytest.raises(FormatError):
        parse_attachment(data[:-1])
    with pytest.raises(FormatError):
        attachment(1, 0, b"short")
    assert len(gid_of(TALKER_PUB)) == 16 and gid_of(TALKER_PUB) != gid_of(LISTENER_NODE)


# -- relink -> ROS messages, CDR round trips ---------------------------------------------------------

KEYS = Keys("r2")


def small_grid() -> OccupancyGrid:
    occ = np.zeros((4, 6), dtype=bool)
    occ[0, :] = True  # the bottom row (y lowest)
    occ[3, 5] = True
    return OccupancyGrid(occ, 0.5, (-1.0, 2.0))


def mission() -> Mission:
    return Mission(small_grid(), (0.0, 2.5), (1.5, 3.5), ((0.5, 2.5), (1.0, 3.0)), TeamConfig(), 0.2, "full")


def snapshot(k: int = 0) -> MapSnapshot:
    g = small_grid()
    return MapSnapshot(
        version=0, k=k, rows=4, cols=6, resolution=g.resolution, origin=g.origin, occupied=packed(g)
    )


def observation(agent: int, k: int) -> Observation:
    ranges = np.array([1.5, np.inf, 0.25, 30.0], dtype="<f4")
    return Observation(
        k=k,
        agent=agent,
        x=0.5 + agent,
        y=2.5,
        theta=math.pi / 2,
        angle_min=-math.pi,
        angle_increment=math.pi / 2,
        range_max=30.0,
        ranges=ranges.tobytes(),
    )


def tick(k: int) -> Tick:
    poses = [AgentPose(agent=0, x=0.5, y=2.5), AgentPose(agent=1, x=1.0, y=3.0)]
    return Tick(k=k, t=k * 0.2, poses=poses, map_version=0)


def end() -> TrialEnd:
    result = TrialResult(
        seed=0, strategy="full", solvable=True, status="success", mission_time_s=1.0,
        reconnection_time_s=0.0, distance_m=2.0, groups=Groups(initial=1, max=1, final=1),
        chain=[ChainLink(agent=1, x=1.0, y=3.0), ChainLink(agent=0, x=1.5, y=3.5)], ticks=5, wall_s=0.1,
    )  # fmt: skip
    return TrialEnd(result=result)


def translate(samples: list[tuple[str, bytes]], store) -> tuple[Translator, dict[str, list]]:
    tr = Translator(Messages(store), KEYS)
    out: dict[str, list] = {}
    for key, payload in samples:
        for topic, msg in tr.take(key, payload):
            out.setdefault(topic.name, []).append((topic, msg))
    return tr, out


def roundtrip(store, topic, msg):
    data = Messages(store).serialize(msg)
    back = store.deserialize_cdr(data, topic.msgtype)
    assert Messages(store).serialize(back) == data
    return back


def test_every_message_survives_a_cdr_round_trip(store):
    samples = [
        (KEYS.mission(), mission().to_bytes()),
        (KEYS.map(), encode(snapshot(k=5))),
        (KEYS.tick(), encode(tick(3))),
        (KEYS.obs(1), encode(observation(1, 3))),
        (KEYS.radio_links(), encode(LinkGraph(k=3, edges=[(-1, 0), (0, 1), (1, 0)]))),
        (KEYS.end(), encode(end())),
    ]
    tr, out = translate(samples, store)
    assert set(out) == {
        "/map",
        "/clock",
        "/robot1/pose",
        "/robot1/scan",
        "/tf",
        "/relink/links",
        "/relink/chain",
    }
    back = {name: roundtrip(store, *pairs[0]) for name, pairs in out.items()}

    grid = back["/map"]
    assert (grid.info.width, grid.info.height, grid.info.resolution) == (6, 4, 0.5)
    assert (grid.info.origin.position.x, grid.info.origin.position.y) == (-1.0, 2.0)
    assert grid.header.frame_id == "map" and grid.header.stamp.sec == 1  # k 5 at 0.2 s
    cells = grid.data.reshape(4, 6)
    assert cells[0].tolist() == [100] * 6 and cells[3, 5] == 100 and cells[1:3].sum() == 0

    assert (back["/clock"].clock.sec, back["/clock"].clock.nanosec) == (0, 600_000_000)

    pose = back["/robot1/pose"].pose
    assert (pose.position.x, pose.position.y) == (1.5, 2.5)
    assert math.isclose(2 * math.atan2(pose.orientation.z, pose.orientation.w), math.pi / 2)

    scan = back["/robot1/scan"]
    assert scan.header.frame_id == "robot1/scan"
    assert scan.ranges.tolist()[0] == 1.5 and math.isinf(scan.ranges[1]) and scan.ranges[3] == 30.0
    f32 = np.float32  # LaserScan's angles and ranges are float32
    assert (scan.angle_min, scan.angle_increment, scan.range_max) == (f32(-math.pi), f32(math.pi / 2), 30.0)
    assert scan.angle_max == f32(math.pi / 2)

    (tf,) = back["/tf"].transforms
    assert tf.child_frame_id == "robot1/scan" and (tf.transform.translation.x, tf.transform.rotation.w) == (
        1.5,
        1,
    )

    (links,) = back["/relink/links"].markers
    ends = [(p.x, p.y) for p in links.points]
    # base-0 and 0-1 once each (1>0 is the same pair); agent 0 at its tick pose, 1 at its observation
    assert ends == [(0.0, 2.5), (0.5, 2.5), (0.5, 2.5), (1.5, 2.5)]
    (chain,) = back["/relink/chain"].markers
    assert [(p.x, p.y) for p in chain.points] == [(0.0, 2.5), (1.0, 3.0), (1.5, 3.5)]
    assert tr.drops.total == 0


def test_bad_samples_are_dropped_and_counted(store):
    wrong_agent = encode(observation(0, 1))
    tr, out = translate(
        [(KEYS.obs(0), b"\x00garbage"), (KEYS.map(), encode(tick(1))), (KEYS.obs(1), wrong_agent),
         (KEYS.mission(), b"\x93\x01"), (KEYS.tick(), encode(tick(2)))],
        store,
    )  # fmt: skip
    assert list(out) == ["/clock"]
    reasons = {reason for (_, reason) in tr.drops.counts}
    assert tr.drops.total == 4 and {"undecodable", "wrong-type", "agent-mismatch"} <= reasons


# -- the bridge on a live bus, seen by a plain Zenoh subscriber ---------------------------------------


def _client(ep: str, credentials=None) -> zenoh.Session:
    return open_session("client", [ep], timeout=5, credentials=credentials)


def _wait(predicate, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


def _tokens(session: zenoh.Session, domain: int) -> list[str]:
    return [str(r.ok.key_expr) for r in session.liveliness().get(f"@ros2_lv/{domain}/**", timeout=1) if r.ok]


@pytest.mark.parametrize("secure", [False, True], ids=["open", "secured"])
def test_the_bridge_speaks_rmw_zenoh_to_a_plain_subscriber(store, secure, tmp_path, monkeypatch):
    """Secured: the router checks the run's access control, the bridge logs in as `ros2-bridge`
    and the plain subscriber as a ROS node (`ros2`), which sees the ROS graph and nothing of
    relink's keys, and cannot command a robot."""
    from zenoh.ext import HistoryConfig, declare_advanced_subscriber

    from deploy.ros2.bridge import run_bridge
    from protocol.transport.security import ACL_FILE, USERS_FILE, Credentials, write_secrets

    ep, domain = free_endpoint(), 7
    cred = {}
    guard: dict = {}
    if secure:
        monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))  # the domain the credentials open
        secrets = write_secrets(tmp_path / "secrets", KEYS.run, 1)
        guard = {"users_file": str(secrets / USERS_FILE), "acl": json.loads((secrets / ACL_FILE).read_text())}
        cred = {u: Credentials.load(secrets / f"{u}.cred") for u in ("world", "ros2-bridge", "ros2")}
    router = open_session("router", listen=[ep], **guard)
    world = Bus("fake-world", [ep], credentials=cred.get("world"))
    plain = _client(ep, cred.get("ros2"))
    relink_seen: list[str] = []
    commands: list[bytes] = []
    samples: list[tuple[str, bytes, bytes | None]] = []
    late_maps: list[bytes] = []
    bridge_exit: list[int] = []
    thread = None
    entities = []
    try:
        world.serve(KEYS.mission(), mission().to_bytes)
        world.serve(KEYS.map(), lambda: encode(snapshot()))

        def keep(s: zenoh.Sample) -> None:
            att = s.attachment.to_bytes() if s.attachment is not None else None
            samples.append((str(s.key_expr), s.payload.to_bytes(), att))

        entities.append(plain.declare_subscriber(f"{domain}/**", keep))
        entities.append(
            plain.declare_subscriber(f"{KEYS.root}/**", lambda s: relink_seen.append(str(s.key_expr)))
        )
        world.subscribe(KEYS.cmd(0), "any")
        bridge = {"domain": domain, "duration": 30, "credentials": cred.get("ros2-bridge")}
        thread = threading.Thread(
            target=lambda: bridge_exit.append(run_bridge((ep,), KEYS.run, **bridge)), daemon=True
        )
        thread.start()
        map_key = topic_key(domain, "/map", convert.MAP.msgtype, store.hash_rihs01(convert.MAP.msgtype))
        # the /map publisher is declared once the bridge has subscribed and fetched the map
        assert _wait(lambda: any("/MP/%/%/relink_bridge/%map/" in t for t in _tokens(plain, domain)))

        # transient local: a subscriber that comes after the map was published still gets it
        late = declare_advanced_subscriber(
            plain, map_key, lambda s: late_maps.append(s.payload.to_bytes()),
            history=HistoryConfig(detect_late_publishers=True),
        )  # fmt: skip
        entities.append(late)
        assert _wait(lambda: late_maps)

        for k in range(3):
            world.publish(KEYS.tick(), encode(tick(k)))
            world.publish(KEYS.obs(0), encode(observation(0, k)))
        world.publish(KEYS.obs(0), b"not msgpack")  # dropped, never fatal
        clock_key = topic_key(
            domain, "/clock", convert.CLOCK.msgtype, store.hash_rihs01(convert.CLOCK.msgtype)
        )
        assert _wait(lambda: sum(k == clock_key for k, _, _ in samples) == 3)
        tokens = _tokens(plain, domain)
        relink_heard = list(relink_seen)  # before its own put below, which its session hears locally
        plain.put(KEYS.cmd(0), b"go somewhere")
        time.sleep(0.3)
        d = world.recv(timeout=0.2)
        while d is not None:
            commands.append(d.payload) if d.key == KEYS.cmd(0) else None
            d = world.recv(timeout=0.2)
        world.publish(KEYS.end(), encode(end()))
        thread.join(timeout=15)
        assert not thread.is_alive() and bridge_exit == [0]
        # the bridge's last sample may still be on its way through the router
        assert _wait(lambda: any(key.startswith(f"{domain}/relink/chain/") for key, _, _ in samples))
    finally:
        for e in entities:
            e.undeclare()
        if thread is not None and thread.is_alive():  # let it end on its own: its duration is bounded
            thread.join(timeout=35)
        plain.close()
        world.close()
        router.close()

    if secure:  # a ROS node reads the trial only through the bridge, and says nothing to it
        assert relink_heard == [] and commands == []
    else:
        assert relink_heard and commands == [b"go somewhere"]  # the open bus: the check can fail
    zid = next(t.split("/")[2] for t in tokens if t.endswith("/NN/%/%/relink_bridge"))
    node = Node(domain, zid, "relink_bridge")
    assert node.token() in tokens
    for topic in (convert.MAP, convert.CLOCK, convert.pose_topic(0), convert.scan_topic(0)):
        h = store.hash_rihs01(topic.msgtype)
        expected = {node.publisher_token(i, topic.name, topic.msgtype, h, topic.qos) for i in range(1, 20)}
        assert len(expected & set(tokens)) == 1, topic  # one publisher, its entity id one of the node's

    clock = [(parse_attachment(att), payload) for key, payload, att in samples if key == clock_key]
    seqs = [seq for (seq, _, _), _ in clock]
    assert seqs == [1, 2, 3]  # numbered from 1 per publisher, as rmw_zenoh does
    now = time.time_ns()
    assert all(now - 60e9 < stamp <= now for (_, stamp, _), _ in clock)
    gids = {gid for (_, _, gid), _ in clock}
    assert len(gids) == 1 and len(next(iter(gids))) == 16
    assert [store.deserialize_cdr(p, convert.CLOCK.msgtype).clock.nanosec for _, p in clock] == [0, 2e8, 4e8]

    scan_key = topic_key(
        domain, "/robot0/scan", "sensor_msgs/msg/LaserScan", store.hash_rihs01("sensor_msgs/msg/LaserScan")
    )
    scans = [(parse_attachment(att), p) for key, p, att in samples if key == scan_key]
    assert [seq for (seq, _, _), _ in scans] == [1, 2, 3]
    assert {gid for (_, _, gid), _ in scans}.isdisjoint(gids)  # one GID per publisher
    assert store.deserialize_cdr(scans[0][1], "sensor_msgs/msg/LaserScan").ranges[0] == np.float32(1.5)
    assert store.deserialize_cdr(late_maps[0], convert.MAP.msgtype).info.width == 6


# -- a recording as a rosbag2 ------------------------------------------------------------------------


def record(path, samples: list[tuple[str, bytes]]) -> None:
    from deploy.recording import Recorder

    rec = Recorder(path)
    for i, (key, payload) in enumerate(samples):
        rec.write(key, payload, 1_000_000_000 + i * 1000)
    rec.close()


def test_a_recording_exports_as_a_rosbag2_that_rosbags_reads_back(tmp_path, store):
    from procs import relink
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.metadata import QosDurability

    rec, bag = tmp_path / "trial.mcap", tmp_path / "bag"
    samples = [(KEYS.mission(), mission().to_bytes()), (KEYS.map(), encode(snapshot()))]
    for k in range(4):
        samples += [(KEYS.tick(), encode(tick(k))), (KEYS.obs(0), encode(observation(0, k)))]
    samples += [(KEYS.obs(1), b"garbage on the bus"), (KEYS.end(), encode(end()))]
    record(rec, samples)
    p = relink("export", "--from", str(rec), "--rosbag2", str(bag))
    assert p.returncode == 0, p.stderr
    assert "18 messages on 6 topics" in p.stderr  # the garbage sample dropped

    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts == {
            "/map": 1,
            "/clock": 4,
            "/robot0/pose": 4,
            "/robot0/scan": 4,
            "/tf": 4,
            "/relink/chain": 1,
        }
        by_topic = {c.topic: c for c in reader.connections}
        assert by_topic["/map"].ext.offered_qos_profiles[0].durability == QosDurability.TRANSIENT_LOCAL
        stamps, clocks = [], []
        for conn, stamp, data in reader.messages(connections=[by_topic["/clock"]]):
            stamps.append(stamp)
            clocks.append(store.deserialize_cdr(data, conn.msgtype).clock.nanosec)
    assert clocks == [0, 200_000_000, 400_000_000, 600_000_000]
    assert stamps == sorted(stamps) and stamps[0] >= 1_000_000_000  # the recording's times


@pytest.mark.parametrize(
    "args, says",
    [
        (
            ["export", "--from", "/nonexistent/r.mcap", "--rosbag2", "/tmp/relink-no-bag"],
            "/nonexistent/r.mcap",
        ),
        (["export", "--from", "/nonexistent/r.mcap", "--rosbag2", "/"], "/: exists already"),
        (["ros2-bridge", "--domain", "-1"], "--domain -1: a ROS domain id is 0 or more"),
    ],
)
def test_bad_input_is_one_line(args, says):
    from procs import relink

    p = relink(*args)
    err = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(err) == 1 and says in err[0], p.stderr
