"""A run across two hosts: each host a network namespace of its own (a veth pair between them,
no other route), a router on each, the routers linked, security on across both."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import time

import pytest
from procs import processes_of, relink, start, without_wall

pytestmark = pytest.mark.e2e


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


@pytest.fixture
def two_hosts():
    """(namespace, address) of two hosts joined by one link; skipped where namespaces are refused."""
    if shutil.which("ip") is None or os.geteuid() != 0:
        pytest.skip("needs root and iproute2 for network namespaces")
    tag = f"rl{os.getpid() % 100000}"
    hosts = [(f"{tag}a", "10.77.0.1"), (f"{tag}b", "10.77.0.2")]
    made = []
    try:
        for ns, _ in hosts:
            _ip("netns", "add", ns)
            made.append(ns)
            _ip("-n", ns, "link", "set", "lo", "up")
        (a, addr_a), (b, addr_b) = hosts
        _ip("link", "add", f"{tag}va", "type", "veth", "peer", "name", f"{tag}vb")
        for ns, addr, dev in ((a, addr_a, f"{tag}va"), (b, addr_b, f"{tag}vb")):
            _ip("link", "set", dev, "netns", ns)
            _ip("-n", ns, "addr", "add", f"{addr}/30", "dev", dev)
            _ip("-n", ns, "link", "set", dev, "up")
    except subprocess.CalledProcessError as exc:
        for ns in made:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        pytest.skip(f"network namespaces refused here: {exc.stderr.strip()}")
    try:
        yield hosts
    finally:
        for ns in made:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)  # takes the veth pair along


def test_a_run_across_two_hosts_with_linked_routers_equals_the_inprocess_run(two_hosts, tmp_path):
    """World, radio, base and agents 0-3 on host A; agents 4-6 on host B, joining through B's
    router, linked to A's. Every process authenticates and the access control holds on both
    routers; the result is the in-process run's, field for field."""
    (a, addr_a), (b, addr_b) = two_hosts
    ep_a, ep_b = f"tcp/{addr_a}:7447", f"tcp/{addr_b}:7447"
    secrets = tmp_path / "secrets"
    made = relink("secrets", str(secrets))
    assert made.returncode == 0, made.stderr
    guard = ["--users", str(secrets / "users.txt"), "--acl", str(secrets / "acl.json")]

    def cred(user: str) -> list[str]:
        return ["--credentials", str(secrets / f"{user}.cred")]

    procs = [start("router", "--listen", ep_a, *guard, netns=a)]
    try:
        time.sleep(1.0)
        procs.append(start("router", "--listen", ep_b, "--connect", ep_a, *guard, *cred("router"), netns=b))
        trial = ["--seed", "8", "--strategy", "pred"]
        world = start("world", *trial, "--connect", ep_a, *cred("world"), netns=a)
        procs.append(world)
        procs += [start("radio", "--connect", ep_a, *cred("radio"), netns=a)]
        procs += [start("base", "--connect", ep_a, *cred("base"), netns=a)]
        for i in range(7):
            ns, ep = (a, ep_a) if i < 4 else (b, ep_b)
            procs.append(start("agent", "--id", str(i), "--connect", ep, *cred(f"agent{i}"), netns=ns))
        out, err = world.communicate(timeout=240)
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
        logs = [p.communicate(timeout=30) for p in procs]
    assert f"linked to {ep_a}" in logs[1][0]  # host B's router carried agents 4-6
    assert world.returncode == 0, err
    assert "7 of 7 agents, base and radio are up" in err
    got = without_wall(json.loads(out))
    assert got.pop("solvable") is None  # a world on its own does not judge the trial; the launcher does
    inproc = relink("run", "--inproc", "--seed", "8", "--strategy", "pred", "--json")
    want = without_wall(json.loads(inproc.stdout))
    want.pop("solvable")
    assert got == want
    assert processes_of(ep_a) == [] and processes_of(ep_b) == []
