"""The distributed system end to end: every process a real OS process over Zenoh on loopback
(a free port per test, no multicast scouting), against the in-process reference."""

from __future__ import annotations

import json

import pytest
from procs import free_endpoint, processes_of, relink, start, without_wall

from deploy.recording import read_recording
from protocol.codec import decode
from protocol.comms import BASE, comm_graph
from protocol.messages import LinkGraph, MapSnapshot, Tick


@pytest.mark.e2e
@pytest.mark.parametrize("strategy, seed, loss", [("search", 75, "0"), ("pred", 8, "0.3")])
def test_distributed_run_equals_the_in_process_run(strategy, seed, loss, tmp_path):
    """Also on a lossy radio: both draw the losses from a generator of the trial's seed. (Full
    and Pred on seed 8 without loss are compared with the in-process run by the garbage test, the
    router-outage test and the two-host test, each on a distributed run of its own.)"""
    ep = free_endpoint()
    args = ("--seed", str(seed), "--strategy", strategy, "--json", "--loss", loss)
    dist = relink("run", *args, "--listen", ep)
    assert dist.returncode == 0, dist.stderr
    inproc = relink("run", "--inproc", *args)
    assert inproc.returncode == 0, inproc.stderr
    a, b = json.loads(dist.stdout), json.loads(inproc.stdout)
    assert without_wall(a) == without_wall(b)
    assert a["ticks"] > 1


@pytest.mark.e2e
def test_recording_plays_back_into_the_same_figure(tmp_path):
    ep, run_dir, rec = free_endpoint(), tmp_path / "run", tmp_path / "trial.mcap"
    p = relink(
        "run",
        "--seed",
        "8",
        "--strategy",
        "full",
        "--listen",
        ep,
        "--out",
        str(run_dir),
        "--record",
        str(rec),
    )
    assert p.returncode == 0, p.stderr
    assert (run_dir / "logs" / "world.log").exists() and (run_dir / "logs" / "agent-6.log").exists()
    a, b = tmp_path / "from-recording.png", tmp_path / "from-run.png"
    assert relink("plot", "--from", str(rec), "--out", str(a)).returncode == 0
    assert relink("plot", "--run", str(run_dir), "--out", str(b)).returncode == 0
    assert a.read_bytes() == b.read_bytes()
    play = read_recording(rec)
    result = json.loads((run_dir / "result.json").read_text())
    # the world cannot judge `solvable` (that needs the planner): the launcher adds it
    expected = without_wall(result) | {"faults": [], "solvable": None}
    assert play.result.model_dump(exclude={"wall_s"}) == expected
    assert play.positions.shape == (result["ticks"] + 1, 7, 2)


def _linking_door(seed: int) -> str | None:
    """An open door of this trial whose closing cuts a radio link at the start."""
    from deploy.inproc import trial_world
    from deploy.trials import generate
    from protocol.config import RunConfig
    from world_sim.scenario import MapState

    config = RunConfig(seed=seed, strategy="full")
    sc = generate(trial_world(config), config)
    positions = {i: p for i, p in enumerate(sc.agents)} | {BASE: sc.world.base}
    state = sc.initial_state
    for ev in sc.events:
        state = state.apply(ev)
    before = comm_graph(sc.grid_of(state), positions, config.team.c_range)
    for name, is_open in sorted(state.door_open.items()):
        if is_open:
            shut = MapState({**state.door_open, name: False}, state.obstacles)
            if comm_graph(sc.grid_of(shut), positions, config.team.c_range) != before:
                return name
    return None


@pytest.mark.e2e
def test_door_close_changes_what_the_radio_lets_through(tmp_path):
    seed = next(s for s in range(8, 30) if _linking_door(s) is not None)
    door = _linking_door(seed)
    timeline = tmp_path / "faults.yaml"
    timeline.write_text(f"faults:\n  - {{t: 0.0, kind: door-close, door: {door}}}\n")
    ep, rec = free_endpoint(), tmp_path / "trial.mcap"
    p = relink(
        "run", "--seed", str(seed), "--strategy", "pred", "--listen", ep, "--faults", str(timeline),
        "--record", str(rec), "--json", "--time-limit", "6",
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    result = json.loads(p.stdout)
    assert [(f["kind"], f["detail"]) for f in result["faults"]] == [("door-close", f"door={door}")]

    from mcap.reader import make_reader

    from protocol.snapshot import grid_of

    ticks, links, maps = {}, {}, {}
    with open(rec, "rb") as fh:
        for _, ch, msg in make_reader(fh).iter_messages():
            if ch.topic.endswith("/sim/tick"):
                t = decode(msg.data, Tick)
                ticks[t.k] = t
            elif ch.topic.endswith("/radio/links"):
                g = decode(msg.data, LinkGraph)
                links[g.k] = g
            elif ch.topic.endswith("/sim/map"):
                m = decode(msg.data, MapSnapshot)
                maps[m.version] = grid_of(m)
    assert len(maps) == 2, "the door's closing publishes a new true map"
    before, after = sorted(maps)
    base = read_recording(rec).base
    cut = 0
    assert len(links) >= 25
    for k, g in sorted(links.items()):
        t = ticks[k]
        pos = {a.agent: (a.x, a.y) for a in t.poses} | {BASE: base}
        adj = comm_graph(maps[t.map_version], pos, 30.0)
        assert g.edges == sorted((a, b) for a in adj for b in adj[a] if a < b)  # the map of this tick
        if t.map_version == after:
            cut += adj != comm_graph(maps[before], pos, 30.0)
    assert cut > 0  # and with the door open some of them would have heard each other


def test_door_close_cuts_a_link_in_the_radio_core():
    """The radio filters on the map it is given: closing a door between two nodes cuts them."""
    from deploy.inproc import trial_world
    from deploy.trials import generate
    from protocol.config import RunConfig
    from protocol.messages import Fault, Frame
    from radio.model import Radio
    from world_sim.world import World

    seed = next(s for s in range(8, 30) if _linking_door(s) is not None)
    door = _linking_door(seed)
    config = RunConfig(seed=seed, strategy="pred")
    sc = generate(trial_world(config), config)
    world = World(sc, config)
    world.reset()
    positions = dict(world.positions) | {BASE: sc.world.base}
    frames = [Frame(src=n, seq=0, k=0, payload=b"x") for n in positions]
    radio = Radio(config.team.c_range)
    before, _ = radio.step(1, frames, positions, world.truth)
    world.inject(Fault(kind="door-close", door=door))
    world.step({})
    after, graph = radio.step(2, frames, positions, world.truth)
    heard = {n: {f.src for f in v} for n, v in before.items()}
    heard_after = {n: {f.src for f in v} for n, v in after.items()}
    assert heard != heard_after
    assert all(heard_after[n] <= heard[n] for n in heard)  # closing a door only takes links away
    assert world.result(seed, "pred", None, 0.0).faults[0].kind == "door-close"
    assert graph.edges == sorted((a, b) for a in heard_after for b in heard_after[a] if a < b)


@pytest.mark.e2e
def test_monitor_sees_the_ticks_and_agents_of_a_running_system(tmp_path):
    ep, secrets = free_endpoint(), tmp_path / "secrets"
    assert relink("secrets", str(secrets)).returncode == 0  # credentials made before the run
    cred = str(secrets / "monitor.cred")
    mon = start("monitor", "--connect", ep, "--credentials", cred, "--plain", "--duration", "90")
    run_args = ["--seed", "8", "--strategy", "full", "--listen", ep, "--secrets", str(secrets), "--json"]
    run = start("run", *run_args)
    try:
        out, err = run.communicate(timeout=120)
        mon_out, mon_err = mon.communicate(timeout=30)
    finally:
        for p in (run, mon):
            if p.poll() is None:
                p.kill()
    assert run.returncode == 0, err
    lines = [ln for ln in mon_out.splitlines() if ln.startswith("tick ")]
    assert len(lines) > 20, mon_out + mon_err
    ks = [int(ln.split()[1]) for ln in lines]
    assert ks == sorted(ks) and len(set(ks)) == len(ks)
    assert all(" agents 7 " in ln for ln in lines)
    assert ks[-1] == json.loads(out)["ticks"]
    assert ks[0] == 0  # attached before the run started, it saw every tick
    assert "SUCCESS" in mon_out  # the monitor printed the result it saw on sim/end


@pytest.mark.e2e
def test_an_injected_agent_kill_leaves_the_run_going_without_it(tmp_path):
    timeline = tmp_path / "faults.yaml"
    timeline.write_text("faults:\n  - {t: 2.0, kind: agent-kill, agent: 3}\n")
    ep = free_endpoint()
    p = relink(
        "run", "--seed", "8", "--strategy", "pred", "--listen", ep, "--faults", str(timeline), "--json",
        "--time-limit", "8",
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    result = json.loads(p.stdout)
    kinds = [f["kind"] for f in result["faults"]]
    assert kinds[0] == "agent-kill" and "agent-dead" in kinds and "radio-off" in kinds
    assert result["ticks"] == 40 and result["status"] == "timeout"
    assert processes_of(ep) == []


def test_the_world_waits_longer_for_a_bigger_team_to_come_up():
    """An agent plans its deployment before it says it is up: 50 agents on 400 x 400 took 2.8 s
    a piece here (70 s of 2 cores), plus about a second of imports each; 7 agents keep at least
    the 90 s they had."""
    from deploy.launcher import LaunchOptions, startup_allowance

    assert LaunchOptions().startup_s is None  # the launcher then asks startup_allowance
    assert startup_allowance(7) >= 90.0
    assert startup_allowance(50) >= 50 * 2.8 / 2 + 50 * 1.0 / 2
