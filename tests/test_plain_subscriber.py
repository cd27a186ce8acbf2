"""examples/plain_subscriber.py, a client written from PROTOCOL.md alone, follows a distributed trial."""

import json
import os
import re
import signal
import socket
import subprocess
import sys

import pytest
from procs import ROOT, relink, start

pytestmark = pytest.mark.e2e  # a distributed trial and a client process following it

SCRIPT = ROOT / "examples" / "plain_subscriber.py"
TICK = re.compile(r"^tick (.*)$")


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop(proc: subprocess.Popen) -> None:
    """End `proc` and the process group it leads (the launcher's router, world, radio and agents)."""
    if proc.poll() is None:
        for sig in (signal.SIGTERM, signal.SIGKILL):
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                proc.wait(timeout=5)
                break
            except subprocess.TimeoutExpired:
                continue
    for stream in (proc.stdout, proc.stderr):
        if stream is not None:
            stream.close()


def parse_ticks(out: str) -> list[dict[str, str]]:
    ticks = []
    for line in out.splitlines():
        m = TICK.match(line)
        if m:
            ticks.append(dict(field.split("=", 1) for field in m.group(1).split()))
    return ticks


def test_plain_subscriber_follows_a_trial(tmp_path):
    endpoint, secrets = f"tcp/127.0.0.1:{free_port()}", tmp_path / "secrets"
    relink("secrets", str(secrets)).check_returncode()
    run_args = ["run", "--seed", "8", "--strategy", "full", "--secrets", str(secrets)]
    run_args += ["--listen", endpoint, "--json"]  # lockstep: the same run every time
    sub_cmd = [sys.executable, str(SCRIPT), "--connect", endpoint, "--duration", "100", "--retry", "15"]
    sub_cmd += ["--credentials", str(secrets / "monitor.cred")]
    pipes = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True, "start_new_session": True}
    procs = []
    try:
        trial = start(*run_args, new_session=True)
        procs.append(trial)
        sub = subprocess.Popen(sub_cmd, cwd=ROOT, **pipes)
        procs.append(sub)
        sub_out, sub_err = sub.communicate(timeout=110)
        run_out, run_err = trial.communicate(timeout=30)
    finally:
        for proc in procs:
            stop(proc)

    assert sub.returncode == 0, f"subscriber failed:\n{sub_out}\n{sub_err}"
    assert trial.returncode == 0, f"trial failed:\n{run_err}"
    result = json.loads(run_out.strip().splitlines()[-1])

    ticks = parse_ticks(sub_out)
    assert len(ticks) >= 10, sub_out
    ks = [int(t["k"]) for t in ticks]
    assert ks == list(range(ks[0], ks[0] + len(ks))), ks  # consecutive, none missing
    assert all(int(t["poses"]) == 7 for t in ticks)

    full_obs = [t for t in ticks if t["obs"] == "7"]
    assert full_obs, sub_out
    assert all(t["obs_agents"] == "0,1,2,3,4,5,6" and t["beams"] == "720" for t in full_obs)

    # The radio may lag the world by some ticks (it waits for the agents' frames) and stops on `end`, so
    # the last ticks may have no rx batches or links; every tick that has links has all its batches.
    delivered = [t for t in ticks if t["links"] != "None"]
    assert len(delivered) >= 10, sub_out
    assert all(t["rx"] == "8" for t in delivered)  # one batch per agent and the base, empty ones too
    assert any(int(t["links"]) > 0 for t in delivered)
    assert sum(int(t["frames"]) for t in ticks) > 0
    assert all(t["pkts"] == t["frames"] for t in ticks)  # every frame's payload decoded as a `pkt`
    dropped = "".join(line for line in sub_out.splitlines() if line.startswith("dropped:"))
    assert not re.search(r"pkt|frame|undecodable|Error", dropped), dropped

    end = re.search(r"^end status=(\S+) ticks=(\d+)", sub_out, re.M)
    assert end, sub_out
    assert end.group(1) == result["status"]
    assert int(end.group(2)) == result["ticks"]
