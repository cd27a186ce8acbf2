"""The communication graph: who can hear whom (range and line of sight).

The radio uses it to forward frames and the world uses it to measure groups and the
chain, so both read connectivity from this one definition.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping

from protocol.geometry import distance, line_of_sight
from protocol.grid import OccupancyGrid

BASE = -1  # node id of the base station; agents are 0..N-1


def linked(grid: OccupancyGrid, a, b, c_range: float) -> bool:
    return distance(a, b) <= c_range and line_of_sight(grid, a, b)


_last_graph: list = [None, None]  # the last graph asked for, and its inputs


def comm_graph(
    grid: OccupancyGrid, positions: Mapping[int, tuple[float, float]], c_range: float
) -> dict[int, set[int]]:
    """Adjacency of the nodes (agents and base) that can talk directly.

    The last graph is kept: in one process the world (for its metrics) and the radio (to
    forward frames) ask for the graph of the same poses on the same map every tick."""
    key = (grid.digest, c_range, tuple((n, float(p[0]), float(p[1])) for n, p in sorted(positions.items())))
    if _last_graph[0] != key:
        names = sorted(positions)
        adj: dict[int, set[int]] = {n: set() for n in names}
        for i, a in enumerate(names):
            for b in names[i + 1 :]:
                if linked(grid, positions[a], positions[b], c_range):
                    adj[a].add(b)
                    adj[b].add(a)
        _last_graph[:] = [key, adj]
    return {n: set(m) for n, m in _last_graph[1].items()}


def components(adj: Mapping[int, set[int]]) -> list[list[int]]:
    """Connected components, each sorted, listed in order of their smallest member."""
    seen: set[int] = set()
    out: list[list[int]] = []
    for start in sorted(adj):
        if start in seen:
            continue
        comp, queue = [], deque([start])
        seen.add(start)
        while queue:
            n = queue.popleft()
            comp.append(n)
            for m in sorted(adj[n]):
                if m not in seen:
                    seen.add(m)
                    queue.append(m)
        out.append(sorted(comp))
    return out


def groups(adj: Mapping[int, set[int]]) -> list[list[int]]:
    """Components that hold at least one agent (the base alone is not a group)."""
    return [c for c in components(adj) if c != [BASE]]


def hop_path(adj: Mapping[int, set[int]], src: int, dst: int) -> list[int] | None:
    """Fewest-hop route src -> dst (deterministic: neighbours in sorted order)."""
    if src not in adj or dst not in adj:
        return None
    prev: dict[int, int | None] = {src: None}
    queue = deque([src])
    while queue:
        n = queue.popleft()
        if n == dst:
            route = [n]
            while prev[route[-1]] is not None:
                route.append(prev[route[-1]])
            return route[::-1]
        for m in sorted(adj[n]):
            if m not in prev:
                prev[m] = n
                queue.append(m)
    return None
