"""The radio's link model, first layer: a frame reaches every node in range and line of
sight of its sender on the true map. `ideal` links (the Full baseline) reach everyone.
Loss, latency, bandwidth and faults stack on top of this in later layers."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from protocol.comms import comm_graph
from protocol.grid import OccupancyGrid
from protocol.messages import Frame


def deliver(
    frames: Iterable[Frame],
    positions: Mapping[int, tuple[float, float]],
    grid: OccupancyGrid,
    c_range: float,
    ideal: bool = False,
) -> dict[int, list[Frame]]:
    """Inbox of every node, frames in canonical order (source id, then sequence)."""
    nodes = sorted(positions)
    inbox: dict[int, list[Frame]] = {n: [] for n in nodes}
    ordered = sorted(frames, key=lambda f: (f.src, f.seq))
    if not ordered:
        return inbox
    adj = None if ideal else comm_graph(grid, positions, c_range)
    for f in ordered:
        if f.src not in inbox:
            continue  # a sender the radio does not know has no position to transmit from
        hearers = (n for n in nodes if n != f.src) if adj is None else sorted(adj[f.src])
        for n in hearers:
            inbox[n].append(f)
    return inbox
