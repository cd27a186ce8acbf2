"""The trapped routine (paper Sect. 4.2): an agent that can reach neither the base nor any
teammate (so it cannot be part of any chain, wherever the goal is) follows the boundary
of the region it can reach, touring viewpoints until every boundary cell has been seen,
looking for an access its belief does not show.
When the tour is complete and nothing opened, it is trapped for good and says so.
"""

from __future__ import annotations

import math

import numpy as np

from agent.fields import distance_field, reach
from agent.motion import PathFollower
from agent.paths import plan_path
from protocol.grid import OccupancyGrid
from protocol.lidar import seen_cells

SEEN_ENOUGH = 0.02  # the tour is complete when at most this share of the boundary is unseen


class TrappedRoutine:
    def __init__(self, brain) -> None:
        self.brain = brain
        self.reset()

    def reset(self) -> None:
        self._key: str | None = None
        self._region: np.ndarray | None = None
        self.seen: np.ndarray | None = None
        self.viewpoint: tuple[float, float] | None = None
        self.follower: PathFollower | None = None
        self._path_on: str | None = None  # the map the path to the viewpoint was planned on

    def enclosed(self, grid: OccupancyGrid) -> bool:
        """True when nothing worth reaching is reachable from here on `grid`."""
        b = self.brain
        # the reach depends on the map alone (the flags only pick the targets read from it)
        if self._key != grid.digest or self._region is None or not self._region[grid.cell_of(*b.pose)]:
            self._region = reach(grid, b.pose, b.cache)
            self._key = grid.digest
        m, node = b.mission, b.node
        targets = [m.base] + [
            node.position(a) for a in range(m.n_agents) if a != b.me and node.flags.get(a) != "trapped"
        ]
        return not any(_inside(self._region, grid, p) for p in targets)

    def step(self, grid: OccupancyGrid) -> tuple[tuple[float, float], str]:
        """(waypoint, status): status is 'free' (not enclosed), 'touring' or 'trapped'."""
        b = self.brain
        if not self.enclosed(grid):
            self.seen = None
            return b.pose, "free"
        if self.seen is None or self.seen.shape != grid.shape:
            self.seen = np.zeros(grid.shape, dtype=bool)
        if b.last_ranges is not None:
            (fr, fc), (hr, hc) = seen_cells(grid, *b.pose, b.last_ranges, b.mission.team.v_range)
            self.seen[fr, fc] = True
            self.seen[hr, hc] = True
        region = self._region
        boundary = _boundary(region, grid.occupied)
        unseen = boundary & ~self.seen
        if unseen.sum() <= max(2, SEEN_ENOUGH * boundary.sum()):
            return b.pose, "trapped"
        # news on the way (an obstacle seen, a wall bumped into) may wall the path or the
        # viewpoint off: the path is planned again, and a viewpoint out of reach is left
        news = self.follower is not None and self._path_on != grid.digest
        if news and self.viewpoint is not None and not _inside(region, grid, self.viewpoint):
            self.viewpoint = None
        if self.viewpoint is None or self.follower is None or self.follower.done:
            if self.viewpoint is not None:
                # whatever this viewpoint could not show, no viewpoint will: stop asking
                self.seen |= _dilate(_cell_mask(grid, self.viewpoint)) & unseen
                unseen = boundary & ~self.seen
            self.viewpoint = self._next_viewpoint(grid, unseen)
            if self.viewpoint is None:
                return b.pose, "trapped"
            news = True
        if news:
            path = plan_path(b.cache.reaching(grid, self.viewpoint, [b.pose]), grid, b.pose, self.viewpoint)
            self.follower = PathFollower(path or [b.pose])
            self._path_on = grid.digest
        wp = self.follower.waypoint(grid, b.pose, b.mission.team.speed * b.mission.dt)
        return wp, "touring"

    def _next_viewpoint(self, grid: OccupancyGrid, unseen: np.ndarray):
        """The nearest reachable cell next to an unseen boundary cell."""
        near = _dilate(unseen) & self._region
        if not near.any():
            return None
        here = distance_field(grid, self.brain.pose)
        cost = np.where(near, here, np.inf)
        r, c = np.unravel_index(int(np.argmin(cost)), cost.shape)
        if not math.isfinite(cost[r, c]):
            return None
        return grid.center_of(int(r), int(c))


def _dilate(mask: np.ndarray) -> np.ndarray:
    out = mask.copy()
    out[1:, :] |= mask[:-1, :]
    out[:-1, :] |= mask[1:, :]
    out[:, 1:] |= mask[:, :-1]
    out[:, :-1] |= mask[:, 1:]
    out[1:, 1:] |= mask[:-1, :-1]
    out[:-1, :-1] |= mask[1:, 1:]
    out[1:, :-1] |= mask[:-1, 1:]
    out[:-1, 1:] |= mask[1:, :-1]
    return out


def _boundary(region: np.ndarray, occupied: np.ndarray) -> np.ndarray:
    """Occupied cells 4-adjacent to the region."""
    near = np.zeros_like(region)
    near[1:, :] |= region[:-1, :]
    near[:-1, :] |= region[1:, :]
    near[:, 1:] |= region[:, :-1]
    near[:, :-1] |= region[:, 1:]
    return near & occupied


def _cell_mask(grid: OccupancyGrid, p) -> np.ndarray:
    mask = np.zeros(grid.shape, dtype=bool)
    r, c = grid.cell_of(*p)
    if grid.in_bounds(r, c):
        mask[r, c] = True
    return mask


def _inside(mask: np.ndarray, grid: OccupancyGrid, p) -> bool:
    r, c = grid.cell_of(*p)
    return bool(grid.in_bounds(r, c) and mask[r, c])
