"""The radio emulator's core, sans I/O: range and line of sight first (radio.links), then
faults (radio off, partitions, jam zones), a bandwidth cap per sender and tick, random loss,
and latency in ticks, with counters per directed link.

With no loss, no latency, no cap and no fault it delivers exactly what `links.deliver` does
and draws no random number, so the in-process and the distributed runs agree bit for bit.
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from protocol.comms import comm_graph
from protocol.grid import OccupancyGrid
from protocol.messages import Fault, Frame, LinkGraph

DROP_REASONS = ("radio-off", "partition", "jam", "bandwidth", "loss")


@dataclass(frozen=True)
class RadioSettings:
    loss: float = 0.0  # probability that one receiver misses one frame
    latency: int = 0  # extra ticks a frame spends in the air
    bandwidth: int | None = None  # payload bytes a sender may put on the air per tick

    def __post_init__(self) -> None:
        if not 0.0 <= self.loss <= 1.0:
            raise ValueError(f"loss {self.loss}: a probability in [0, 1]")
        if self.latency < 0:
            raise ValueError(f"latency {self.latency}: ticks >= 0")
        if self.bandwidth is not None and self.bandwidth <= 0:
            raise ValueError(f"bandwidth {self.bandwidth}: bytes per tick > 0")


class Radio:
    def __init__(
        self,
        c_range: float,
        ideal: bool = False,
        settings: RadioSettings | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.c_range = c_range
        self.ideal = ideal
        self.settings = settings or RadioSettings()
        self.loss = self.settings.loss
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.jams: list[tuple[float, float, float]] = []
        self.sides: list[frozenset[int]] = []
        self.off: set[int] = set()
        self.in_air: dict[int, list[tuple[int, Frame]]] = defaultdict(list)  # tick due -> (dst, frame)
        self.counters: dict[tuple[int, int], Counter[str]] = defaultdict(Counter)

    # -- faults ------------------------------------------------------------------------
    def apply(self, fault: Fault) -> bool:
        """Take a radio fault into account from now on; False if it is not the radio's."""
        kind = fault.kind
        if kind == "link-loss" and fault.p is not None:
            self.loss = fault.p
        elif kind == "jam" and fault.zone is not None:
            self.jams.append(fault.zone)
        elif kind == "partition" and fault.sides:
            self.sides = [frozenset(s) for s in fault.sides]
        elif kind == "radio-off" and fault.agent is not None:
            self.off.add(fault.agent)
        elif kind == "radio-on" and fault.agent is not None:
            self.off.discard(fault.agent)
        elif kind == "radio-clear":
            self.loss, self.jams, self.sides, self.off = self.settings.loss, [], [], set()
        else:
            return False
        return True

    def _blocked(self, src: int, dst: int, positions: Mapping[int, tuple[float, float]]) -> str | None:
        if src in self.off or dst in self.off:
            return "radio-off"
        if self.sides:
            side = {n: i for i, s in enumerate(self.sides) for n in s}
            if src in side and dst in side and side[src] != side[dst]:
                return "partition"
        for x, y, r in self.jams:
            if any(math.hypot(positions[n][0] - x, positions[n][1] - y) <= r for n in (src, dst)):
                return "jam"
        return None

    # -- the one verb ------------------------------------------------------------------
    def step(
        self,
        k: int,
        frames: Iterable[Frame],
        positions: Mapping[int, tuple[float, float]],
        grid: OccupancyGrid,
    ) -> tuple[dict[int, list[Frame]], LinkGraph]:
        """Frames sent during tick k-1, judged on the poses and map of tick k: each node's
        inbox for tick k (canonical order: tick sent, source id, sequence) and the link graph."""
        nodes = sorted(positions)
        if self.ideal:
            adj = {n: set(nodes) - {n} for n in nodes}
        else:
            adj = comm_graph(grid, positions, self.c_range)
        usable = {n: {m for m in adj[n] if self._blocked(n, m, positions) is None} for n in nodes}
        edges = sorted((a, b) for a in nodes for b in usable[a] if a < b)
        cap, used = self.settings.bandwidth, Counter()
        for f in sorted(frames, key=lambda f: (f.src, f.seq)):
            if f.src not in adj:
                continue  # a sender the radio does not know has no position to transmit from
            used[f.src] += len(f.payload)
            over = cap is not None and used[f.src] > cap
            for dst in sorted(adj[f.src]):
                c = self.counters[(f.src, dst)]
                c["sent"] += 1
                reason = self._blocked(f.src, dst, positions) or ("bandwidth" if over else None)
                if reason is None and self.loss > 0 and self.rng.random() < self.loss:
                    reason = "loss"
                if reason is not None:
                    c[reason] += 1
                    continue
                c["delivered"] += 1
                self.in_air[k + self.settings.latency].append((dst, f))
        inbox: dict[int, list[Frame]] = {n: [] for n in nodes}
        for dst, f in self.in_air.pop(k, []):
            if dst in inbox:
                inbox[dst].append(f)
        for frames_in in inbox.values():
            frames_in.sort(key=lambda f: (f.k, f.src, f.seq))
        counters = {f"{a}>{b}": dict(c) for (a, b), c in sorted(self.counters.items())}
        return inbox, LinkGraph(k=k, edges=edges, counters=counters)
