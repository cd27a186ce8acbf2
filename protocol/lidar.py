"""The lidar model, shared by the world (which casts it) and the robots (which read it).

Beams are sampled at fixed steps, so a range is always a whole number of steps: the robot
recovers exactly the cells the world looked at, with no rounding disagreement.
"""

from __future__ import annotations

import math
import threading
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
    dirs[np.abs(dirs) < 1e-12] = 0.0  # axis beams exactly on the axes: sin(-pi) is -1.2e-16
    ts = step * np.arange(1, int(np.floor(range_max / step + 1e-9)) + 1)
    out = dirs[:, None, :] * ts[None, :, None]
    out.setflags(write=False)
    return out


_CHUNK = 24  # samples per beam examined at a time: most beams end early indoors
_padded_cache: dict[tuple, tuple[np.ndarray, int]] = {}


def _padded(grid: OccupancyGrid, pad: int) -> tuple[np.ndarray, int]:
    """The grid as a flat array, its cells first and an occupied border `pad` cells wide after
    them on each axis: no bounds checks, and no offset either. A cell less than `pad` outside
    the grid on the low side has a negative index, which wraps (as numpy indices do) into the
    border of the high side: row -1 into the last row, column -1 of row r into the last
    column of row r - 1."""
    key = (grid.digest, pad)
    hit = _padded_cache.get(key)
    if hit is None:
        ny, nx = grid.shape
        occ = np.ones((ny + pad, nx + pad), dtype=bool)
        occ[:ny, :nx] = grid.occupied
        hit = (occ.ravel(), nx + pad)
        if len(_padded_cache) > 8:
            _padded_cache.clear()
        _padded_cache[key] = hit
    return hit


@lru_cache(maxsize=16)
def _axes(n_beams: int, step: float, range_max: float, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """The template's x and y offsets apart, each contiguous (`seen_cells` reads them flat;
    `cast` cuts them into chunks), times `scale`: a power of two, so the products are exact."""
    offs = _template(n_beams, step, range_max)
    ox, oy = np.ascontiguousarray(offs[..., 0] * scale), np.ascontiguousarray(offs[..., 1] * scale)
    ox.setflags(write=False)
    oy.setflags(write=False)
    return ox, oy


@lru_cache(maxsize=16)
def _chunks(n_beams: int, step: float, range_max: float, scale: float) -> tuple:
    """The template cut into chunks of samples, (first sample, x offsets, y offsets), each
    offset array (beams, samples of the chunk) contiguous: the beams still going are then
    picked by whole rows (`take`), which numpy does far faster than a mixed index."""
    ox, oy = _axes(n_beams, step, range_max, scale)
    out = []
    for s0 in range(0, ox.shape[1], _CHUNK):
        cx, cy = np.ascontiguousarray(ox[:, s0 : s0 + _CHUNK]), np.ascontiguousarray(oy[:, s0 : s0 + _CHUNK])
        cx.setflags(write=False)
        cy.setflags(write=False)
        out.append((s0, cx, cy))
    return tuple(out)


_scratch = threading.local()  # per thread: a bus callback may cast while the main loop does


def _buffers(n_beams: int, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Work arrays for a chunk of every beam, kept and reused: a fresh array of this size per
    step of every chunk cost more than the arithmetic done in it."""
    bufs = getattr(_scratch, "bufs", None)
    if bufs is None:
        bufs = _scratch.bufs = {}
    arrays = bufs.get((n_beams, width))
    if arrays is None:
        shape = (n_beams, width)
        arrays = bufs[(n_beams, width)] = (
            np.empty(shape),  # columns
            np.empty(shape),  # rows, then flat indices in float
            np.empty(shape, np.intp),  # flat indices
            np.empty(shape, bool),  # occupied or not
        )
    return arrays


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
    _chunks(n_beams, step, float(range_max), _scale(grid.resolution))
    _axes(n_beams, step, float(range_max))


def cast(grid: OccupancyGrid, x: float, y: float, n_beams: int, range_max: float) -> np.ndarray:
    """float32 ranges; inf where a beam meets nothing within range_max.

    Beams are advanced a chunk of samples at a time and only those still free go on, so a
    scan in a room costs a fraction of the full beams x samples array. The result is the
    same as examining every sample with `OccupancyGrid.cells_of`: the same floor((p - origin)
    / res) to the last bit (a zero origin is not subtracted, x - 0.0 being x, and a power-of-two
    resolution is applied as a scaling by its inverse, which is exact). The arithmetic is done
    in place, in work arrays kept between scans.
    """
    step = sample_step(grid)
    res = grid.resolution
    scale, power_of_two = _scale(res), _power_of_two(res)
    chunks = _chunks(n_beams, step, float(range_max), scale)
    pad = int(np.ceil(range_max / res)) + 2
    flat, width = _padded(grid, pad)
    x0, y0 = grid.origin[0] * scale, grid.origin[1] * scale
    x, y = x * scale, y * scale
    first = np.full(n_beams, -1, dtype=np.int64)
    beam_ids = np.arange(n_beams)
    live = None  # every beam until the first chunk stops some
    for s0, ox, oy in chunks:
        n = n_beams if live is None else live.size
        cols, rows, flat_idx, hit = (b[:n] for b in _buffers(n_beams, ox.shape[1]))
        if live is None:
            np.add(ox, x, out=cols)
            np.add(oy, y, out=rows)
        else:
            # modes other than numpy's default "raise" write straight into `out` (that one goes
            # through a buffer of its own); the indices are all in range, so none is clipped
            ox.take(live, axis=0, out=cols, mode="clip")
            cols += x
            oy.take(live, axis=0, out=rows, mode="clip")
            rows += y
        for v, o in ((cols, x0), (rows, y0)):
            if o != 0.0:
                v -= o
            if not power_of_two:
                v /= res
            np.floor(v, out=v)
        # the flat index of the padded grid, in float: whole numbers far below 2**53 are exact
        rows *= width
        rows += cols
        flat_idx[...] = rows
        flat.take(flat_idx, out=hit, mode="wrap")  # a negative index wraps, as `_padded` counts on
        at = hit.argmax(axis=1)  # a beam's first occupied sample in the chunk, or 0 for none
        got = hit[beam_ids[:n], at]
        held = beam_ids if live is None else live
        first[held[got]] = s0 + at[got]
        live = held[~got]
        if live.size == 0:
            break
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
