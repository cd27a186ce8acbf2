"""Soak: many distributed trials back to back on one router, then several runs at once, and
nothing left behind.

    python bench/soak.py [--trials 100] [--parallel 8] [--strategy pred] [--time-limit 60]

Phase 1 starts one secured `relink router` and runs `--trials` trials through it, one after
the other (`relink run --connect`, seeds 0, 1, ...); it samples the router's resident memory
and open file descriptors after the first trial and every tenth. Phase 2 starts
`--parallel` runs at once, each with a router of its own on a free port and its own `--run`
id. Before and after, it counts the relink processes it started, listening TCP ports, its own file
descriptors and the launcher's temporary directories: a leak is any count that grew.
Prints one line per figure; `--json` prints them as one object.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from deploy.child_env import child_env
from protocol.transport.session import free_loopback_endpoint

TMP = Path(tempfile.gettempdir())


MARK = f"RELINK_SOAK={os.getpid()}".encode()  # in the environment of every process this soak starts


def soak_env() -> dict[str, str]:
    return {**child_env(), "RELINK_SOAK": str(os.getpid())}


def relink_processes() -> set[int]:
    """Live processes running relink's CLI that this soak started (children inherit its mark),
    so that relink processes of other work on the machine are not counted."""
    found = set()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
            state = (entry / "stat").read_text().split()[2]
            marked = MARK in (entry / "environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"deploy.cli" in argv and state != "Z" and marked:
            found.add(int(entry.name))
    return found


def listening_ports() -> set[int]:
    ports = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            if fields[3] == "0A":  # LISTEN
                ports.add(int(fields[1].rsplit(":", 1)[1], 16))
    return ports


def fds(pid: int | str = "self") -> int:
    return len(os.listdir(f"/proc/{pid}/fd"))


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def run_dirs() -> set[str]:
    return {p.name for p in TMP.glob("relink-run-*")}


def census() -> dict:
    return {"processes": relink_processes(), "ports": listening_ports(), "fds": fds(), "dirs": run_dirs()}


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "deploy.cli", *args]


def trial_args(args, seed: int) -> list[str]:
    return ["--seed", str(seed), "--strategy", args.strategy, "--time-limit", str(args.time_limit), "--json"]


def back_to_back(args, secrets: Path) -> dict:
    """`--trials` runs through one router: failures, and the router's memory and fds."""
    ep = free_loopback_endpoint()
    guard = ["--users", str(secrets / "users.txt"), "--acl", str(secrets / "acl.json")]
    quiet = {"stdout": subprocess.DEVNULL, "env": soak_env()}
    router = subprocess.Popen(cli("router", "--listen", ep, *guard), **quiet)
    failures, samples = 0, []
    try:
        time.sleep(1.0)
        for seed in range(args.trials):
            joined = ["--connect", ep, "--secrets", str(secrets), "--run", "soak"]
            run = subprocess.run(
                cli("run", *joined, *trial_args(args, seed)), capture_output=True, text=True, env=soak_env(),
                timeout=900,
            )  # fmt: skip
            ok = run.returncode == 0 and '"status"' in run.stdout
            failures += not ok
            if not ok:
                print(f"trial {seed}: exit {run.returncode}: {run.stderr.strip()[-300:]}", file=sys.stderr)
            if seed == 0 or (seed + 1) % 10 == 0 or seed == args.trials - 1:
                samples.append((rss_mb(router.pid), fds(router.pid)))
            print(f"\rback to back: {seed + 1}/{args.trials}, {failures} failed", end="", file=sys.stderr)
        print(file=sys.stderr)
    finally:
        router.terminate()
        router.wait(timeout=10)
    return {"trials": args.trials, "failures": failures,
            "router_rss_mb": [round(rss, 1) for rss, _ in samples],  # after trial 1, 10, 20, ...
            "router_fds": [n for _, n in samples]}  # fmt: skip


def at_once(args) -> dict:
    """`--parallel` runs started together, each its own router, port and run id."""
    runs = [
        subprocess.Popen(
            cli("run", "--listen", free_loopback_endpoint(), "--run", f"soak{i}", *trial_args(args, i)),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=soak_env(),
        )  # fmt: skip
        for i in range(args.parallel)
    ]
    failures = 0
    for i, run in enumerate(runs):
        out, err = run.communicate(timeout=1800)
        if run.returncode != 0 or '"status"' not in out:
            failures += 1
            print(f"parallel run {i}: exit {run.returncode}: {err.strip()[-300:]}", file=sys.stderr)
    return {"parallel": args.parallel, "parallel_failures": failures}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--parallel", type=int, default=8)
    ap.add_argument("--strategy", default="pred", choices=["full", "search", "pred"])
    ap.add_argument("--time-limit", type=float, default=60.0, help="simulated seconds a trial may take")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    before = census()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="relink-soak-") as tmp:
        secrets = Path(tmp) / "secrets"
        made = subprocess.run(cli("secrets", str(secrets), "--run", "soak"), capture_output=True)
        if made.returncode != 0:
            print(made.stderr.decode(), file=sys.stderr)
            return 1
        figures = back_to_back(args, secrets)
        figures |= at_once(args)
    time.sleep(2.0)  # children of the last runs exit on their own first
    after = census()
    figures |= {
        "leaked_processes": len(after["processes"] - before["processes"]),
        "leaked_ports": len(after["ports"] - before["ports"]),
        "leaked_fds": max(0, after["fds"] - before["fds"]),
        "leaked_temp_dirs": len(after["dirs"] - before["dirs"]),
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    if args.json:
        print(json.dumps(figures))
    else:
        for name, value in figures.items():
            print(f"{name}: {value}")
    leaks = sum(figures[k] for k in figures if k.startswith("leaked_"))
    return 0 if leaks == 0 and figures["failures"] == 0 and figures["parallel_failures"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
