"""Paths by steepest descent on a distance field, then shortened where line of sight allows."""

from __future__ import annotations

import math

import numpy as np

from agent import _descent as _compiled
from agent.memo import Recent
from protocol.geometry import distance, line_of_sight
from protocol.grid import OccupancyGrid

Point = tuple[float, float]


def descend(field: np.ndarray, grid: OccupancyGrid, start: Point, target: Point) -> list[Point] | None:
    """Cell path from `start` down the field to its source `target`; None if unreachable.

    Each step goes to the lowest of the 8 neighbours while it is lower than the cell itself;
    on a tie the first in the order (row, col) offsets (-1, 0), (1, 0), (0, -1), (0, 1),
    (-1, -1), (-1, 1), (1, -1), (1, 1). Diagonal steps that would cut a wall corner
    are not taken, so every step is free.
    """
    found = _descent(field, grid, start)
    return None if found is None else _points(grid, start, found[0], target)


def _descent(field: np.ndarray, grid: OccupancyGrid, start: Point) -> tuple[list[int], dict] | None:
    """The cells (flat indices) of the descent from `start` (compiled: agent/_descent.c, the
    rule of `descend`), and the field's memo of path tails (see `plan_path`)."""
    row, col = grid.cell_of(*start)
    if not grid.in_bounds(row, col) or not math.isfinite(field[row, col]):
        return None
    memo = _memo(field, grid)
    ny, nx = field.shape
    steps = _compiled.descent(
        np.ascontiguousarray(field, dtype=np.float64), grid.flat_occupied, ny, nx, row, col
    )
    return steps, ({} if memo is None else memo)


def _points(grid: OccupancyGrid, start: Point, steps: list[int], target: Point) -> list[Point]:
    rows, cols = np.divmod(np.asarray(steps, dtype=np.int64), grid.shape[1])
    xs = grid.origin[0] + (cols + 0.5) * grid.resolution  # `center_of`, to the last bit
    ys = grid.origin[1] + (rows + 0.5) * grid.resolution
    cells = list(zip(xs.tolist(), ys.tolist(), strict=True))
    return [(float(start[0]), float(start[1])), *cells, (float(target[0]), float(target[1]))]


_memos: Recent = Recent(16)  # (id(field), map digest) -> (field, its tails)
_MEMO_CELLS = 20000  # tails remembered per field before it starts afresh


def _memo(field: np.ndarray, grid: OccupancyGrid) -> dict | None:
    """A field's memo of pulled tails, for the read-only fields of a `FieldCache` (by
    identity): a field is descended from many starts while its map holds, and the descents
    soon merge into the same cells."""
    if field.flags.writeable:
        return None
    key = (id(field), grid.digest)
    hit = _memos.get(key)
    if hit is None or hit[0] is not field:
        hit = _memos[key] = (field, {})
    if len(hit[1]) > _MEMO_CELLS:
        hit[1].clear()
    return hit[1]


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
