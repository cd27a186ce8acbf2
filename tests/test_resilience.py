"""The distributed system under bad input and process faults, end to end: real processes on
loopback, each test on its own free port, and no process left behind."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

import pytest
from procs import ROOT, free_endpoint, processes_of, relink, start, without_wall

pytestmark = pytest.mark.e2e  # every test runs a distributed trial


def test_garbage_on_every_key_changes_nothing(tmp_path):
    """Garbage on every key of a running trial (an open bus: with security on the router would
    refuse it): the result is the in-process one, no process crashes or logs a traceback, and
    each node logs a kind of garbage once, however much of it comes."""
    ep, out = free_endpoint(), tmp_path / "run"
    run = start(
        "run", "--insecure", "--seed", "8", "--strategy", "full", "--json", "--listen", ep, "--out", str(out)
    )
    junk = subprocess.Popen(
        [sys.executable, str(ROOT / "tests" / "garbage_publisher.py"), ep, "default", "150"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        run_out, run_err = run.communicate(timeout=240)
        junk_out, junk_err = junk.communicate(timeout=30)
    finally:
        for p in (run, junk):
            if p.poll() is None:
                p.kill()
    assert run.returncode == 0, run_err
    assert "bus secured" not in run_err  # an open bus gives the in-process result as a secured one does
    assert junk.returncode == 0, junk_err
    sent = int(junk_out.split()[-1])
    assert sent > 1000, junk_out
    inproc = relink("run", "--inproc", "--seed", "8", "--strategy", "full", "--json")
    assert without_wall(json.loads(run_out)) == without_wall(json.loads(inproc.stdout))
    logs = {p.name: p.read_text() for p in (out / "logs").glob("*.log")}
    assert len(logs) == 11  # router, world, radio, base, 7 agents
    for name, text in logs.items():
        assert "Traceback" not in text, f"{name}:\n{text[-2000:]}"
        assert len(text.splitlines()) < 100, f"{name} floods its log:\n{text[:3000]}"
    for name in ("world.log", "radio.log", "agent-0.log", "base.log"):
        assert "dropping" in logs[name], name  # the garbage reached it and was dropped
    assert processes_of(ep) == []


def _started(logs: Path, timeout: float = 90) -> None:
    world_log = logs / "world.log"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and "tick 0" not in (
        world_log.read_text() if world_log.exists() else ""
    ):
        time.sleep(0.2)
    assert "tick 0" in world_log.read_text()


def _pid_of(ep: str, *argv: str) -> int:
    marker = b"\x00".join(a.encode() for a in argv) + b"\x00"
    pids = [p for p in processes_of(ep) if marker in Path(f"/proc/{p}/cmdline").read_bytes()]
    assert len(pids) == 1, pids
    return pids[0]


def _logged_at(log: Path, text: str) -> float:
    """The wall time of the first line of `log` that holds `text` (the logging timestamp)."""
    for line in log.read_text().splitlines():
        if text in line:
            stamp = datetime.strptime(line[:23], "%Y-%m-%d %H:%M:%S,%f")
            return stamp.timestamp()
    raise AssertionError(f"{text!r} not in {log}")


def _gone(ep: str, within: float) -> list[int]:
    deadline = time.monotonic() + within
    while processes_of(ep) and time.monotonic() < deadline:
        time.sleep(0.1)
    return processes_of(ep)


def test_an_agent_killed_is_seen_dead_and_the_trial_goes_on_without_it(tmp_path):
    """SIGKILL to agent 3: the world sees it gone within 2 s by its liveliness, leaves it where
    it stopped with its radio off and no longer counts it as a relay; the others find it
    silent, replan without it and form the chain with the six left (six suffice on seed 12,
    whose 500-700 ticks let the kill land mid-trial however fast the machine)."""
    ep, out, rec = free_endpoint(), tmp_path / "run", tmp_path / "trial.mcap"
    run = start("run", "--seed", "12", "--strategy", "pred", "--listen", ep, "--out", str(out), "--json",
                "--time-limit", "300", "--record", str(rec))  # fmt: skip
    try:
        _started(out / "logs")
        time.sleep(1.0)
        os.kill(_pid_of(ep, "--id", "3"), signal.SIGKILL)
        killed_at = time.time()
        run_out, run_err = run.communicate(timeout=240)
    finally:
        if run.poll() is None:
            run.kill()
    assert run.returncode == 0, run_err
    assert "agent-3 was killed by signal 9; the trial goes on without it" in run_err
    seen = _logged_at(out / "logs" / "world.log", "agent 3 is gone")
    assert seen - killed_at < 2.0
    result = json.loads(run_out)
    assert result["status"] == "success"
    assert [f["kind"] for f in result["faults"]] == ["agent-dead", "radio-off"]
    assert 3 not in [link["agent"] for link in result["chain"]]
    dead_at = result["faults"][0]["k"]

    from mcap.reader import make_reader

    from protocol.codec import decode
    from protocol.messages import LinkGraph, WorldState

    where, links_to_3, ticks = set(), 0, 0
    with open(rec, "rb") as fh:
        for _, ch, msg in make_reader(fh).iter_messages():
            if ch.topic.endswith("/sim/state"):
                st = decode(msg.data, WorldState)
                if st.k > dead_at:
                    ticks += 1
                    where.add(next((p.x, p.y) for p in st.poses if p.agent == 3))
                    assert st.dead == [3]
            elif ch.topic.endswith("/radio/links"):
                g = decode(msg.data, LinkGraph)
                links_to_3 += g.k > dead_at + 1 and any(3 in e for e in g.edges)
    assert ticks > 50 and len(where) == 1  # the trial went on; agent 3 stayed where it stopped
    assert links_to_3 == 0  # its radio is off
    assert _gone(ep, 10) == []


def test_an_agent_that_never_starts_is_lost_when_the_startup_runs_out(tmp_path):
    """One process at a time, as on several hosts, and agent 6 never started (a bad --connect,
    say): the world waits its --startup, then starts without it and prints a result."""
    ep = free_endpoint()
    common = ["--connect", ep]
    procs = [start("router", "--listen", ep)]
    try:
        time.sleep(0.5)
        world = start(
            "world", "--seed", "8", "--strategy", "pred", "--startup", "6", "--time-limit", "10", *common
        )
        procs.append(world)
        procs += [start("radio", *common), start("base", *common)]
        procs += [start("agent", "--id", str(i), *common) for i in range(6)]
        out, err = world.communicate(timeout=180)
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            p.communicate(timeout=30)
    assert world.returncode == 0, err
    assert "agent 6 is not up after 6 s: the trial starts without it" in err
    result = json.loads(out)
    assert result["ticks"] > 0
    assert [(f["kind"], f["detail"]) for f in result["faults"]] == [
        ("agent-dead", "agent=6"),
        ("radio-off", "agent=6"),
    ]


def test_the_world_dying_ends_the_run_and_everyone_exits_on_their_own(tmp_path):
    ep, out = free_endpoint(), tmp_path / "run"
    run = start(
        "run", "--seed", "8", "--strategy", "pred", "--listen", ep, "--realtime", "1", "--out", str(out)
    )
    try:
        _started(out / "logs")
        os.kill(_pid_of(ep, "world"), signal.SIGKILL)
        killed = time.monotonic()
        _, err = run.communicate(timeout=60)
        left = _gone(ep, max(0.0, 5.0 - (time.monotonic() - killed)))
    finally:
        if run.poll() is None:
            run.kill()
    assert left == []
    assert run.returncode == 2
    assert "world was killed by signal 9 before the trial ended" in err
    assert [line for line in err.splitlines() if line.startswith("relink: error")] == err.splitlines()[-1:]
    assert "Traceback" not in err
    for name in ("radio", "base", "agent-0", "agent-6"):
        assert "the world process is gone" in (out / "logs" / f"{name}.log").read_text(), name


def test_a_stopped_agent_is_caught_by_its_heartbeat_and_rejoins_when_it_runs_again(tmp_path):
    """SIGSTOP keeps the agent's connection and liveliness token up: only its heartbeat stops.
    The world stops waiting for it within its hang limit (2 s) instead of stalling every tick,
    and takes it back once it runs again (SIGCONT)."""
    ep, out = free_endpoint(), tmp_path / "run"
    run = start("run", "--seed", "8", "--strategy", "full", "--listen", ep, "--out", str(out), "--json",
                "--realtime", "2", "--time-limit", "150")  # fmt: skip
    world_log = out / "logs" / "world.log"
    try:
        _started(out / "logs")
        time.sleep(1.0)
        pid = _pid_of(ep, "--id", "3")
        os.kill(pid, signal.SIGSTOP)
        stopped_at = time.time()
        time.sleep(5.0)
        os.kill(pid, signal.SIGCONT)
        run_out, run_err = run.communicate(timeout=240)
    finally:
        if run.poll() is None:
            run.kill()
    assert run.returncode == 0, run_err
    caught = _logged_at(world_log, "agent 3 is not responding (no heartbeat")
    assert 1.5 < caught - stopped_at < 3.5
    assert _logged_at(world_log, "agent 3 is responding again") > caught
    result = json.loads(run_out)
    assert [f["kind"] for f in result["faults"]] == ["agent-hung", "radio-off", "agent-back", "radio-on"]
    assert result["status"] == "success", result
    assert "Traceback" not in world_log.read_text()
    assert _gone(ep, 10) == []


def test_a_killed_agent_restarted_with_rejoin_takes_part_again(tmp_path):
    """Agent 3 killed, then restarted with --rejoin (without it a late process is refused): the
    world takes it back, radio on, and it moves and talks to its neighbours again, its belief
    rebuilt from their records. (Whether the team then completes the chain is up to the
    strategy: it is not asserted here; see the issue notes.)"""
    ep, out, rec = free_endpoint(), tmp_path / "run", tmp_path / "trial.mcap"
    run = start("run", "--seed", "8", "--strategy", "full", "--listen", ep, "--out", str(out), "--json",
                "--realtime", "2", "--time-limit", "30", "--record", str(rec))  # fmt: skip
    logs = out / "logs"
    rejoined = None
    try:
        _started(logs)
        time.sleep(1.0)
        os.kill(_pid_of(ep, "--id", "3"), signal.SIGKILL)
        time.sleep(1.0)
        cred = logs / "secrets" / "agent3.cred"
        late = relink("agent", "--id", "3", "--connect", ep, "--credentials", str(cred), timeout=60)
        assert late.returncode == 2 and "join a running trial with --rejoin" in late.stderr
        rejoined = start("agent", "--id", "3", "--rejoin", "--connect", ep, "--credentials", str(cred))
        run_out, run_err = run.communicate(timeout=240)
        _, rejoin_err = rejoined.communicate(timeout=30)
    finally:
        for p in (run, rejoined):
            if p is not None and p.poll() is None:
                p.kill()
    assert run.returncode == 0, run_err
    assert rejoined.returncode == 0, rejoin_err
    assert "rejoining at tick" in rejoin_err
    result = json.loads(run_out)
    faults = result["faults"]
    assert [f["kind"] for f in faults] == ["agent-dead", "radio-off", "agent-back", "radio-on"]
    back = faults[2]["k"]

    from mcap.reader import make_reader

    from protocol.codec import decode
    from protocol.messages import LinkGraph, Telemetry

    poses, heard = [], 0
    with open(rec, "rb") as fh:
        for _, ch, msg in make_reader(fh).iter_messages():
            if ch.topic.endswith("/agent/3/status"):
                tel = decode(msg.data, Telemetry)
                if tel.k > back:
                    poses.append((tel.x, tel.y))
            elif ch.topic.endswith("/radio/links"):
                g = decode(msg.data, LinkGraph)
                if g.k > back + 1:
                    heard += any(3 in e for e in g.edges)
    assert len(set(poses)) > 5  # it moves again
    assert heard > 5  # and its frames reach its neighbours (and theirs reach it)
    assert _gone(ep, 10) == []


def test_the_radio_killed_mid_trial_is_restarted_and_the_trial_goes_on(tmp_path):
    """SIGKILL to the radio: the launcher starts it again, the new radio asks the world for the
    tick being collected, and the trial goes on; the world never stepped without it, so the
    world's part of the result (the Full team does not depend on one tick of frames) is the
    one of an undisturbed run."""
    ep, out = free_endpoint(), tmp_path / "run"
    run = start("run", "--seed", "12", "--strategy", "full", "--listen", ep, "--out", str(out), "--json")
    try:  # seed 12: 180-200 ticks, so that the kill lands mid-trial on a fast machine too
        _started(out / "logs")
        time.sleep(0.5)
        os.kill(_pid_of(ep, "radio"), signal.SIGKILL)
        run_out, run_err = run.communicate(timeout=240)
    finally:
        if run.poll() is None:
            run.kill()
    assert run.returncode == 0, run_err
    assert "the radio was killed by signal 9; restarting it" in run_err
    world_log = (out / "logs" / "world.log").read_text()
    assert "no command from" not in world_log  # nobody stalled: the world waited
    inproc = relink("run", "--inproc", "--seed", "12", "--strategy", "full", "--json")
    got, want = without_wall(json.loads(run_out)), without_wall(json.loads(inproc.stdout))
    got.pop("faults", None)  # a restart the world noticed is recorded there
    assert got == want
    assert _gone(ep, 10) == []


def test_the_router_killed_mid_trial_is_restarted_and_the_result_is_the_undisturbed_one(tmp_path):
    """SIGKILL to the router once the ticks run: the launcher starts it again on the same
    endpoint, every session reconnects on its own, the world holds the clock until every node
    is back and has them say again what the outage may have lost; Pred's result (a strategy
    whose every step depends on the frames heard) is the in-process one, field for field."""
    ep, out = free_endpoint(), tmp_path / "run"
    run = start("run", "--seed", "12", "--strategy", "pred", "--listen", ep, "--out", str(out), "--json")
    try:  # seed 12: 180-200 ticks, so that the kill lands mid-trial on a fast machine too
        _started(out / "logs")
        time.sleep(1.0)
        os.kill(_pid_of(ep, "router"), signal.SIGKILL)
        run_out, run_err = run.communicate(timeout=240)
    finally:
        if run.poll() is None:
            run.kill()
    assert run.returncode == 0, run_err
    assert "the router was killed by signal 9; restarting it" in run_err
    world_log = (out / "logs" / "world.log").read_text()
    assert "the bus is back" in world_log
    assert "no command from" not in world_log and "is gone" not in world_log  # nobody stalled or lost
    got = json.loads(run_out)
    assert [f["kind"] for f in got.pop("faults")] == ["bus-back"]
    inproc = relink("run", "--inproc", "--seed", "12", "--strategy", "pred", "--json")
    want = without_wall(json.loads(inproc.stdout))
    assert "faults" not in want
    assert without_wall(got) == want
    assert _gone(ep, 10) == []


def test_a_bus_that_does_not_come_back_ends_the_run_with_one_line_and_nothing_left(tmp_path):
    """SIGKILL to the router and its port taken at once by someone else: each restart fails,
    and the run ends (exit 2) with one line that names the router and why, every process gone."""
    ep, out = free_endpoint(), tmp_path / "run"
    port = int(ep.rsplit(":", 1)[1])
    run = start("run", "--seed", "8", "--strategy", "full", "--listen", ep, "--out", str(out), "--json")
    squatter = socket.socket()
    try:
        _started(out / "logs")
        os.kill(_pid_of(ep, "router"), signal.SIGKILL)
        killed = time.monotonic()
        squatter.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        while True:  # the port is free once the killed router is gone, before a new one starts
            try:
                squatter.bind(("127.0.0.1", port))
                break
            except OSError:
                assert time.monotonic() - killed < 1.0, "the port never came free"
                time.sleep(0.002)
        squatter.listen()
        run_out, run_err = run.communicate(timeout=120)
        took = time.monotonic() - killed
    finally:
        squatter.close()
        if run.poll() is None:
            run.kill()
    assert run.returncode == 2, run_err
    errors = [line for line in run_err.splitlines() if line.startswith("relink: error:")]
    assert len(errors) == 1 and "router" in errors[0] and f"port {port} is in use" in errors[0], run_err
    assert "Traceback" not in run_err
    assert run_out == ""
    assert took < 30, took  # three restarts of a second or so each, then the stop
    assert _gone(ep, 5) == []


def test_a_timeline_kills_an_agent_before_it_is_up_and_restarts_the_router_mid_trial(tmp_path):
    """`{t: 0, kind: agent-kill}` is a robot lost before the start: the launcher SIGKILLs its
    process as soon as it exists and tells the world, which starts without it (where it stood,
    radio off, named in `faults`) instead of waiting for it. `router-restart` is the run's
    router killed and started again. The trial ends with a result that records both."""
    timeline = tmp_path / "faults.yaml"
    timeline.write_text("faults:\n  - {t: 0, kind: agent-kill, agent: 3}\n  - {t: 4, kind: router-restart}\n")
    ep, out = free_endpoint(), tmp_path / "run"
    trial = ["--seed", "8", "--strategy", "pred", "--faults", str(timeline), "--json"]
    run = start("run", *trial, "--listen", ep, "--out", str(out))
    run_out, run_err = run.communicate(timeout=240)
    assert run.returncode == 0, run_err
    assert "agent-3 was killed by signal 9; the trial goes on without it" in run_err
    assert "the router was killed by signal 9; restarting it" in run_err
    world_log = (out / "logs" / "world.log").read_text()
    assert "6 of 7 agents, base and radio are up; tick 0" in world_log
    assert "agent 3 is gone" not in world_log  # it never was up: no liveliness to lose
    result = json.loads(run_out)
    kinds = [f["kind"] for f in result["faults"]]
    assert kinds[:3] == ["agent-kill", "agent-dead", "radio-off"] and result["faults"][0]["k"] == 0
    assert kinds[3:] == ["router-restart", "bus-back"]
    assert result["status"] == "success" and 3 not in [link["agent"] for link in result["chain"]]
    assert _gone(ep, 10) == []
