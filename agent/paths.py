"""Paths by steepest descent on a distance field, then shortened where line of sight allows."""

from __future__ import annotations

import math

import numpy as np

from protocol.geometry import distance, line_of_sight
from protocol.grid import OccupancyGrid

Point = tuple[float, float]

# 8-neighbourhood with step lengths in cells
_NEIGHBOURS = [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)]


def descend(field: np.ndarray, grid: OccupancyGrid, start: Point, target: Point) -> list[Point] | None:
    """Cell path from `start` down the field to its source `target`; None if unreachable.

    Diagonal steps that would cut a wall corner are not taken, so every step is free.
    """
    row, col = grid.cell_of(*start)
    if not grid.in_bounds(row, col) or not math.isfinite(field[row, col]):
        return None
    ny, nx = field.shape
    occ = grid.occupied
    pts: list[Point] = [(float(start[0]), float(start[1]))]
    for _ in range(ny * nx):
        best, best_rc = field[row, col], None
        for dr, dc in _NEIGHBOURS:
            r, c = row + dr, col + dc
            if not (0 <= r < ny and 0 <= c < nx) or occ[r, c]:
                continue
            if dr and dc and (occ[row + dr, col] or occ[row, col + dc]):
                continue
            if field[r, c] < best:
                best, best_rc = field[r, c], (r, c)
        if best_rc is None:
            break
        row, col = best_rc
        pts.append(grid.center_of(row, col))
    pts.append((float(target[0]), float(target[1])))
    return pts


def shortcut(grid: OccupancyGrid, pts: list[Point]) -> list[Point]:
    """Greedy string pulling: from each kept vertex jump to a far vertex still in sight.

    The reach is found by galloping then bisection, so a path of n cells costs O(log n)
    line-of-sight checks per kept vertex instead of O(n).
    """
    if len(pts) <= 2:
        return list(pts)
    out = [pts[0]]
    i, last = 0, len(pts) - 1
    while i < last:
        step, ok = 1, i + 1
        while i + step <= last and line_of_sight(grid, pts[i], pts[i + step]):
            ok = i + step
            step *= 2
        hi = min(i + step, last + 1)  # first index known (or assumed) not visible
        lo = ok
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if line_of_sight(grid, pts[i], pts[mid]):
                lo = mid
            else:
                hi = mid
        i = lo
        out.append(pts[i])
    return _dedupe(out)


def _dedupe(pts: list[Point]) -> list[Point]:
    out = [pts[0]]
    for p in pts[1:]:
        if distance(out[-1], p) > 1e-9:
            out.append(p)
    if len(out) == 1 and len(pts) > 1:
        out.append(pts[-1])
    return out


def plan_path(field: np.ndarray, grid: OccupancyGrid, start: Point, target: Point) -> list[Point] | None:
    pts = descend(field, grid, start, target)
    return None if pts is None else shortcut(grid, pts)


def point_at(path: list[Point], s: float) -> Point:
    """The point at arc length s along a polyline (clamped to its ends)."""
    if s <= 0:
        return path[0]
    for a, b in zip(path, path[1:], strict=False):
        seg = distance(a, b)
        if s <= seg:
            f = s / seg if seg > 0 else 0.0
            return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))
        s -= seg
    return path[-1]
