"""Publishes garbage on every key of a run until the run's end message or a time limit:
random bytes, truncated, mistyped and out-of-range messages, oversize payloads. Never a
valid message on the key it belongs to: that is a forgery, which the bus's access control
stops, not garbage. Run it as
`python tests/garbage_publisher.py ENDPOINT RUN SECONDS`; it prints how many it sent."""

from __future__ import annotations

import sys
import time

import msgpack
import numpy as np

from protocol.codec import MAX_PAYLOAD, encode
from protocol.keys import Keys
from protocol.messages import Command, Frame, RxBatch, Tick, TrialEnd
from protocol.transport.bus import Bus


def payloads(rng: np.random.Generator) -> list[bytes]:
    tick = encode(Tick(k=3, t=0.6, poses=[], map_version=0))
    cmd = encode(Command(k=3, agent=0, x=1.0, y=1.0))
    body = msgpack.unpackb(cmd, raw=False)
    return [
        rng.bytes(int(rng.integers(0, 300))),  # random bytes
        tick[: int(rng.integers(1, len(tick)))],  # truncated
        encode(RxBatch(k=3, agent=99, frames=[])),  # for nobody, and the wrong type on most keys
        msgpack.packb(body | {"v": 2}),  # another schema version
        msgpack.packb(body | {"x": float("nan")}),  # NaN pose
        msgpack.packb(body | {"k": -5}),  # a negative tick
        msgpack.packb(body | {"zz": 1}),  # an extra field
        msgpack.packb({k: v for k, v in body.items() if k != "x"}),  # a missing field
        msgpack.packb([1, 2, 3]),  # msgpack, not a map
        encode(Frame(src=99, seq=0, k=3, payload=b"\xc1\xc1")),  # a frame from nobody, garbage inside
    ]


def main(endpoint: str, run: str, seconds: float) -> int:
    keys = Keys(run)
    nodes = [-1, *range(7)]
    targets = [keys.tick(), keys.map(), keys.state(), keys.end(), keys.radio_links(), keys.ctl("fault")]
    targets += [keys.ctl("stop"), keys.mission()]
    targets += [keys.obs(i) for i in range(7)] + [keys.agent_status(i) for i in range(7)]
    targets += (
        [keys.cmd(i) for i in nodes] + [keys.radio_tx(i) for i in nodes] + [keys.radio_rx(i) for i in nodes]
    )
    rng = np.random.default_rng(7)
    sent = 0
    with Bus("garbage", [endpoint]) as bus:
        bus.subscribe(keys.end(), "end")
        deadline = time.monotonic() + seconds
        big = b"\x00" * (MAX_PAYLOAD + 1)
        while time.monotonic() < deadline:
            batch = payloads(rng)
            for key in targets:
                bus.publish(key, batch[int(rng.integers(len(batch)))])
                sent += 1
            if sent % 2000 < len(targets):
                bus.publish(keys.radio_tx(int(rng.integers(-1, 7))), big)  # oversize, now and then
                sent += 1
            # stop once the trial is over (a valid end: our own garbage on sim/end is not one)
            d = bus.recv(0.005)
            if d is not None and bus.decode(d, TrialEnd) is not None:
                break
    print(f"sent {sent}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2], float(sys.argv[3])))
