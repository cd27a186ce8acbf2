"""The lidar model, shared by the world (which casts it) and the robots (which read it).

Beams are sampled at fixed steps, so a range is always a whole number of steps: the robot
recovers exactly the cells the world looked at, with no rounding disagreement.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from protocol.grid import OccupancyGrid


def angle_min(n_beams: int) -> float:
    return -np.pi


def angle_increment(n_beams: int) -> float:
    return 2.0 * np.pi / n_beams


def sample_step(grid: OccupancyGrid) -> float:
    return grid.resolution / 2.0


@lru_cache(maxsize=16)
def _template(n_beams: int, step: float, range_max: float) -> np.ndarray:
    """Offsets (beams, samples, 2) of every sample point from the sensor."""
    ang = angle_min(n_beams) + angle_increment(n_beams) * np.arange(n_beams)
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    ts = step * np.arange(1, int(np.floor(range_max / step + 1e-9)) + 1)
    out = dirs[:, None, :] * ts[None, :, None]
    out.setflags(write=False)
    return out


def _sample_cells(grid: OccupancyGrid, x: float, y: float, n_beams: int, range_max: float):
    offs = _template(n_beams, sample_step(grid), float(range_max))
    return grid.cells_of(offs + np.array([x, y]))


def cast(grid: OccupancyGrid, x: float, y: float, n_beams: int, range_max: float) -> np.ndarray:
    """float32 ranges; inf where a beam meets nothing within range_max."""
    rows, cols = _sample_cells(grid, x, y, n_beams, range_max)
    hit = grid.occupied_at(rows, cols)
    first = np.argmax(hit, axis=1)
    any_hit = hit[np.arange(hit.shape[0]), first]
    ranges = np.full(hit.shape[0], np.inf, dtype=np.float32)
    ranges[any_hit] = ((first[any_hit] + 1) * sample_step(grid)).astype(np.float32)
    return ranges


def seen_cells(grid: OccupancyGrid, x: float, y: float, ranges: np.ndarray, range_max: float):
    """Cells a scan saw free and cells it saw occupied: ((rows, cols), (rows, cols)).

    Only cells inside the grid are returned; the grid argument supplies geometry only.
    """
    n_beams = len(ranges)
    rows, cols = _sample_cells(grid, x, y, n_beams, range_max)
    n_samples = rows.shape[1]
    step = sample_step(grid)
    r = np.asarray(ranges, dtype=np.float64)
    finite = np.isfinite(r)
    hit_idx = np.full(n_beams, n_samples, dtype=np.int64)
    hit_idx[finite] = np.rint(r[finite] / step).astype(np.int64) - 1
    hit_idx = np.clip(hit_idx, 0, n_samples)
    before = np.arange(n_samples)[None, :] < hit_idx[:, None]
    ny, nx = grid.shape
    inside = (rows >= 0) & (rows < ny) & (cols >= 0) & (cols < nx)
    free = before & inside
    beams = np.nonzero(hit_idx < n_samples)[0]
    hr, hc = rows[beams, hit_idx[beams]], cols[beams, hit_idx[beams]]
    hin = (hr >= 0) & (hr < ny) & (hc >= 0) & (hc < nx)
    return (rows[free], cols[free]), (hr[hin], hc[hin])
