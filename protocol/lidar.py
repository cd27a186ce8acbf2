"""The lidar model, shared by the world (which casts it) and the robots (which read it).

Beams are sampled at fixed steps, so a range is always a whole number of steps: the robot
recovers exactly the cells the world looked at, with no rounding disagreement.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from protocol import _lidar as _compiled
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
    dirs[np.abs(dirs) < 1e-12] = 0.0  # axis beams exactly on the axes: sin(-pi) is -1.2e-16
    ts = step * np.arange(1, int(np.floor(range_max / step + 1e-9)) + 1)
    out = dirs[:, None, :] * ts[None, :, None]
    out.setflags(write=False)
    return out


@lru_cache(maxsize=16)
def _axes(n_beams: int, step: float, range_max: float, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """The template's x and y offsets apart, each contiguous (beams x samples, as `cast` and
    `seen_cells` read them), times `scale`: a power of two, so the products are exact."""
    offs = _template(n_beams, step, range_max)
    ox, oy = np.ascontiguousarray(offs[..., 0] * scale), np.ascontiguousarray(offs[..., 1] * scale)
    ox.setflags(write=False)
    oy.setflags(write=False)
    return ox, oy


def _power_of_two(resolution: float) -> bool:
    return math.frexp(resolution)[0] == 0.5


def _scale(resolution: float) -> float:
    """What `cast` scales the template by: with a power-of-two resolution everything is
    scaled to cells first. Scaling by a power of two is exact and commutes with rounding, so
    fl(fl(x*s + o*s) - x0*s) is fl(fl(x + o) - x0) * s to the last bit, and two
    multiplications per sample are saved."""
    return 1.0 / resolution if _power_of_two(resolution) else 1.0


def prepare(grid: OccupancyGrid, n_beams: int, range_max: float) -> None:
    """Build the beam templates that `cast` and `seen_cells` read for scans of this geometry,
    ahead of the first scan: they are kept, and a process that starts cold would otherwise
    build them during its first tick."""
    step = sample_step(grid)
    _axes(n_beams, step, float(range_max), _scale(grid.resolution))
    _axes(n_beams, step, float(range_max))


def cast(grid: OccupancyGrid, x: float, y: float, n_beams: int, range_max: float) -> np.ndarray:
    """float32 ranges; inf where a beam meets nothing within range_max.

    Each beam's samples are read in order up to the first in an occupied cell (or outside the
    grid), by a compiled loop (protocol/_lidar.c) that releases the GIL. The result is the same
    as examining every sample with `OccupancyGrid.cells_of`: the same floor((p - origin) / res)
    to the last bit (a zero origin is not subtracted, x - 0.0 being x, and a power-of-two
    resolution is applied as a scaling by its inverse, which is exact).
    """
    step = sample_step(grid)
    res = grid.resolution
    scale, power_of_two = _scale(res), _power_of_two(res)
    ox, oy = _axes(n_beams, step, float(range_max), scale)
    ny, nx = grid.shape
    first = np.empty(n_beams, dtype=np.int64)
    x0, y0 = grid.origin[0] * scale, grid.origin[1] * scale
    _compiled.first_hits(
        grid.flat_occupied, ny, nx, ox, oy, n_beams, ox.shape[1],
        x * scale, y * scale, x0, y0, res, not power_of_two, first,
    )  # fmt: skip
    ranges = np.full(n_beams, np.inf, dtype=np.float32)
    found = first >= 0
    ranges[found] = ((first[found] + 1) * step).astype(np.float32)
    return ranges


def seen_cells(
    grid: OccupancyGrid,
    x: float,
    y: float,
    ranges: np.ndarray,
    range_max: float,
    beams: np.ndarray | None = None,
):
    """Cells a scan saw free and cells it saw occupied: ((rows, cols), (rows, cols)).

    Only cells inside the grid are returned; the grid argument supplies geometry only.
    `beams` (a boolean mask) limits the work to some beams of the scan. Each beam's samples
    are read up to its range only (none past it is seen), beam after beam: the order a
    (beams, samples) array read row by row gives, without the samples past the hits.
    """
    ranges = np.asarray(ranges)
    idx = np.arange(len(ranges)) if beams is None else np.nonzero(beams)[0]
    step = sample_step(grid)
    ox, oy = _axes(len(ranges), step, float(range_max))
    n_samples = ox.shape[1]
    r = np.asarray(ranges[idx], dtype=np.float64)
    finite = np.isfinite(r)
    hit_idx = np.full(len(r), n_samples, dtype=np.int64)
    hit_idx[finite] = np.rint(r[finite] / step).astype(np.int64) - 1
    hit_idx = np.clip(hit_idx, 0, n_samples)
    counts = np.minimum(hit_idx + 1, n_samples)
    k = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)  # along the beam
    at = np.repeat(idx * n_samples, counts) + k  # flat index into the template's axes
    # `cells_of`, one axis at a time (the same arithmetic, so the same cells to the last bit)
    cols = np.floor((ox.ravel()[at] + x - grid.origin[0]) / grid.resolution).astype(np.int64)
    rows = np.floor((oy.ravel()[at] + y - grid.origin[1]) / grid.resolution).astype(np.int64)
    last = np.repeat(hit_idx, counts)
    ny, nx = grid.shape
    inside = (rows >= 0) & (rows < ny) & (cols >= 0) & (cols < nx)
    free = (k < last) & inside
    hit = (k == last) & inside
    return (rows[free], cols[free]), (rows[hit], cols[hit])


class ScanCache:
    """What a scan from a point sees, kept per point: a scan reads only the cells within its
    range, so it is reused while those cells are the same, whatever changed elsewhere (a
    planner that predicts what others saw re-asks after every piece of news)."""

    def __init__(self, n_beams: int, range_max: float, capacity: int = 64) -> None:
        self.n_beams, self.range_max, self.capacity = n_beams, float(range_max), capacity
        self._scans: dict[tuple, tuple[np.ndarray, tuple]] = {}

    def seen(self, grid: OccupancyGrid, x: float, y: float) -> np.ndarray:
        """The cells the scan `cast` from (x, y) on grid sees, free or occupied, as sorted
        flat (row-major) indices: the union of `seen_cells`, kept small."""
        reach = int(np.ceil(self.range_max / grid.resolution)) + 2
        row, col = grid.cell_of(x, y)
        ny, nx = grid.shape
        rows = slice(max(row - reach, 0), min(row + reach + 1, ny))
        window = grid.occupied[rows, max(col - reach, 0) : min(col + reach + 1, nx)]
        key = (float(x), float(y), grid.shape, grid.resolution, grid.origin)
        hit = self._scans.get(key)
        if hit is not None and np.array_equal(hit[0], window):
            return hit[1]
        ranges = cast(grid, x, y, self.n_beams, self.range_max)
        (fr, fc), (hr, hc) = seen_cells(grid, x, y, ranges, self.range_max)
        seen = np.zeros(ny * nx, dtype=bool)  # np.unique, by a mask: no sort
        seen[fr * nx + fc] = True
        seen[hr * nx + hc] = True
        cells = np.flatnonzero(seen).astype(np.int32)
        if len(self._scans) >= self.capacity:
            self._scans.pop(next(iter(self._scans)))
        self._scans[key] = (window.copy(), cells)
        return cells
