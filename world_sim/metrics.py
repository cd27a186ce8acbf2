"""Ground-truth metrics, read from the same geometry the radio uses."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from protocol.comms import BASE, comm_graph, groups, hop_path
from protocol.geometry import distance
from protocol.grid import OccupancyGrid


@dataclass
class MetricsTracker:
    c_range: float
    base: tuple[float, float]
    goal: tuple[float, float]
    goal_tolerance: float
    groups_initial: int | None = None
    groups_max: int = 0
    groups_final: int = 0
    reconnection_time: float | None = None
    mission_time: float | None = None
    chain: list[tuple[int, float, float]] = field(default_factory=list)

    def graph(self, grid: OccupancyGrid, positions: Mapping[int, tuple[float, float]]):
        return comm_graph(grid, {**positions, BASE: self.base}, self.c_range)

    def update(self, t: float, grid: OccupancyGrid, positions: Mapping[int, tuple[float, float]]) -> bool:
        """Account for the state at time t; True when the mission is accomplished."""
        adj = self.graph(grid, positions)
        n = len(groups(adj))
        if self.groups_initial is None:
            self.groups_initial = n
        self.groups_max = max(self.groups_max, n)
        self.groups_final = n
        if n == 1 and self.reconnection_time is None:
            self.reconnection_time = t
        if self.mission_time is None:
            at_goal = [
                a for a, p in sorted(positions.items()) if distance(p, self.goal) <= self.goal_tolerance
            ]
            for a in at_goal:
                route = hop_path(adj, BASE, a)
                if route is not None:
                    self.mission_time = t
                    self.chain = [(n_, *positions[n_]) for n_ in route[1:]]
                    return True
        return self.mission_time is not None
