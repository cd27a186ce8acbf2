"""Router memory under session churn, without relink's nodes: where does a router's growth
across many trials come from?

    python bench/router_churn.py [--rounds 60] [--clients 11] [--samples 300] [--payload 2048]
                                 [--secure] [--same-run] [--env K=V ...]

Starts one `relink router` (open) and, per round, opens `--clients` Zenoh client sessions in this
process as a trial's processes do (each declares a liveliness token, subscribes to the run's keys,
publishes `--samples` samples of 2 kB and queries the liveliness of the others), then closes them
all. `--secure`: the router authenticates and checks the run's access control (as `relink run`
starts it) and the sessions log in as its `router` user; `--same-run`: every round uses the same
keys, as trials through one router with one `--run` id do. Prints the router's resident memory after
the first round and every tenth. `--env K=V` sets the router's environment (for example
MALLOC_ARENA_MAX=2) to compare allocators' behaviour on the same churn.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from deploy.child_env import child_env
from protocol.transport.bus import SUPERVISED_ENV
from protocol.transport.security import ACL_FILE, USERS_FILE, Credentials, provision
from protocol.transport.session import free_loopback_endpoint, open_session


def rss_mb(pid: int) -> float:
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def one_round(ep: str, clients: int, samples: int, payload: int, run: str, credentials=None) -> None:
    sessions = [open_session("client", [ep], timeout=30.0, credentials=credentials) for _ in range(clients)]
    try:
        tokens = [s.liveliness().declare_token(f"relink/{run}/alive/{i}") for i, s in enumerate(sessions)]
        subs = [s.declare_subscriber(f"relink/{run}/**", lambda _s: None) for s in sessions]
        body = bytes(payload)
        for k in range(samples):
            for i, s in enumerate(sessions):
                s.put(f"relink/{run}/node/{i}/frame", body)
            if k % 50 == 0:
                list(sessions[0].liveliness().get(f"relink/{run}/alive/*", timeout=2.0))
        for t in tokens:
            t.undeclare()
        for sub in subs:
            sub.undeclare()
    finally:
        for s in sessions:
            s.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=60)
    ap.add_argument("--clients", type=int, default=11)
    ap.add_argument("--samples", type=int, default=300)
    ap.add_argument("--payload", type=int, default=2048, help="bytes per sample")
    ap.add_argument("--secure", action="store_true")
    ap.add_argument("--same-run", action="store_true")
    ap.add_argument("--env", action="append", default=[], metavar="K=V")
    args = ap.parse_args()
    ep = free_loopback_endpoint()
    env = child_env()
    env.update(dict(kv.split("=", 1) for kv in args.env))
    guard, credentials = [], None
    if args.secure:
        secrets = provision(Path(tempfile.mkdtemp(prefix="relink-churn-")), "churn", 7)
        guard = ["--users", str(secrets / USERS_FILE), "--acl", str(secrets / ACL_FILE)]
        credentials = Credentials.load(secrets / "router.cred")
    env[SUPERVISED_ENV] = str(os.getpid())  # the router ends with this script, however it ends
    router = subprocess.Popen(
        [sys.executable, "-m", "deploy.cli", "router", "--listen", ep, *guard],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        time.sleep(1.5)
        start = time.perf_counter()
        for r in range(1, args.rounds + 1):
            run = "churn" if args.same_run or args.secure else f"churn{r}"  # the ACL is the run's
            one_round(ep, args.clients, args.samples, args.payload, run, credentials)
            if r == 1 or r % 10 == 0:
                print(f"round {r:4d}: router rss {rss_mb(router.pid):6.1f} MB  "
                      f"({time.perf_counter() - start:.0f} s)", flush=True)  # fmt: skip
    finally:
        router.terminate()
        router.wait(timeout=30)
    return 0


if __name__ == "__main__":
    sys.exit(main())
