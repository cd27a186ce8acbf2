"""Ticks per second of the distributed run, and the radio's delivery latency.

    python bench/lockstep.py [--seeds 8 3] [--strategies full pred] [--time-limit 60]

Runs the whole system (router, world, radio, base, 7 agents as OS processes) through the
launcher and listens beside it: the rate is ticks over wall time from tick 0 to the end
(start-up not counted); the delivery latency is, per tick, the time from the Tick reaching
this listener to the last RxBatch of that tick reaching it (the radio waits for every frame of
the previous tick, judges links and sends), plus the radio's own processing time it reports.
"""

from __future__ import annotations

import argparse
import socket
import statistics
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

from deploy.launcher import LaunchOptions, launch
from protocol.bus import Bus
from protocol.codec import decode
from protocol.config import RunConfig
from protocol.keys import Keys
from protocol.messages import LinkGraph
from protocol.security import Credentials, write_secrets


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def measure(seed: int, strategy: str, time_limit: float) -> dict:
    ep = free_endpoint()
    config = RunConfig(seed=seed, strategy=strategy, time_limit=time_limit)
    secrets = write_secrets(Path(tempfile.mkdtemp(prefix="relink-bench-")) / "secrets", "default", 7)
    options = LaunchOptions(listen=ep, secrets=secrets)  # a secured bus, as users run it
    out: dict = {}
    runner = threading.Thread(target=lambda: out.update(result=launch(config, options)))
    runner.start()
    keys = Keys("default")
    tick_at: dict[int, float] = {}
    last_rx: dict[int, float] = defaultdict(float)
    radio_ms: list[float] = []
    with Bus("bench", [ep], credentials=Credentials.load(secrets / "monitor.cred")) as bus:
        bus.subscribe(keys.tick(), "tick")
        bus.subscribe(keys.radio_rx("*"), "rx")
        bus.subscribe(keys.radio_links(), "links")
        bus.subscribe(keys.end(), "end")
        while True:
            d = bus.recv(timeout=120)
            now = time.perf_counter()
            if d is None or d.tag == "end":
                break
            if d.tag == "tick":
                tick_at[len(tick_at)] = now
            elif d.tag == "rx":
                k = decode(d.payload).k
                last_rx[k] = max(last_rx[k], now)
            elif d.tag == "links":
                radio_ms.append(decode(d.payload, LinkGraph).latency_ms)
        end = time.perf_counter()
    runner.join()
    ticks = len(tick_at)
    lat = [1000 * (last_rx[k] - tick_at[k]) for k in tick_at if k in last_rx]
    return {
        "seed": seed,
        "strategy": strategy,
        "ticks": ticks,
        "ticks_per_s": (ticks - 1) / (end - tick_at[0]) if ticks > 1 else 0.0,
        "delivery_ms_median": statistics.median(lat) if lat else float("nan"),
        "delivery_ms_p90": statistics.quantiles(lat, n=10)[-1] if len(lat) >= 10 else float("nan"),
        "radio_ms_median": statistics.median(radio_ms) if radio_ms else float("nan"),
        "status": out["result"].status if "result" in out else "?",
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[8, 3])
    ap.add_argument("--strategies", nargs="+", default=["full", "pred"])
    ap.add_argument("--time-limit", type=float, default=60.0, help="simulated seconds per run")
    args = ap.parse_args()
    head = ("seed", "strategy", "ticks", "ticks/s", "rx ms p50", "rx ms p90", "radio ms")
    print(" ".join(f"{h:>{w}}" for h, w in zip(head, (4, 8, 6, 8, 9, 9, 8), strict=True)))
    for seed in args.seeds:
        for strategy in args.strategies:
            r = measure(seed, strategy, args.time_limit)
            print(
                f"{r['seed']:>4} {r['strategy']:>8} {r['ticks']:>6} {r['ticks_per_s']:>8.1f} "
                f"{r['delivery_ms_median']:>9.2f} {r['delivery_ms_p90']:>9.2f} {r['radio_ms_median']:>8.2f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
