"""Paths by steepest descent on a distance field, then shortened where line of sight allows."""

from __future__ import annotations

import math
from array import array
from collections import OrderedDict

import numpy as np

from protocol.geometry import distance, line_of_sight
from protocol.grid import OccupancyGrid

Point = tuple[float, float]

# 8-neighbourhood with step lengths in cells
_NEIGHBOURS = [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)]


def descend(field: np.ndarray, grid: OccupancyGrid, start: Point, target: Point) -> list[Point] | None:
    """Cell path from `start` down the field to its source `target`; None if unreachable.

    Each step goes to the lowest of the 8 neighbours (the first in `_NEIGHBOURS` order on a
    tie) while it is lower than the cell itself. Diagonal steps that would cut a wall corner
    are not taken, so every step is free.
    """
    found = _descent(field, grid, start)
    return None if found is None else _points(grid, start, found[0], target)


def _descent(field: np.ndarray, grid: OccupancyGrid, start: Point) -> tuple[list[int], dict] | None:
    """The cells (flat indices) of the descent from `start`, and the field's memo of path
    tails (see `plan_path`)."""
    row, col = grid.cell_of(*start)
    if not grid.in_bounds(row, col) or not math.isfinite(field[row, col]):
        return None
    nxt, tails = _downhill(field, grid)
    ny, nx = field.shape
    steps = []
    i = row * nx + col
    for _ in range(ny * nx):
        i = nxt[i]
        if i < 0:
            break
        steps.append(i)
    return steps, tails


def _points(grid: OccupancyGrid, start: Point, steps: list[int], target: Point) -> list[Point]:
    rows, cols = np.divmod(np.asarray(steps, dtype=np.int64), grid.shape[1])
    xs = grid.origin[0] + (cols + 0.5) * grid.resolution  # `center_of`, to the last bit
    ys = grid.origin[1] + (rows + 0.5) * grid.resolution
    cells = list(zip(xs.tolist(), ys.tolist(), strict=True))
    return [(float(start[0]), float(start[1])), *cells, (float(target[0]), float(target[1]))]


_downhill_cache: OrderedDict[tuple, tuple[np.ndarray, array, dict]] = OrderedDict()
_TAILS = 4096  # path tails kept per field


def _downhill(field: np.ndarray, grid: OccupancyGrid) -> tuple[array, dict]:
    """Every cell's next cell down the field (flat index; -1 at a minimum), for the whole
    field at once, and a memo of path tails: a field is descended from many starts while its
    map holds (both kept for the read-only fields of a `FieldCache`, by identity)."""
    key = (id(field), grid.digest)
    hit = _downhill_cache.get(key)
    if hit is not None and hit[0] is field:
        _downhill_cache.move_to_end(key)
        if len(hit[2]) > _TAILS:
            hit[2].clear()
        return hit[1], hit[2]
    ny, nx = field.shape
    occ = np.ones((ny + 2, nx + 2), dtype=bool)
    occ[1:-1, 1:-1] = grid.occupied
    val = np.full((ny + 2, nx + 2), np.inf)
    val[1:-1, 1:-1] = field
    cand = np.empty((len(_NEIGHBOURS), ny, nx))
    for k, (dr, dc) in enumerate(_NEIGHBOURS):
        blocked = occ[1 + dr : 1 + dr + ny, 1 + dc : 1 + dc + nx]
        if dr and dc:
            blocked = blocked | occ[1 + dr : 1 + dr + ny, 1:-1] | occ[1:-1, 1 + dc : 1 + dc + nx]
        cand[k] = np.where(blocked, np.inf, val[1 + dr : 1 + dr + ny, 1 + dc : 1 + dc + nx])
    best = np.argmin(cand, axis=0)  # the first of equal minima, as the scan in order takes
    down = np.take_along_axis(cand, best[None], axis=0)[0] < field
    steps = np.array([dr * nx + dc for dr, dc in _NEIGHBOURS])
    nxt = np.where(down, np.arange(ny * nx).reshape(ny, nx) + steps[best], -1)
    nxt = array("i", nxt.astype(np.int32).ravel().tobytes())  # compact, and read as Python ints
    tails: dict = {}
    if not field.flags.writeable:
        _downhill_cache[key] = (field, nxt, tails)
        while len(_downhill_cache) > 16:
            _downhill_cache.popitem(last=False)
    return nxt, tails


def shortcut(grid: OccupancyGrid, pts: list[Point], cells=None, tails=None) -> list[Point]:
    """Greedy string pulling: from each kept vertex jump to a far vertex still in sight.

    The reach is found by galloping then bisection, so a path of n cells costs O(log n)
    line-of-sight checks per kept vertex instead of O(n). What follows a kept vertex
    depends on the points from it on alone: with `cells` (a key per point; None for the
    first and last) and `tails` (key -> the kept vertices from that point on), a vertex
    already pulled from is not pulled from again.
    """
    if len(pts) <= 2:
        return list(pts)
    out = [pts[0]]
    kept = []  # (place in out, key) of the vertices pulled from here
    i, last = 0, len(pts) - 1
    while i < last:
        if tails is not None and i > 0:
            rest = tails.get(cells[i])
            if rest is not None:
                out[-1:] = rest
                break
            kept.append((len(out) - 1, cells[i]))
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
    for place, key in kept:
        tails[key] = tuple(out[place:])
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
    """The descent from `start`, string-pulled. Descents from nearby starts merge into the
    same cells, and from a shared cell on the pulled path is the same: it is kept per field
    (by cell and target) and read instead of pulled again."""
    found = _descent(field, grid, start)
    if found is None:
        return None
    steps, tails = found
    target = (float(target[0]), float(target[1]))
    keys = [None, *((target, c) for c in steps), None]
    return shortcut(grid, _points(grid, start, steps, target), keys, tails)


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
