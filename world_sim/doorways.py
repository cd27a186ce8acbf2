"""Doorways found in an occupancy grid, so that a map drawn by SLAM or a floor-plan tool (a
map_server image has walls and free space, no doors) gives trials that close and open doors.

A doorway is a gap through a wall: a straight run of free cells, `min_width` to `max_width` long,
with wall at both ends (the jambs), repeated unchanged for at most `max_depth` (the wall's
thickness), with free space just beyond both sides; and closing it separates its two sides
within `reach` metres of it. The last rule tells a door from a gap that is only narrow (between a
pillar and a wall, between two shelves): there a robot goes round nearby. A corridor is narrow for
longer than a wall is thick, so it is not a doorway; a fire door across a corridor cannot be told
from the corridor in an image and must be declared. Every doorway found is on a wall by the
world-file rules (`world_sim.worldfile`), so a closed one seals its gap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from protocol.grid import OccupancyGrid
from world_sim.worldfile import MIN_DOOR_CELLS

_EIGHT = np.ones((3, 3), dtype=bool)  # a diagonal leak counts: closing must seal


@dataclass(frozen=True)
class DoorwayRules:
    """What counts as a doorway, in metres."""

    min_width: float = 0.7
    max_width: float = 4.0
    max_depth: float = 1.0
    reach: float = 5.0


def _runs(line: np.ndarray, lo: int, hi: int) -> list[tuple[int, int]]:
    """(first, last) of each run of free cells with wall at both ends, lo to hi cells long."""
    free = np.concatenate(([False], ~line, [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(free))
    out = []
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        if start > 0 and stop < line.size and lo <= stop - start <= hi:  # not the map's edge
            out.append((int(start), int(stop - 1)))
    return out


def _separates(occ: np.ndarray, r0: int, r1: int, c0: int, c1: int, margin: int) -> bool:
    """Closing rows r0..r1 x cols c0..c1 leaves its two sides (cols c0-1, c1+1) unconnected
    within `margin` cells of it."""
    from scipy import ndimage  # here: loading it costs every process a third of a second

    top, left = max(r0 - margin, 0), max(c0 - margin, 0)
    window = occ[top : r1 + margin + 1, left : c1 + margin + 1].copy()
    window[r0 - top : r1 - top + 1, c0 - left : c1 - left + 1] = True
    labels, _ = ndimage.label(~window, structure=_EIGHT)
    rows = slice(r0 - top, r1 - top + 1)
    side_a, side_b = labels[rows, c0 - left - 1], labels[rows, c1 - left + 1]
    return not set(side_a[side_a > 0].tolist()) & set(side_b[side_b > 0].tolist())


def _across_rows(occ: np.ndarray, res: float, rules: DoorwayRules) -> list[tuple[int, int, int, int]]:
    """Doorways whose gap runs along the rows axis: (r0, r1, c0, c1) in cells."""
    lo, hi = max(MIN_DOOR_CELLS, round(rules.min_width / res)), int(rules.max_width / res + 1e-9)
    depth_max, margin = max(1, int(rules.max_depth / res + 1e-9)), round(rules.reach / res)
    by_run: dict[tuple[int, int], list[int]] = {}
    for c in range(occ.shape[1]):
        for run in _runs(occ[:, c], lo, hi):
            by_run.setdefault(run, []).append(c)
    found = []
    for (r0, r1), cols in by_run.items():
        groups = np.split(np.asarray(cols), np.flatnonzero(np.diff(cols) > 1) + 1)
        for g in groups:
            c0, c1 = int(g[0]), int(g[-1])
            depth = c1 - c0 + 1
            if depth > depth_max or depth >= r1 - r0 + 1 or c0 == 0 or c1 == occ.shape[1] - 1:
                continue
            if occ[r0 : r1 + 1, [c0 - 1, c1 + 1]].any():  # not free beyond both sides
                continue
            if _separates(occ, r0, r1, c0, c1, margin):
                found.append((r0, r1, c0, c1))
    return found


def find_doorways(grid: OccupancyGrid, rules: DoorwayRules = DoorwayRules()) -> list[tuple[float, ...]]:
    """Rectangles (x, y, w, h in metres) of the doorways of `grid`, south to north, west to
    east; none overlaps another."""
    occ = np.asarray(grid.occupied, dtype=bool)
    cells = _across_rows(occ, grid.resolution, rules)
    cells += [(r0, r1, c0, c1) for c0, c1, r0, r1 in _across_rows(occ.T, grid.resolution, rules)]
    taken = np.zeros(occ.shape, dtype=bool)
    rects = []
    for r0, r1, c0, c1 in sorted(cells):
        if taken[r0 : r1 + 1, c0 : c1 + 1].any():
            continue
        taken[r0 : r1 + 1, c0 : c1 + 1] = True
        rects.append(grid.cells_rect(r0, r1, c0, c1))
    return rects
