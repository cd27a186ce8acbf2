"""The two distance-field backends: `fast` against `skfmm` on the office maps, both against
the exact distance (open space, and round one wall), the edge cases, and determinism; and
`skfmm`'s compiled march (agent/_skfmm.c) against scikit-fmm itself, bit for bit.

Against the exact distance, beyond 3 m of the source: the median cell within 1 % (1.5 % round
the wall's corners), nine cells in ten within 2 % (3 % round the wall). Both backends march at
second order from a seed circle of 0.75 cells, and err most near the source and along the
grid's diagonals."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from agent.fields import BACKENDS, FieldCache, _library, _ported, distance_field, scikit_fmm_field
from protocol.grid import OccupancyGrid
from world_sim.maps import load_map

RES = 0.5


def centres(shape):
    """x and y of every cell centre, as two arrays of the grid's shape."""
    return np.meshgrid((np.arange(shape[1]) + 0.5) * RES, (np.arange(shape[0]) + 0.5) * RES)


def relative_errors(field, exact, beyond=3.0):
    m = np.isfinite(exact) & (exact > beyond)
    assert np.isfinite(field[m]).all()
    return np.abs(field[m] - exact[m]) / exact[m]


@pytest.mark.parametrize("backend", BACKENDS)
def test_open_space_is_the_straight_line(backend):
    grid = OccupancyGrid(np.zeros((120, 120), dtype=bool), RES)
    source = (20.2, 30.1)
    x, y = centres(grid.shape)
    rel = relative_errors(
        distance_field(grid, source, backend=backend), np.hypot(x - source[0], y - source[1])
    )
    assert np.median(rel) < 0.01
    assert np.percentile(rel, 90) < 0.02


def segment_clear(a, b, box) -> bool:
    """Whether segment a-b stays out of the open rectangle box = (x0, x1, y0, y1)."""
    x0, x1, y0, y1 = box
    s = np.linspace(0.0, 1.0, 400)
    x, y = a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])
    return not np.any((x > x0 + 1e-9) & (x < x1 - 1e-9) & (y > y0 + 1e-9) & (y < y1 - 1e-9))


@pytest.mark.parametrize("backend", BACKENDS)
def test_round_one_wall_is_the_analytic_geodesic(backend):
    """A wall from the grid's edge up to y = 40 m: behind it the way goes over its corners."""
    occ = np.zeros((120, 120), dtype=bool)
    box = (29.0, 31.0, -1.0, 40.0)
    occ[: int(40 / RES), int(29 / RES) : int(31 / RES)] = True
    grid = OccupancyGrid(occ, RES)
    source, left, right = (20.2, 20.1), (29.0, 40.0), (31.0, 40.0)
    x, y = centres(grid.shape)
    field = distance_field(grid, source, backend=backend)
    cells = [(r, c) for r in range(0, 120, 3) for c in range(0, 120, 3) if not occ[r, c]]
    exact, got = [], []
    for r, c in cells:
        t = (x[r, c], y[r, c])
        ways = [math.dist(source, t)] if segment_clear(source, t, box) else []
        if segment_clear(left, t, box):
            ways.append(math.dist(source, left) + math.dist(left, t))
        if segment_clear(right, t, box):
            ways.append(math.dist(source, left) + math.dist(left, right) + math.dist(right, t))
        exact.append(min(ways))
        got.append(field[r, c])
    rel = relative_errors(np.array(got), np.array(exact))
    assert np.median(rel) < 0.015
    assert np.percentile(rel, 90) < 0.03


@pytest.mark.parametrize("name", ["office", "office-2x2"])
def test_fast_agrees_with_skfmm_on_the_office_maps(name):
    """Same reach everywhere; values within 0.5 % (median) and 3 % (99th percentile) of
    scikit-fmm's beyond 3 m of the source."""
    grid = load_map(name).prior
    rng = np.random.default_rng(7)
    free = np.argwhere(~grid.occupied)
    for r, c in free[rng.choice(len(free), 6, replace=False)]:
        source = grid.center_of(int(r), int(c))
        ref = distance_field(grid, source, backend="skfmm")
        fast = distance_field(grid, source, backend="fast")
        assert (np.isfinite(ref) == np.isfinite(fast)).all()
        rel = relative_errors(fast, ref)
        assert np.median(rel) < 0.005
        assert np.percentile(rel, 99) < 0.03


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_sealed_room_is_infinite_and_a_source_in_a_wall_reaches_nothing(backend):
    occ = np.zeros((40, 40), dtype=bool)
    occ[10:30, 10:12] = occ[10:30, 28:30] = occ[10:12, 10:30] = occ[28:30, 10:30] = True
    grid = OccupancyGrid(occ, RES)
    outside = distance_field(grid, (2.0, 2.0), backend=backend)
    assert np.isinf(outside[14:26, 14:26]).all()
    assert np.isfinite(outside[2, 2]) and np.isfinite(outside[35, 35])
    inside = distance_field(grid, (10.0, 10.0), backend=backend)
    assert np.isinf(inside[2, 2]) and np.isfinite(inside[20, 20])
    assert np.isinf(distance_field(grid, (5.2, 10.0), backend=backend)).all()  # in the wall


def test_fast_fields_are_the_same_bit_for_bit_on_repeated_calls_and_from_threads():
    grid = load_map("office").prior
    sources = [(5.0, 5.0), (80.0, 80.0), (30.0, 60.0), (62.0, 20.0)]
    first = {s: distance_field(grid, s, backend="fast") for s in sources}
    out: dict = {}

    def work(i: int) -> None:
        out[i] = [distance_field(grid, s, backend="fast") for s in sources]

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for fields in out.values():
        for s, f in zip(sources, fields, strict=True):
            assert np.array_equal(f, first[s])


def test_a_fast_band_is_the_whole_field_where_it_is_finite():
    grid = load_map("office").prior
    rng = np.random.default_rng(3)
    free = np.argwhere(~grid.occupied)
    for r, c in free[rng.choice(len(free), 20, replace=False)]:
        source = grid.center_of(int(r), int(c))
        whole = distance_field(grid, source, backend="fast")
        for within in (3.0, 12.0):
            band = distance_field(grid, source, within=within, backend="fast")
            finite = np.isfinite(band)
            assert np.array_equal(band[finite], whole[finite])
            assert (finite >= (whole <= within)).all()  # everything within is there


def test_an_unknown_backend_is_named():
    with pytest.raises(ValueError, match="unknown field backend 'gpu'"):
        FieldCache(backend="gpu")


@pytest.mark.parametrize("backend", BACKENDS)
def test_fields_together_are_the_fields_one_by_one(backend):
    """`FieldCache.fields` (on threads, for the fast backend) gives and keeps what `field`
    gives, source by source, in the same order."""
    grid = load_map("office").prior
    sources = [(5.0, 5.0), (80.0, 80.0), (30.0, 60.0), (5.0, 5.0), (62.0, 20.0)]
    together, alone = FieldCache(backend=backend), FieldCache(backend=backend)
    together.field(grid, sources[2])
    alone.field(grid, sources[2])
    got = together.fields(grid, sources)
    want = [alone.field(grid, s) for s in sources]
    assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))
    assert together.computed == alone.computed == 4
    assert list(together._fields) == list(alone._fields)


# -- the skfmm backend's march is scikit-fmm's ------------------------------------------------------


def test_the_compiled_march_gives_scikit_fmms_values_to_the_bit():
    """Random grids, masks, spacings and narrow bands; phi a seed circle as the backend writes
    it, or noise with ties and zeros (which exercise the heap's order of equal values)."""
    rng = np.random.default_rng(11)
    kinds = set()
    for trial in range(300):
        ny, nx = (int(v) for v in rng.integers(2, 50, size=2))
        mask = rng.random((ny, nx)) < rng.uniform(0.0, 0.5)
        yy, xx = np.mgrid[0:ny, 0:nx] + 0.5
        circle = np.hypot(yy - rng.uniform(0, ny), xx - rng.uniform(0, nx)) - rng.uniform(0.3, 4)
        phi = np.minimum(circle, 1.0)
        if trial % 3 == 0:
            phi = np.round(rng.normal(size=(ny, nx)), 1)  # ties, and zeros
        dx = float(rng.choice([0.1, 0.25, 0.5, 1.0]))
        narrow = float(rng.choice([0.0, rng.uniform(0.2, 8.0)]))
        want, got = _library(phi, mask, dx, narrow), _ported(phi, mask, dx, narrow)
        kinds.add(want is None)
        assert (got is None) == (want is None), trial
        if want is not None:
            assert np.array_equal(got.view(np.int64), want.view(np.int64)), trial
    assert kinds == {True, False}  # both outcomes were met


@pytest.mark.parametrize("within", [None, 6.0, 25.0])
def test_skfmm_fields_on_the_office_map_are_scikit_fmms(within):
    grid = load_map("office").prior
    for source in [(5.0, 5.0), (80.0, 80.0), (30.3, 52.1), (70.2, 40.6)]:
        assert not grid.is_occupied_cell(*grid.cell_of(*source))
        want = scikit_fmm_field(grid, source, within)
        got = distance_field(grid, source, within=within, backend="skfmm")
        assert np.array_equal(got, want)


def test_skfmm_fields_are_the_same_bit_for_bit_from_threads():
    grid = load_map("office").prior
    sources = [(5.0, 5.0), (80.0, 80.0), (30.0, 60.0), (62.0, 20.0)]
    first = {s: distance_field(grid, s) for s in sources}
    out: dict = {}

    def work(i: int) -> None:
        out[i] = [distance_field(grid, s) for s in sources]

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(out) == 4
    for fields in out.values():
        assert all(np.array_equal(f, first[s]) for s, f in zip(sources, fields, strict=True))


def test_per_map_results_beside_the_fields_keep_the_most_recently_used():
    cache = FieldCache()
    extra = cache.extra
    extra.capacity = 3
    for k in "abc":
        extra[k] = k
    assert extra.get("a") == "a"  # used: kept over b
    extra["d"] = "d"
    assert list(extra) == ["c", "a", "d"]
    assert extra.setdefault("e", []) == [] and "c" not in extra and len(extra) == 3
