"""A relink bus client written from PROTOCOL.md alone: it imports only zenoh, msgpack and the stdlib.

It joins a run as a Zenoh client of the router (multicast scouting off), subscribes to the run's
ticks, observations, radio rx batches and link graphs, decodes them (the lidar ranges as float32
little-endian, every frame inside an rx batch and the `pkt` inside each frame) and prints one line
per tick:

    tick k=12 t=2.400 poses=7 obs=7 obs_agents=0,1,2,3,4,5,6 beams=720 rx=8 frames=56 pkts=56 links=28

It exits 0 on the `end` message (printing `end status=<status> ...` after the last ticks), or 1 after
`--duration` seconds without one.

    python examples/plain_subscriber.py --connect tcp/127.0.0.1:7447 --run default
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import queue
import struct
import sys
import time

import msgpack
import zenoh

SCHEMA_VERSION = 1


def decode(raw: bytes, expected: str) -> dict | None:
    """One msgpack map of type `expected` and schema version 1, or None (the caller counts the drop)."""
    try:
        msg = msgpack.unpackb(raw, raw=False, strict_map_key=False)  # agent ids are integer map keys
    except Exception:
        return None
    if not isinstance(msg, dict) or msg.get("type") != expected or msg.get("v") != SCHEMA_VERSION:
        return None
    return msg


def lidar_ranges(obs: dict) -> tuple[float, ...]:
    data = obs["ranges"]
    if not isinstance(data, bytes) or len(data) % 4:
        raise ValueError("ranges is not a whole number of float32")
    return struct.unpack(f"<{len(data) // 4}f", data)


class TickSummary:
    def __init__(self, k: int) -> None:
        self.k = k
        self.born = time.monotonic()  # when the first message of tick k arrived
        self.t: float | None = None
        self.poses: int | None = None
        self.obs: dict[int, int] = {}  # agent -> number of beams
        self.rx_nodes: set[int] = set()
        self.frames = 0
        self.pkts = 0
        self.links: int | None = None

    def complete(self) -> bool:
        if self.poses is None or self.links is None:
            return False
        return len(self.obs) >= self.poses and len(self.rx_nodes) >= self.poses + 1  # + the base

    def line(self) -> str:
        beams = ",".join(str(b) for b in sorted(set(self.obs.values()))) or "-"
        agents = ",".join(str(a) for a in sorted(self.obs)) or "-"
        t = "?" if self.t is None else f"{self.t:.3f}"
        return (
            f"tick k={self.k} t={t} poses={self.poses} obs={len(self.obs)} obs_agents={agents} "
            f"beams={beams} rx={len(self.rx_nodes)} frames={self.frames} pkts={self.pkts} links={self.links}"
        )


class Printer:
    """Gathers what arrives for each tick and prints the ticks in order of k, each once it is complete
    (tick, an obs per agent, an rx per node, links) or `grace` seconds after its first message.

    Messages of one tick come from several publishers (world, radio), so in no guaranteed order, and the
    radio may run several ticks behind the world (seen with --realtime), hence a wall-clock grace rather
    than "print k when k+1 starts"."""

    def __init__(self, grace: float) -> None:
        self.grace = grace
        self.ticks: dict[int, TickSummary] = {}
        self.printed = -1  # highest k printed
        self.drops: collections.Counter[str] = collections.Counter()

    def get(self, k: int) -> TickSummary | None:
        if k <= self.printed:
            self.drops["arrived after its tick was printed"] += 1
            return None
        return self.ticks.setdefault(k, TickSummary(k))

    def on_tick(self, msg: dict) -> None:
        if msg.get("over"):
            return  # the trial's last tick: nothing follows it but `end`
        summary = self.get(msg["k"])
        if summary is not None:
            summary.t = float(msg["t"])
            summary.poses = len(msg["poses"])

    def on_obs(self, msg: dict) -> None:
        ranges = lidar_ranges(msg)
        if any(math.isnan(r) or r < 0 for r in ranges):
            raise ValueError("lidar range is NaN or negative")
        summary = self.get(msg["k"])
        if summary is not None:
            summary.obs[msg["agent"]] = len(ranges)

    def on_rx(self, msg: dict) -> None:
        summary = self.get(msg["k"])
        if summary is None:
            return
        summary.rx_nodes.add(msg["agent"])
        for frame in msg["frames"]:
            if not isinstance(frame, dict) or not isinstance(frame.get("payload"), bytes):
                self.drops["frame"] += 1
                continue
            summary.frames += 1
            pkt = decode(frame["payload"], "pkt")
            if pkt is None or pkt.get("src") != frame.get("src"):
                self.drops["pkt"] += 1
            else:
                summary.pkts += 1

    def on_links(self, msg: dict) -> None:
        summary = self.get(msg["k"])
        if summary is not None:
            summary.links = len(msg["edges"])

    def pending(self) -> bool:
        return any(not s.complete() for s in self.ticks.values())

    def flush(self, everything: bool = False) -> None:
        now = time.monotonic()
        while self.ticks:
            k = min(self.ticks)
            summary = self.ticks[k]
            if not (everything or summary.complete() or now - summary.born > self.grace):
                break
            print(summary.line(), flush=True)
            self.printed = k
            del self.ticks[k]


def open_session(endpoint: str, retry_s: float, credentials: str | None = None) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", f'["{endpoint}"]')
    conf.insert_json5("scouting/multicast/enabled", "false")
    if credentials:  # a secured run: one line USER:PASSWORD (e.g. the run's monitor.cred)
        with open(credentials) as fh:
            user, _, password = fh.read().strip().partition(":")
        conf.insert_json5("transport/auth/usrpwd", json.dumps({"user": user, "password": password}))
    deadline = time.monotonic() + retry_s
    while True:
        try:
            return zenoh.open(conf)
        except zenoh.ZError:  # no router listening yet
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--connect", default="tcp/127.0.0.1:7447", help="router endpoint")
    parser.add_argument("--run", default="default", help="run id the keys are scoped by")
    parser.add_argument("--credentials", metavar="FILE", help="USER:PASSWORD file of a secured run")
    parser.add_argument("--duration", type=float, default=120.0, help="give up after this many seconds")
    parser.add_argument("--retry", type=float, default=15.0, help="keep trying to connect for this long")
    parser.add_argument(
        "--grace", type=float, default=2.0, help="print a tick still missing messages after this many seconds"
    )
    args = parser.parse_args(argv)

    start = time.monotonic()
    try:
        session = open_session(args.connect, args.retry, args.credentials)
    except zenoh.ZError as exc:
        print(f"cannot connect to {args.connect}: {exc}", file=sys.stderr)
        return 2
    inbox: queue.Queue[tuple[str, str, bytes]] = queue.Queue()
    prefix = f"relink/{args.run}"
    keys = {
        "tick": f"{prefix}/sim/tick",
        "obs": f"{prefix}/sim/obs/*",
        "rx": f"{prefix}/radio/rx/*",
        "links": f"{prefix}/radio/links",
        "end": f"{prefix}/sim/end",
    }
    printer = Printer(args.grace)
    handlers = {
        "tick": printer.on_tick,
        "obs": printer.on_obs,
        "rx": printer.on_rx,
        "links": printer.on_links,
    }
    with session:
        # Callbacks run on Zenoh's threads: hand the bytes to the main thread and return at once.
        subscribers = [
            session.declare_subscriber(
                key,
                lambda sample, kind=kind: inbox.put((kind, str(sample.key_expr), sample.payload.to_bytes())),
            )
            for kind, key in keys.items()
        ]
        print(f"connected to {args.connect}, run {args.run!r}", flush=True)
        deadline = start + args.duration
        end: dict | None = None
        drain_until = 0.0
        while True:
            now = time.monotonic()
            if end is not None and (not printer.pending() or now > drain_until):
                break
            if end is None and now > deadline:
                print(f"no end after {args.duration:g} s", flush=True)
                break
            try:
                kind, key, raw = inbox.get(timeout=0.2)
            except queue.Empty:
                printer.flush()
                continue
            msg = decode(raw, kind)
            if msg is None:
                printer.drops[f"{key}: undecodable"] += 1
                continue
            if kind == "end":
                if end is None:  # the radio may still be delivering the last ticks: wait a little for them
                    end, drain_until = msg, now + args.grace
                continue
            try:
                handlers[kind](msg)
            except (KeyError, TypeError, ValueError) as exc:
                printer.drops[f"{key}: {type(exc).__name__}"] += 1
            printer.flush()
        printer.flush(everything=True)
        if end is not None:
            result = end["result"]
            print(
                f"end status={result['status']} ticks={result['ticks']} "
                f"mission_time_s={result['mission_time_s']} reason={end.get('reason', '')!r}",
                flush=True,
            )
        for sub in subscribers:
            sub.undeclare()
    if printer.drops:
        print("dropped: " + ", ".join(f"{why} x{n}" for why, n in sorted(printer.drops.items())), flush=True)
    return 0 if end is not None else 1


if __name__ == "__main__":
    sys.exit(main())
