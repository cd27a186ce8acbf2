"""The Foxglove scene: relink's bus samples as foxglove-sdk messages, served live over the
SDK's WebSocket server and written into recordings beside the raw channels. No Foxglove app:
a websocket client and the MCAP readers stand in for it."""

from __future__ import annotations

import asyncio
import base64
import json
import math
import socket
import struct
import threading
import time

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory
from procs import ROOT, relink

from deploy.foxglove_live import FoxgloveError, LiveScene, parse_address
from deploy.foxglove_scene import GRID_FIELDS, SCHEMAS, TOPICS, Scene, grid_message, group_rgb
from deploy.inproc import Trace, run_trial, trial_world
from deploy.recording import Recorder, read_recording
from deploy.trials import generate
from protocol.codec import encode
from protocol.comms import BASE, comm_graph
from protocol.config import RunConfig
from protocol.grid import OccupancyGrid
from protocol.keys import Keys
from protocol.messages import (
    Fault,
    Frame,
    GroupPlan,
    LinkGraph,
    MapSnapshot,
    Packet,
    Tick,
    TrialEnd,
    WorldState,
)
from protocol.snapshot import packed
from world_sim.node import snapshot
from world_sim.scenario import mission_of
from world_sim.world import World

KEYS = Keys("fox")
T0 = 1_700_000_000_000_000_000  # ns


def snap_of(grid: OccupancyGrid, version: int = 0) -> bytes:
    rows, cols = grid.shape
    return encode(
        MapSnapshot(
            version=version,
            k=0,
            rows=rows,
            cols=cols,
            resolution=grid.resolution,
            origin=grid.origin,
            occupied=packed(grid),
        )
    )


def state(k: int, poses: dict[int, tuple[float, float]], **kw) -> bytes:
    body = [{"agent": a, "x": x, "y": y} for a, (x, y) in sorted(poses.items())]
    status = kw.pop("status", dict.fromkeys(poses, "active"))
    msg = WorldState(
        k=k,
        t=0.2 * k,
        max_ticks=100,
        poses=body,
        status=status,
        map_version=0,
        distance_m=0.0,
        groups=1,
        **kw,
    )
    return encode(msg)


def plan_frame(src: int, plan: GroupPlan) -> bytes:
    packet = Packet(src=src, k=plan.k, x=0.0, y=0.0, plan=plan)
    return encode(Frame(src=src, seq=0, k=plan.k, payload=encode(packet)))


_FACTORY, _IDS = DecoderFactory(), {}


def wire(msg):
    """An SDK message as a viewer reads it: its bytes decoded on its own schema (the SDK's
    message objects keep their fields to themselves)."""
    s = msg.get_schema()
    sid = _IDS.setdefault(s.name, len(_IDS) + 1)
    return _FACTORY.decoder_for("protobuf", Schema(id=sid, name=s.name, encoding=s.encoding, data=s.data))(
        msg.encode()
    )


def entities(update) -> dict:
    """A SceneUpdate's entities by id, as a viewer reads them."""
    return {e.id: e for e in wire(update).entities}


def decoded(factory: DecoderFactory, schema: Schema):
    return factory.decoder_for("protobuf", schema)


# -- the pure scene ----------------------------------------------------------------------
def test_the_map_becomes_a_grid_with_its_cells_size_and_corner():
    occ = np.zeros((4, 6), dtype=bool)
    occ[0, :] = True  # the row at y = origin
    occ[2, 5] = True
    grid = OccupancyGrid(occ, 0.25, (10.0, -3.0))
    msg = wire(grid_message(grid, T0))
    assert msg.column_count == 6 and msg.cell_stride == len(GRID_FIELDS) and msg.row_stride == 6 * 5
    assert msg.cell_size.x == msg.cell_size.y == 0.25
    assert (msg.pose.position.x, msg.pose.position.y) == (10.0, -3.0) and msg.frame_id == "map"
    assert [f.name for f in msg.fields] == list(GRID_FIELDS)
    cells = np.frombuffer(msg.data, dtype=np.uint8).reshape(4, 6, 5)
    assert (cells[..., 0] == occ).all()  # row-major, row = y, as in relink
    assert (cells[occ, 1:4] < 100).all() and (cells[~occ, 1:4] > 200).all()  # walls dark, floor light


def test_agents_carry_position_heading_id_and_their_groups_colour():
    scene = Scene(KEYS)
    start = {0: (10.0, 10.0), 1: (20.0, 10.0), 2: (60.0, 60.0)}
    scene.take(KEYS.state(), state(0, start), T0)
    scene.take(KEYS.radio_links(), encode(LinkGraph(k=1, edges=[(0, 1)])), T0)
    moved = {0: (10.0, 12.0), 1: (19.0, 10.0), 2: (60.0, 60.0)}
    out = dict(scene.take(KEYS.state(), state(1, moved), T0 + 1))
    agents = entities(out[TOPICS["agents"]])
    assert set(agents) == {"agent/0", "agent/1", "agent/2"}
    for a, (x, y) in moved.items():
        e = agents[f"agent/{a}"]
        sphere = e.spheres[0].pose.position
        assert (sphere.x, sphere.y) == (x, y) and e.texts[0].text == str(a)
        assert {kv.key: kv.value for kv in e.metadata}["k"] == "1"
    heading = {a: 2 * math.atan2(e.arrows[0].pose.orientation.z, e.arrows[0].pose.orientation.w) for a, e in
               ((a, agents[f"agent/{a}"]) for a in (0, 1))}  # fmt: skip
    assert heading[0] == pytest.approx(math.pi / 2) and abs(heading[1]) == pytest.approx(math.pi)
    rgb = {a: (e.spheres[0].color.r, e.spheres[0].color.g, e.spheres[0].color.b) for a, e in
           ((a, agents[f"agent/{a}"]) for a in (0, 1, 2))}  # fmt: skip
    assert rgb[0] == rgb[1] == pytest.approx(group_rgb(0)) and rgb[2] == pytest.approx(group_rgb(2))
    assert rgb[0] != pytest.approx(rgb[2])


def test_links_are_drawn_one_line_list_per_group_in_its_colour():
    scene = Scene(KEYS)
    scene.take(KEYS.state(), state(0, {0: (0.0, 0.0), 1: (5.0, 0.0), 2: (50.0, 0.0), 3: (55.0, 0.0)}), T0)
    scene.take(KEYS.radio_links(), encode(LinkGraph(k=1, edges=[(0, 1), (2, 3)])), T0)
    out = dict(
        scene.take(KEYS.state(), state(1, {0: (0.0, 0.0), 1: (5.0, 0.0), 2: (50.0, 0.0), 3: (55.0, 0.0)}), T0)
    )
    (links,) = wire(out[TOPICS["links"]]).entities
    by_colour = {(ln.color.r, ln.color.g, ln.color.b): [(p.x, p.y) for p in ln.points] for ln in links.lines}
    assert len(by_colour) == 2
    first = [v for k, v in by_colour.items() if k == pytest.approx(group_rgb(0))]
    second = [v for k, v in by_colour.items() if k == pytest.approx(group_rgb(2))]
    assert first == [[(0.0, 0.0), (5.0, 0.0)]] and second == [[(50.0, 0.0), (55.0, 0.0)]]


def test_each_groups_plan_shows_its_goals_and_the_bases_group_the_chain():
    from protocol.mission import Mission

    trial = RunConfig(seed=8, strategy="full")
    mission = mission_of(generate(trial_world(trial), trial), trial)
    scene = Scene(KEYS)
    scene.take(KEYS.mission(), mission.to_bytes(), T0)
    assert isinstance(scene.mission, Mission)
    bx, by = mission.base
    poses = {0: (bx + 3, by), 1: (bx + 6, by), 2: (90.0, 90.0)}
    scene.take(KEYS.radio_links(), encode(LinkGraph(k=1, edges=[(BASE, 0), (0, 1)])), T0)
    goals = {0: (bx + 20, by), 1: (bx + 40, by), 2: (bx + 60, by)}
    ours = GroupPlan(leader=0, k=3, digest="d", ok=True, goals=goals, order=[0, 1, 2])
    theirs = GroupPlan(leader=2, k=3, digest="e", ok=True, goals={2: (91.0, 91.0)}, order=[2])
    scene.take(KEYS.radio_tx(1), plan_frame(1, ours), T0)
    scene.take(KEYS.radio_tx(2), plan_frame(2, theirs), T0)
    out = dict(scene.take(KEYS.state(), state(3, poses), T0))
    shown = entities(out[TOPICS["goals"]])
    assert set(shown) == {"goals/0", "goals/2"}
    cubes = [(c.pose.position.x, c.pose.position.y, c.color.a) for c in shown["goals/0"].cubes]
    assert [(x, y) for x, y, _ in cubes] == [goals[0], goals[1], goals[2]]
    assert cubes[0][2] > 0.5 > cubes[2][2]  # agent 2's goal is a prediction: it is in the other group
    (chain,) = wire(out[TOPICS["chain"]]).entities
    assert [(p.x, p.y) for p in chain.lines[0].points] == [mission.base, goals[0], goals[1], goals[2]]


def test_faults_drops_and_the_end_are_logged():
    scene = Scene(KEYS)
    tick = Tick(k=4, t=0.8, poses=[], map_version=0, faults=[Fault(kind="door-close", door="d1", k=4)])
    (topic, log) = scene.take(KEYS.tick(), encode(tick), T0)[0]
    log = wire(log)
    assert topic == TOPICS["log"] and "door-close" in log.message and "door=d1" in log.message
    counters = {"0>1": {"sent": 5, "delivered": 3, "loss": 2}}
    (topic, log) = scene.take(KEYS.radio_links(), encode(LinkGraph(k=5, edges=[], counters=counters)), T0)[0]
    log = wire(log)
    assert topic == TOPICS["log"] and "2 loss" in log.message
    assert scene.take(KEYS.radio_links(), encode(LinkGraph(k=6, edges=[], counters=counters)), T0) == []
    counters["0>1"]["jam"] = 1
    (_, log) = scene.take(KEYS.radio_links(), encode(LinkGraph(k=7, edges=[], counters=counters)), T0)[0]
    assert wire(log).message.endswith("1 jam") and wire(log).level == 3  # warning


def test_bad_payloads_are_counted_and_change_nothing():
    scene = Scene(KEYS)
    scene.take(KEYS.state(), state(0, {0: (1.0, 2.0)}), T0)
    bad = [
        (KEYS.state(), b"\xc1 not msgpack"),
        (KEYS.map(), encode(LinkGraph(k=1, edges=[]))),
        (KEYS.radio_tx(0), encode(Frame(src=0, seq=0, k=0, payload=b"\xc1"))),
        (KEYS.radio_tx(0), encode(Frame(src=0, seq=0, k=0, payload=b"\x81\xa4plan\x01"))),
        (KEYS.mission(), b"garbage"),
    ]
    said = [scene.take(key, payload, T0) for key, payload in bad]
    assert scene.bad == len(bad) and scene.poses == {0: (1.0, 2.0)} and scene.plans == {}
    assert [len(out) for out in said] == [1, 1, 1, 0, 1]  # one log line a key, the first time
    assert all(
        topic == TOPICS["log"] and "do not decode" in wire(m).message for out in said for topic, m in out
    )
    assert scene.take(KEYS.state(), b"\xc1", T0) == [] and scene.bad == len(bad) + 1


# -- a short in-process trial, as the bus carries it -----------------------------------
@pytest.fixture(scope="module")
def trial():
    """The samples of a short in-process trial (Full, seed 8, 3 s) in the order a monitor sees
    them: mission, map, then per tick the world's state and the radio's links, then the end."""
    config = RunConfig(seed=8, strategy="full", time_limit=3)
    scenario = generate(trial_world(config), config)
    trace = Trace()
    result = run_trial(config, scenario=scenario, trace=trace)
    world = World(scenario, config)
    world.reset()
    mission = mission_of(scenario, config)
    samples = [(KEYS.mission(), mission.to_bytes()), (KEYS.map(), encode(snapshot(world)))]
    for k, positions in enumerate(trace.positions):
        poses = dict(enumerate(positions))
        adj = comm_graph(world.truth, {**poses, BASE: mission.base}, config.team.c_range)
        edges = sorted((a, b) for a in adj for b in adj[a] if a < b)
        samples.append((KEYS.radio_links(), encode(LinkGraph(k=k, edges=edges))))
        samples.append((KEYS.state(), state(k, poses)))
    samples.append((KEYS.end(), encode(TrialEnd(result=result))))
    return samples, world.truth, np.asarray(trace.positions)


def _ws_frames(port: int, feed, seconds: float = 8.0) -> tuple[list[dict], list[tuple[int, bytes]]]:
    """Connect as the Foxglove app does, subscribe to every channel, run `feed` in a thread
    and gather what the server sends: its advertised channels and the message frames."""
    import websockets

    async def client():
        uri = f"ws://127.0.0.1:{port}"
        async with websockets.connect(uri, subprotocols=["foxglove.sdk.v1"], max_size=None) as ws:
            assert ws.subprotocol == "foxglove.sdk.v1"
            channels, frames, feeder = [], [], None
            deadline = time.monotonic() + seconds
            while time.monotonic() < deadline:
                try:
                    msg = await asyncio.wait_for(ws.recv(), timeout=0.5)
                except TimeoutError:
                    if feeder is not None and not feeder.is_alive():
                        break
                    continue
                except websockets.ConnectionClosed:  # the monitor stops its server at the trial's end
                    break
                if isinstance(msg, str):
                    op = json.loads(msg)
                    if op["op"] == "advertise":
                        channels += op["channels"]
                        subs = [{"id": c["id"], "channelId": c["id"]} for c in op["channels"]]
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                        if feeder is None and len(channels) == len(TOPICS):
                            await asyncio.sleep(0.3)  # let the server take the subscriptions
                            feeder = threading.Thread(target=feed)
                            feeder.start()
                elif msg[0] == 1:  # message data: opcode, subscription id, log time, payload
                    (sub,) = struct.unpack_from("<I", msg, 1)
                    frames.append((sub, bytes(msg[13:])))
            if feeder is not None:
                feeder.join()
            return channels, frames

    return asyncio.run(client())


def topics_and_messages(channels: list[dict], frames: list[tuple[int, bytes]]) -> list[tuple[str, object]]:
    """The frames a client received, decoded with the schemas the server advertised."""
    factory = DecoderFactory()
    decoders = {
        c["id"]: decoded(
            factory,
            Schema(id=c["id"], name=c["schemaName"], encoding="protobuf", data=base64.b64decode(c["schema"])),
        )
        for c in channels
    }
    topic_of = {c["id"]: c["topic"] for c in channels}
    return [(topic_of[sub], decoders[sub](data)) for sub, data in frames]


def test_a_websocket_client_sees_the_channels_and_receives_the_trial(trial):
    samples, truth, positions = trial
    server = LiveScene("127.0.0.1", 0)
    scene = Scene(KEYS)

    def feed():
        for key, payload in samples:
            server.publish(scene.take(key, payload, time.time_ns()), time.time_ns())
            time.sleep(0.005)

    try:
        channels, frames = _ws_frames(server.port, feed)
    finally:
        server.close()
    advertised = {c["topic"]: c for c in channels}
    assert {t: c["schemaName"] for t, c in advertised.items()} == {TOPICS[w]: SCHEMAS[w] for w in TOPICS}
    assert all(c["encoding"] == "protobuf" for c in channels)
    got = topics_and_messages(channels, frames)
    grids = [m for t, m in got if t == TOPICS["map"]]
    assert grids and grids[0].column_count == truth.shape[1]
    cells = np.frombuffer(grids[0].data, dtype=np.uint8)[:: len(GRID_FIELDS)]
    assert (cells.reshape(truth.shape) == truth.occupied).all()
    ticks = [m for t, m in got if t == TOPICS["agents"]]
    assert len(ticks) == len(positions)  # a frame per tick, none lost
    last = {e.id: (e.spheres[0].pose.position.x, e.spheres[0].pose.position.y) for e in ticks[-1].entities}
    assert [last[f"agent/{a}"] for a in range(positions.shape[1])] == [tuple(p) for p in positions[-1]]
    logs = [m.message for t, m in got if t == TOPICS["log"]]
    assert any(m.startswith("trial over: timeout") for m in logs)


def test_the_recording_holds_the_scene_beside_the_raw_channels(tmp_path, trial):
    samples, truth, positions = trial
    rec = tmp_path / "r.mcap"
    recorder = Recorder(rec)
    for i, (key, payload) in enumerate(samples):
        recorder.write(key, payload, T0 + i * 1000)
    recorder.close()
    play = read_recording(rec)  # the raw channels read as before
    assert (play.positions == positions).all() and (play.truth.occupied == truth.occupied).all()
    with open(rec, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        schema_of = {c.topic: summary.schemas.get(c.schema_id) for c in summary.channels.values()}
        for key in {k for k, _ in samples}:
            assert schema_of[key] is None  # raw msgpack, schemaless as before
        scene_topics = {t: s.name for t, s in schema_of.items() if s is not None}
        assert scene_topics == {TOPICS[w]: SCHEMAS[w] for w in TOPICS}
        grids, agents = [], {}
        for _, channel, _, msg in reader.iter_decoded_messages(topics=[TOPICS["map"], TOPICS["agents"]]):
            if channel.topic == TOPICS["map"]:
                grids.append(msg)
            else:
                k = {kv.key: kv.value for kv in msg.entities[0].metadata}["k"]
                agents[int(k)] = [
                    (e.spheres[0].pose.position.x, e.spheres[0].pose.position.y) for e in msg.entities
                ]
    (grid,) = grids
    rows = len(grid.data) // grid.row_stride
    assert (rows, grid.column_count) == play.truth.shape and grid.cell_size.x == play.truth.resolution
    occupied = np.frombuffer(grid.data, dtype=np.uint8)[:: len(GRID_FIELDS)].reshape(rows, grid.column_count)
    assert (occupied == play.truth.occupied).all()
    assert np.array_equal(np.asarray([agents[k] for k in sorted(agents)]), play.positions)


# -- the user's side -------------------------------------------------------------------
def test_foxglove_addresses_parse_or_say_what_to_give():
    assert parse_address("127.0.0.1:8765") == ("127.0.0.1", 8765)
    assert parse_address("9000") == ("127.0.0.1", 9000)
    assert parse_address("[::1]:9000") == ("::1", 9000)
    for bad in ("host", "host:port", "1.2.3.4:70000", ""):
        with pytest.raises(FoxgloveError, match="give HOST:PORT"):
            parse_address(bad)


def test_a_port_in_use_is_refused_in_one_line():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(FoxgloveError, match=f"127.0.0.1:{port}: cannot serve there"):
            LiveScene("127.0.0.1", port)


@pytest.mark.e2e
def test_monitor_foxglove_on_a_taken_port_exits_2_with_one_line():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        p = relink("monitor", "--foxglove", f"127.0.0.1:{port}", timeout=60)
    assert p.returncode == 2
    (line,) = p.stderr.strip().splitlines()
    assert line.startswith(f"relink: error: --foxglove 127.0.0.1:{port}: cannot serve there: ")
    assert "Address already in use" in line


def test_the_layout_picture_is_drawn_from_the_scene_channels(tmp_path, trial):
    from deploy.foxglove_layout import draw_layout, read_scene

    samples, _, positions = trial
    rec = tmp_path / "r.mcap"
    recorder = Recorder(rec)
    for i, (key, payload) in enumerate(samples):
        recorder.write(key, payload, T0 + i * 1000)
    recorder.close()
    scene = read_scene(rec)
    last = [
        (e.spheres[0].pose.position.x, e.spheres[0].pose.position.y)
        for e in scene.latest[TOPICS["agents"]].entities
    ]
    assert last == [tuple(p) for p in positions[-1]]
    assert scene.logs[-1].message.startswith("trial over:")
    out = draw_layout(rec, tmp_path / "layout.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_shipped_layout_shows_the_scene_topics_on_the_map_frame():
    layout = json.loads((ROOT / "docs" / "foxglove-layout.json").read_text())
    (three_d,) = [v for k, v in layout["configById"].items() if k.startswith("3D!")]
    (logs,) = [v for k, v in layout["configById"].items() if k.startswith("RosOut!")]
    assert three_d["followTf"] == "map" and logs["topicToRender"] == TOPICS["log"]
    assert set(three_d["topics"]) == {t for w, t in TOPICS.items() if w != "log"}


def test_the_server_speaks_the_sdk_subprotocol_only():
    """What docs/foxglove.md tells users of older clients."""
    import websockets

    server = LiveScene("127.0.0.1", 0)

    async def offer(protocol: str) -> str:
        try:
            async with websockets.connect(f"ws://127.0.0.1:{server.port}", subprotocols=[protocol]) as ws:
                return ws.subprotocol
        except websockets.InvalidStatus as exc:
            return f"HTTP {exc.response.status_code}"

    try:
        assert asyncio.run(offer("foxglove.sdk.v1")) == "foxglove.sdk.v1"
        assert asyncio.run(offer("foxglove.websocket.v1")) == "HTTP 400"
    finally:
        server.close()


@pytest.mark.e2e
def test_monitor_foxglove_serves_what_it_hears_on_the_bus(trial, tmp_path):
    """The monitor itself: a router session in this process serves the mission and map and
    publishes the trial; `run_monitor --foxglove` (a thread) feeds a websocket client."""
    from deploy.monitor import run_monitor
    from protocol.transport.bus import Bus
    from protocol.transport.session import free_loopback_endpoint

    samples, truth, positions = trial
    ep = free_loopback_endpoint()
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with Bus("test-router", mode="router", listen=[ep]) as router:
        served = dict(samples[:2])
        for key, payload in served.items():
            router.serve(key, lambda payload=payload: payload)
        rec = tmp_path / "m.mcap"
        args = ((ep,), KEYS.run)
        kwargs = {"plain": True, "duration": 30.0, "foxglove": ("127.0.0.1", port), "record": rec}
        monitor = threading.Thread(target=run_monitor, args=args, kwargs=kwargs)
        monitor.start()
        try:
            for _ in range(100):  # the server is up once the monitor has made it
                with socket.socket() as probe:
                    if probe.connect_ex(("127.0.0.1", port)) == 0:
                        break
                time.sleep(0.1)

            def feed():
                time.sleep(3.0)  # the monitor joins the bus after its server is up, then fetches
                for key, payload in samples[2:]:
                    router.publish(key, payload)
                    time.sleep(0.01)

            channels, frames = _ws_frames(port, feed, seconds=20.0)
        finally:
            monitor.join(timeout=30)
    assert not monitor.is_alive()  # it left at the end of the trial
    topic_of = {c["id"]: c["topic"] for c in channels}
    seen = [topic_of[sub] for sub, _ in frames]
    assert seen.count(TOPICS["agents"]) == len(positions) and TOPICS["map"] in seen
    assert (read_recording(rec).positions == positions).all()


@pytest.mark.e2e
def test_relink_run_foxglove_serves_the_trial_it_runs():
    """`relink run --foxglove` as a user types it (on the wall clock, so a viewer keeps up): a
    client that connects as the run starts sees the channels, the map, the agents per tick and
    the trial's end in the log; the server goes with the run."""
    from procs import start

    from protocol.transport.session import free_loopback_endpoint

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    trial = ("--seed", "8", "--strategy", "full", "--time-limit", "3", "--realtime", "1")
    bus = ("--insecure", "--listen", free_loopback_endpoint())
    run = start("run", *trial, *bus, "--foxglove", f"127.0.0.1:{port}")
    try:
        for _ in range(300):
            with socket.socket() as probe:
                if probe.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.05)
        channels, frames = _ws_frames(port, lambda: run.wait(timeout=120), seconds=120.0)
    finally:
        run.kill() if run.poll() is None else None
        out, err = run.communicate(timeout=30)
    assert run.returncode == 0, err
    assert f"Foxglove: open connection ws://127.0.0.1:{port}" in err
    assert {c["topic"] for c in channels} == set(TOPICS.values())
    got = topics_and_messages(channels, frames)
    assert any(t == TOPICS["map"] for t, _ in got)
    assert len([m for t, m in got if t == TOPICS["agents"]]) >= 10  # 15 ticks in 3 s on the wall clock
    assert any(m.message.startswith("trial over: timeout") for t, m in got if t == TOPICS["log"])
