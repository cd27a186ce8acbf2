"""The distributed system under bad input and process faults, end to end: real processes on
loopback, each test on its own free port, and no process left behind."""

from __future__ import annotations

import json
import subprocess
import sys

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
