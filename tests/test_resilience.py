"""The distributed system under bad input and process faults, end to end: real processes on
loopback, each test on its own free port, and no process left behind."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

from procs import ROOT, free_endpoint, processes_of, relink, start


def without_wall(result: dict) -> dict:
    return {k: v for k, v in result.items() if k != "wall_s"}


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


def test_an_agent_killed_is_seen_dead_and_the_survivors_form_the_chain(tmp_path):
    """SIGKILL to agent 3 of trial 8 (6 agents suffice there): the world sees it gone within
    2 s by its liveliness, leaves it where it stopped with its radio off, and the others
    still form the chain."""
    ep, out = free_endpoint(), tmp_path / "run"
    run = start("run", "--seed", "8", "--strategy", "pred", "--listen", ep, "--out", str(out), "--json",
                "--realtime", "1", "--time-limit", "150")  # fmt: skip
    try:
        _started(out / "logs")
        time.sleep(2.0)  # about t = 2 s, tick 10: in real time the kill lands where a fault script puts it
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
    assert result["status"] == "success", result
    assert [f["kind"] for f in result["faults"]] == ["agent-dead", "radio-off"]
    assert 3 not in [link["agent"] for link in result["chain"]]
    assert _gone(ep, 10) == []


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
    assert "Traceback" not in err
    for name in ("radio", "base", "agent-0", "agent-6"):
        assert "the world process is gone" in (out / "logs" / f"{name}.log").read_text(), name
