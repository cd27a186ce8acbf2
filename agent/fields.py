"""Geodesic distance fields by the fast marching method, on one of two backends.

`skfmm` (the reference: scikit-fmm's march, ported operation for operation to agent/_skfmm.c, so
its values are scikit-fmm's to the bit, which the tests check against scikit-fmm itself, while
it releases the GIL and costs no N-dimensional indexing) and `fast` (agent.marcher: compiled,
GIL-free, costs only the cells it accepts). Obstacles are out of the march; cells the front
cannot reach read inf, never 0. The front is seeded with a small circle around the exact source
point (not a single cell), so distances are measured from the point itself.
"""

from __future__ import annotations

import math
import os
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache

import numpy as np

from agent import _regions, _skfmm
from agent.memo import Recent
from protocol.config import FIELD_BACKENDS as BACKENDS
from protocol.config import FieldBackend as Backend
from protocol.grid import OccupancyGrid

_MASKED = np.finfo(float).max  # what scikit-fmm's march leaves where it froze nothing
SEED_RADIUS_CELLS = 0.75  # > sqrt(2)/2: the source's own cell centre is always inside the seed


@lru_cache(maxsize=8)
def _centres(shape: tuple[int, int], resolution: float, origin: tuple[float, float]):
    ny, nx = shape
    xs = origin[0] + (np.arange(nx) + 0.5) * resolution
    ys = origin[1] + (np.arange(ny) + 0.5) * resolution
    return xs[None, :], ys[:, None]


_WINDOW = 3  # cells around the source where the seed's signed distance is written exactly


def _seed(grid: OccupancyGrid, source: tuple[float, float]):
    """The seed circle round `source`: its radius (m), the window of cells round the source
    cell, the signed distance of the window's cell centres to the circle, and which of the
    window's free cells are inside it."""
    row, col = grid.cell_of(*source)
    ny, nx = grid.shape
    res = grid.resolution
    r0 = SEED_RADIUS_CELLS * res
    win = (
        slice(max(row - _WINDOW, 0), min(row + _WINDOW + 1, ny)),
        slice(max(col - _WINDOW, 0), min(col + _WINDOW + 1, nx)),
    )
    xs, ys = _centres(grid.shape, res, grid.origin)
    local = np.hypot(xs[:, win[1]] - source[0], ys[win[0], :] - source[1]) - r0
    return r0, win, local, (local < 0) & ~grid.occupied[win]


def distance_field(
    grid: OccupancyGrid, source: tuple[float, float], within: float | None = None, backend: Backend = "skfmm"
) -> np.ndarray:
    """Geodesic distance (m) from `source` to every cell centre; inf where unreachable.

    `within` (m): the march stops past that distance and the cells beyond read inf; the
    march accepts cells in order of distance, so the ones within are what the whole field
    has, to the last bit (a reader that needs nothing farther pays for no more). On `skfmm`
    such a march runs on a window of the grid round the source, unless that is nearly the
    whole grid: its set-up costs every cell it is given, not only the ones it marches."""
    row, col = grid.cell_of(*source)
    if grid.is_occupied_cell(row, col):
        return np.full(grid.shape, np.inf)
    if backend == "fast":
        return _fast_field(grid, source, within)
    if backend != "skfmm":
        raise ValueError(f"unknown field backend {backend!r} (known: {', '.join(BACKENDS)})")
    return _skfmm_field(grid, source, within, _ported)


def scikit_fmm_field(
    grid: OccupancyGrid, source: tuple[float, float], within: float | None = None
) -> np.ndarray:
    """`distance_field(grid, source, within)` as scikit-fmm itself marches it: what the
    `skfmm` backend's compiled march, ported from it, must give to the bit (the tests), and
    the library's own cost (the benchmarks). No robot needs it."""
    return _skfmm_field(grid, source, within, _library)


def _skfmm_field(grid: OccupancyGrid, source: tuple[float, float], within: float | None, engine):
    """The `skfmm` backend's field, its march by `engine` (`_ported`, or scikit-fmm itself)."""
    row, col = grid.cell_of(*source)
    if grid.is_occupied_cell(row, col):
        return np.full(grid.shape, np.inf)
    r0, win, local, inside = _seed(grid, source)
    narrow = 0.0 if within is None else max(within - r0, 0.0) + 2 * grid.resolution  # 0: no band
    field = None
    if within is not None:
        box = _window(grid, row, col, narrow + r0)
        if box is not None:
            field = _march(grid, box, win, local, r0, narrow, engine)
    if field is None:
        whole = (slice(0, grid.shape[0]), slice(0, grid.shape[1]))
        field = _march(grid, whole, win, local, r0, narrow, engine)
    if field is None:  # nothing to march into: the source cell is walled in
        field = np.full(grid.shape, np.inf)
        field[row, col] = float(np.hypot(*(np.array(grid.center_of(row, col)) - source)))
        return field
    # seed cells: the exact Euclidean distance is known
    field[win][inside] = local[inside] + r0
    return field


def _fast_field(grid: OccupancyGrid, source: tuple[float, float], within: float | None) -> np.ndarray:
    from agent.marcher import march  # compiled on first use: not in every importer's start-up

    row, col = grid.cell_of(*source)
    r0, win, local, inside = _seed(grid, source)
    rows, cols = np.nonzero(inside)
    limit = math.inf if within is None else max(within - r0, 0.0) + 2 * grid.resolution + r0
    field = march(
        grid.occupied,
        (rows + win[0].start).astype(np.int64),
        (cols + win[1].start).astype(np.int64),
        (local[inside] + r0).astype(np.float64),
        float(grid.resolution),
        limit,
    )
    if np.count_nonzero(np.isfinite(field)) <= len(rows):  # nothing to march into: walled in
        field = np.full(grid.shape, np.inf)
        field[row, col] = float(np.hypot(*(np.array(grid.center_of(row, col)) - source)))
    return field


# cells kept between a band's marched cells and a side of its window that is not the grid's
# own: the march writes only next to the cells it has accepted and reads at most 3 cells from
# them (its second-order stencil), so with none accepted this near a side it needed nothing
# beyond (the test shrinks windows to check that this is seen)
_MARGIN = 4


def _window(grid: OccupancyGrid, row: int, col: int, reach_m: float) -> tuple[slice, slice] | None:
    """The window of the grid a band of `reach_m` round cell (row, col) is marched on, or None
    where it would be nearly the whole grid. The window is a guess: the march stays within
    the straight line of the band's reach (the marched distance is the geodesic's, which is
    no shorter, to within centimetres), plus a metre; `_march` checks that it held."""
    h = int(np.ceil((reach_m + 1.0) / grid.resolution)) + 2 * _MARGIN
    ny, nx = grid.shape
    rows = slice(max(row - h, 0), min(row + h + 1, ny))
    cols = slice(max(col - h, 0), min(col + h + 1, nx))
    if (rows.stop - rows.start) * (cols.stop - cols.start) > 0.9 * ny * nx:
        return None
    return rows, cols


def _ported(phi: np.ndarray, occupied: np.ndarray, res: float, narrow: float) -> np.ndarray | None:
    """scikit-fmm's march (agent/_skfmm.c): signed distances, _MASKED where nothing froze;
    None where phi has no zero contour."""
    d = np.empty(occupied.shape)
    mask = np.ascontiguousarray(occupied).view(np.uint8)
    return d if _skfmm.distance(phi, mask, *occupied.shape, float(res), float(narrow), d) else None


def _library(phi: np.ndarray, occupied: np.ndarray, res: float, narrow: float) -> np.ndarray | None:
    """`_ported`, by scikit-fmm itself (imported here only)."""
    import skfmm

    try:
        d = skfmm.distance(np.ma.MaskedArray(phi, occupied), dx=res, narrow=narrow)
    except ValueError:  # no zero contour
        return None
    return np.where(np.ma.getmaskarray(d), _MASKED, np.ma.getdata(d))


def _march(grid: OccupancyGrid, box: tuple[slice, slice], win, local, r0: float, narrow: float, engine):
    """The field marched on the grid's window `box` (the whole grid, or a band's window), inf
    outside it; None where the march reached within `_MARGIN` cells of a side of the window
    inside the grid (it may have needed cells beyond: march on the whole grid instead), or
    had nothing to march into. The marcher sees the same cells in the same order, so what it
    accepts is the same, to the last bit, as on the whole grid."""
    rows, cols = box
    occupied = grid.occupied[box]
    # the march only reads phi's sign, and its values next to the zero level set: write the
    # exact signed distance near the seed and a positive constant everywhere else
    phi = np.full(occupied.shape, 1.0)
    seed = (slice(win[0].start - rows.start, win[0].stop - rows.start),
            slice(win[1].start - cols.start, win[1].stop - cols.start))  # fmt: skip
    phi[seed] = np.minimum(local, 1.0)
    d = engine(phi, occupied, grid.resolution, narrow)
    if d is None:
        return None  # nothing to march into
    marched = (d != _MASKED) & ~occupied
    ny, nx = grid.shape
    m = _MARGIN
    if (
        (rows.start > 0 and marched[:m].any())
        or (rows.stop < ny and marched[-m:].any())
        or (cols.start > 0 and marched[:, :m].any())
        or (cols.stop < nx and marched[:, -m:].any())
    ):
        return None
    inner = np.where(marched, d + r0, np.inf)
    if inner.shape == grid.shape:
        return inner
    field = np.full(grid.shape, np.inf)
    field[box] = inner
    return field


def regions(grid: OccupancyGrid, cache: FieldCache) -> np.ndarray:
    """The 4-connected free regions of the grid, labelled (0: occupied), kept per map: the
    march moves between 4-neighbours, so a field is finite exactly on the regions of its
    seed cells."""
    key = ("regions", grid.digest)
    labels = cache.extra.get(key)
    if labels is None:
        labels = np.empty(grid.shape, dtype=np.int32)
        _regions.label(grid.flat_occupied, *grid.shape, labels)  # compiled: agent/_regions.c
        labels.setflags(write=False)
        cache.extra[key] = labels
    return labels


def reach(grid: OccupancyGrid, source: tuple[float, float], cache: FieldCache) -> np.ndarray:
    """Where `distance_field(grid, source)` is finite, without the march: the regions of
    the seed's free cells (the circle can cross a corner into a diagonal cell), or the
    source cell alone where those regions hold no cell outside the seed to march into."""
    row, col = grid.cell_of(*source)
    if grid.is_occupied_cell(row, col):
        return np.zeros(grid.shape, dtype=bool)
    _, win, local, inside = _seed(grid, source)
    labels = regions(grid, cache)
    seeded = np.unique(labels[win][local < 0])
    out = np.isin(labels, seeded[seeded > 0])
    if out.sum() == np.count_nonzero(inside):
        out[:] = False
        out[row, col] = True
    return out


def value_at(field: np.ndarray, grid: OccupancyGrid, point: tuple[float, float]) -> float:
    row, col = grid.cell_of(*point)
    if not grid.in_bounds(row, col):
        return float("inf")
    return float(field[row, col])


def values_at(fields, grid: OccupancyGrid, points) -> np.ndarray:
    """(points x fields) array of `value_at`: one matrix of costs, read in one go."""
    rows, cols = grid.cells_of(np.asarray(points, dtype=float).reshape(-1, 2))
    ny, nx = grid.shape
    inside = (rows >= 0) & (rows < ny) & (cols >= 0) & (cols < nx)
    out = np.full((len(rows), len(fields)), np.inf)
    for j, f in enumerate(fields):
        out[inside, j] = f[rows[inside], cols[inside]]
    return out


# a band's first width (m): this many times the straight line to the nearest point, plus this
# much; a path indoors is rarely half as long again as the straight line, and a march this
# short costs a fifth of the whole one
BAND_STRETCH, BAND_SLACK = 1.5, 10.0


EXTRA_ENTRIES = 64  # per-map results kept beside the fields (a region map of 800 x 800 is 2.5 MB)


class FieldCache:
    """Fields by (map digest, source point): a belief that did not change costs no FMM.

    Beside whole fields it keeps bands (fields marched to a distance, exact where finite),
    at most one per map and source, the widest asked for: a reader that needs the field
    only as far as some point pays for no more."""

    def __init__(self, capacity: int = 128, max_bytes: int = 256 * 2**20, backend: Backend = "skfmm") -> None:
        """At most `capacity` fields and `max_bytes` of them (a field of an 800 x 800 map is
        5 MB): evicting one only costs its recomputation. `backend` marches them."""
        if backend not in BACKENDS:
            raise ValueError(f"unknown field backend {backend!r} (known: {', '.join(BACKENDS)})")
        self.backend = backend
        self.capacity = capacity
        self.max_bytes = max_bytes
        self._fields: OrderedDict[tuple, np.ndarray] = OrderedDict()
        self._bands: dict[tuple, float] = {}  # (map, source) -> the width of its cached band
        self.computed = 0
        self.extra: Recent = Recent(EXTRA_ENTRIES)  # other per-map results planners keep beside the fields
        self._ready: dict[tuple[float, float], np.ndarray] = {}  # marched ahead by `fields`

    def field(
        self, grid: OccupancyGrid, source: tuple[float, float], within: float | None = None
    ) -> np.ndarray:
        """The whole field; with `within`, one that is exact up to that distance (and
        wherever it is finite: a wider band, or the whole field, if cached) and inf beyond."""
        whole = (grid.digest, float(source[0]), float(source[1]))
        f = self._cached(whole, within)
        if f is not None:
            return f
        f = self._ready.get((whole[1], whole[2])) if within is None else None
        if f is None:
            f = distance_field(grid, source, within, self.backend)
        f.setflags(write=False)
        self.computed += 1
        # a field replaces the narrower band of its source: it answers all that one did
        band = self._bands.pop(whole, None)
        if band is not None:
            self._fields.pop((*whole, band), None)
        if within is None:
            self._fields[whole] = f
        else:
            self._fields[(*whole, float(within))] = f
            self._bands[whole] = float(within)
        while len(self._fields) > max(1, min(self.capacity, self.max_bytes // f.nbytes)):
            key, _ = self._fields.popitem(last=False)
            if len(key) == 4:
                del self._bands[key[:3]]
        return f

    def fields(self, grid: OccupancyGrid, sources) -> list[np.ndarray]:
        """The whole fields of several sources, as `field` gives them one by one (and cached in
        the same order); the missing ones march together on threads (both marches release the
        GIL, and give the same values on any thread)."""
        missing = list(dict.fromkeys(
            (float(s[0]), float(s[1])) for s in sources
            if (grid.digest, float(s[0]), float(s[1])) not in self._fields
        ))  # fmt: skip
        if len(missing) > 1:
            marched = _pool().map(lambda s: distance_field(grid, s, None, self.backend), missing)
            self._ready = dict(zip(missing, marched, strict=True))
            try:
                return [self.field(grid, s) for s in sources]
            finally:
                self._ready = {}
        return [self.field(grid, s) for s in sources]

    def _cached(self, whole: tuple, within: float | None) -> np.ndarray | None:
        key = whole
        if key not in self._fields:
            band = self._bands.get(whole)
            if within is None or band is None or band < within:
                return None
            key = (*whole, band)
        self._fields.move_to_end(key)
        return self._fields[key]

    def reaching(self, grid: OccupancyGrid, source: tuple[float, float], points) -> np.ndarray:
        """A field from `source` exact as far as the nearest of `points` that it reaches at
        all: the whole field's values, to the bit, wherever it is finite, and finite at that
        point. A descent from the point, or the least of the values at the points, reads the
        same as on the whole field; the march goes no farther than needed, in bands that
        double from a guess made from the straight line."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        rows, cols = grid.cells_of(pts)
        ny, nx = grid.shape
        inside = (rows >= 0) & (rows < ny) & (cols >= 0) & (cols < nx)
        rows, cols = rows[inside], cols[inside]

        def reaches(f: np.ndarray) -> bool:
            return bool(np.isfinite(f[rows, cols]).any())

        whole = (grid.digest, float(source[0]), float(source[1]))
        band = self._bands.get(whole, 0.0)
        for key in (whole, (*whole, band)):
            f = self._fields.get(key)
            if f is not None and (key is whole or reaches(f)):
                self._fields.move_to_end(key)
                return f
        if not reach(grid, source, self)[rows, cols].any():
            return _unreached(grid.shape)  # as the whole field reads there: inf
        straight = float(np.hypot(*(pts[inside] - np.asarray(source, dtype=float)).T).min())
        width = max(BAND_STRETCH * straight + BAND_SLACK, band * 2)
        while width < grid.width + grid.height:
            f = self.field(grid, source, within=width)
            if reaches(f):
                return f
            width *= 2
        return self.field(grid, source)


FIELD_THREADS = min(4, os.cpu_count() or 1)  # threads a plan's fields march on


@lru_cache(maxsize=1)
def _pool() -> ThreadPoolExecutor:
    return ThreadPoolExecutor(FIELD_THREADS, thread_name_prefix="fields")


def release_threads() -> None:
    """End the field threads, if any (made again when next needed)."""
    if _pool.cache_info().currsize:
        _pool().shutdown(wait=True)
        _pool.cache_clear()


@lru_cache(maxsize=4)
def _unreached(shape: tuple[int, int]) -> np.ndarray:
    f = np.full(shape, np.inf)
    f.setflags(write=False)
    return f
