"""Line of sight and straight-line motion on an occupancy grid.

One traversal serves the radio (who hears whom), the planner (relay placement, path
shortcuts) and the world (where motion stops), so all three agree to the last cell.
It is a supercover: a segment through the shared corner of two cells touches both, so
line of sight never slips through a diagonal gap between two wall cells.
"""

from __future__ import annotations

import math

import numpy as np

from protocol import _los
from protocol.grid import OccupancyGrid


def _start(grid: OccupancyGrid, a: tuple[float, float], b: tuple[float, float]) -> tuple:
    """The walk's start: first and last cell, steps, and where it first crosses a column and a
    row line (as fractions of a->b) and how far apart those crossings are."""
    u0, v0 = grid.to_cells(*a)
    u1, v1 = grid.to_cells(*b)
    du, dv = u1 - u0, v1 - v0
    col, row = math.floor(u0), math.floor(v0)
    inf = math.inf
    if du != 0.0:
        next_u = col + 1 if du > 0 else col
        t_max_c, t_delta_c = (next_u - u0) / du, abs(1.0 / du)
    else:
        t_max_c, t_delta_c = inf, inf
    if dv != 0.0:
        next_v = row + 1 if dv > 0 else row
        t_max_r, t_delta_r = (next_v - v0) / dv, abs(1.0 / dv)
    else:
        t_max_r, t_delta_r = inf, inf
    step_c = 1 if du > 0 else -1
    step_r = 1 if dv > 0 else -1
    return row, col, math.floor(v1), math.floor(u1), step_r, step_c, t_max_r, t_max_c, t_delta_r, t_delta_c


def supercover(grid: OccupancyGrid, a: tuple[float, float], b: tuple[float, float]):
    """Yield (t, row, col) for every cell the segment a->b touches, in order.

    t in [0, 1] is where the segment enters the cell (0 for the first). When the
    segment passes exactly through a grid corner, both side cells are yielded too.
    """
    row, col, end_row, end_col, step_r, step_c, t_max_r, t_max_c, t_delta_r, t_delta_c = _start(grid, a, b)
    yield 0.0, row, col
    n = abs(end_col - col) + abs(end_row - row)
    while n > 0:
        if abs(t_max_c - t_max_r) < 1e-9 and col != end_col and row != end_row:
            t = t_max_c
            if t > 1.0 + 1e-9:
                break
            # exactly through a corner: both side cells are touched
            yield t, row, col + step_c
            yield t, row + step_r, col
            col += step_c
            row += step_r
            t_max_c += t_delta_c
            t_max_r += t_delta_r
            n -= 2
        elif row == end_row or (col != end_col and t_max_c < t_max_r):
            t = t_max_c
            if t > 1.0 + 1e-9:
                break
            col += step_c
            t_max_c += t_delta_c
            n -= 1
        else:
            t = t_max_r
            if t > 1.0 + 1e-9:
                break
            row += step_r
            t_max_r += t_delta_r
            n -= 1
        yield t, row, col


def line_of_sight(grid: OccupancyGrid, a: tuple[float, float], b: tuple[float, float]) -> bool:
    """True when no cell the segment touches is occupied (or outside the grid)."""
    return first_blocked(grid, a, b) is None


def first_blocked(grid: OccupancyGrid, a: tuple[float, float], b: tuple[float, float]) -> float | None:
    """Fraction of a->b at which the segment first enters an occupied cell, or None.

    `supercover`'s walk compiled (protocol/_los.c), step for step in the same arithmetic:
    the planner, the radio and the world ask this hundreds of thousands of times a trial."""
    ny, nx = grid.shape
    x0, y0 = grid.origin
    return _los.first_blocked(grid.flat_occupied, ny, nx, x0, y0, grid.resolution, a[0], a[1], b[0], b[1])


def advance(grid: OccupancyGrid, a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
    """Move from a toward b; stop at the last free position before an occupied cell."""
    t = first_blocked(grid, a, b)
    if t is None:
        return (float(b[0]), float(b[1]))
    length = math.hypot(b[0] - a[0], b[1] - a[1])
    if length <= 0.0:
        return (float(a[0]), float(a[1]))
    # back off a millimetre from the boundary so the robot stays in a free cell
    t = max(0.0, t - 1e-3 / length)
    return (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))


def distance(a, b) -> float:
    return math.hypot(b[0] - a[0], b[1] - a[1])


def polyline_length(points) -> float:
    pts = np.asarray(points, dtype=float)
    if len(pts) < 2:
        return 0.0
    return float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))
