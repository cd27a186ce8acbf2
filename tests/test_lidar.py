"""The sampled lidar model: casting (world side) and reading the cells back (robot side)."""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol import lidar
from protocol.geometry import first_blocked
from protocol.grid import OccupancyGrid

ORIGIN = (-3.0, 2.0)
RES = 0.5


def _box(n=16, origin=ORIGIN, res=RES) -> OccupancyGrid:
    """An n x n grid whose outer ring is wall: free space is [origin + res, origin + (n-1)*res)^2."""
    occ = np.ones((n, n), dtype=bool)
    occ[1:-1, 1:-1] = False
    return OccupancyGrid(occ, res, origin)


def _beam_dirs(n_beams: int) -> np.ndarray:
    ang = lidar.angle_min(n_beams) + lidar.angle_increment(n_beams) * np.arange(n_beams)
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    dirs[np.abs(dirs) < 1e-12] = 0.0  # the model's beams along the axes are exactly axis-aligned
    return dirs


def test_beam_layout():
    for n in (8, 360, 720):
        assert lidar.angle_min(n) == pytest.approx(-math.pi)
        assert lidar.angle_increment(n) * n == pytest.approx(2 * math.pi)
    assert lidar.sample_step(_box()) == RES / 2


@settings(max_examples=80, deadline=None)
@given(
    st.floats(ORIGIN[0] + RES, ORIGIN[0] + 15 * RES, exclude_max=True),
    st.floats(ORIGIN[1] + RES, ORIGIN[1] + 15 * RES, exclude_max=True),
    st.sampled_from([8, 16, 360, 720]),
)
def test_empty_box_axis_ranges_are_the_wall_distance(x, y, n_beams):
    g = _box()
    step = lidar.sample_step(g)
    ranges = lidar.cast(g, x, y, n_beams, 20.0)
    assert ranges.dtype == np.float32 and ranges.shape == (n_beams,)
    lo, hi = ORIGIN[0] + RES, ORIGIN[0] + 15 * RES  # free x range
    lo_y, hi_y = ORIGIN[1] + RES, ORIGIN[1] + 15 * RES
    q = n_beams // 4
    expected = {0: x - lo, q: y - lo_y, 2 * q: hi - x, 3 * q: hi_y - y}  # -x, -y, +x, +y
    for beam, d in expected.items():
        r = float(ranges[beam])
        assert d - 1e-5 <= r <= d + step + 1e-5, f"beam {beam}: range {r}, wall at {d}"
    # a closed box: every beam returns, and nothing is nearer than the nearest wall face
    assert np.all(np.isfinite(ranges))
    assert float(ranges.min()) >= min(expected.values()) - 1e-5


def test_ranges_are_whole_steps():
    g = _box()
    step = lidar.sample_step(g)
    ranges = lidar.cast(g, 0.37, 4.81, 90, 20.0)
    k = ranges / step
    np.testing.assert_allclose(k, np.rint(k), atol=1e-4)


def test_beams_without_return_are_inf():
    occ = np.zeros((40, 40), dtype=bool)  # 20 m x 20 m
    g = OccupancyGrid(occ, RES)
    x, y = 10.25, 10.25
    assert np.all(np.isinf(lidar.cast(g, x, y, 64, 5.0)))
    # a wall 3 m to the east: the beams that meet it return, the others still do not
    g2 = g.with_cells(np.arange(15, 26), np.full(11, 26), True)  # x in [13, 13.5), y in [7.5, 13)
    ranges = lidar.cast(g2, x, y, 64, 5.0)
    east = 32  # angle 0
    assert 2.75 - 1e-5 <= ranges[east] <= 3.0 + 1e-5
    assert np.isinf(ranges[0])  # west
    assert np.isfinite(ranges).sum() < 64
    # the same wall beyond range_max is not seen
    assert np.all(np.isinf(lidar.cast(g2, x, y, 64, 2.5)))
    # free cells only: seen_cells reports every sample as free and no hit
    (fr, fc), (hr, hc) = lidar.seen_cells(g, x, y, lidar.cast(g, x, y, 64, 5.0), 5.0)
    assert len(hr) == 0 and len(fr) > 0
    assert not g.occupied[fr, fc].any()


def test_range_shorter_than_one_sample_step():
    """No sample point fits in range: nothing can return, so every beam is inf."""
    g = _box()
    ranges = lidar.cast(g, 0.1, 5.1, 16, 0.2)
    assert ranges.shape == (16,) and np.all(np.isinf(ranges))
    (fr, _), (hr, _) = lidar.seen_cells(g, 0.1, 5.1, ranges, 0.2)
    assert len(fr) == 0 and len(hr) == 0


_OCC = st.lists(st.booleans(), min_size=144, max_size=144).map(lambda b: np.array(b).reshape(12, 12))


@st.composite
def _scene(draw):
    occ = draw(_OCC).copy()
    r, c = draw(st.integers(0, 11)), draw(st.integers(0, 11))
    occ[r, c] = False
    res = draw(st.sampled_from([0.5, 0.3, 1.0]))
    g = OccupancyGrid(occ, res, (0.7, -1.1))
    fu = draw(st.floats(0.0, 1.0, exclude_max=True))
    fv = draw(st.floats(0.0, 1.0, exclude_max=True))
    x, y = g.origin[0] + (c + fu) * res, g.origin[1] + (r + fv) * res
    if g.cell_of(x, y) != (r, c):
        x, y = g.center_of(r, c)
    return g, x, y, draw(st.sampled_from([8, 12, 64, 90])), draw(st.floats(0.1, 8.0))


@settings(max_examples=80, deadline=None)
@given(_scene())
def test_seen_cells_are_true(scene):
    g, x, y, n_beams, range_max = scene
    ranges = lidar.cast(g, x, y, n_beams, range_max)
    (fr, fc), (hr, hc) = lidar.seen_cells(g, x, y, ranges, range_max)
    ny, nx = g.shape
    for rows, cols in ((fr, fc), (hr, hc)):
        assert np.all((rows >= 0) & (rows < ny) & (cols >= 0) & (cols < nx))
    assert not g.occupied[fr, fc].any(), "a cell seen free is occupied"
    assert g.occupied[hr, hc].all(), "a cell seen hit is free"
    # the reader needs only the geometry: a blank grid of the same shape reads the same cells
    blank = g.with_occupied(np.zeros(g.shape, dtype=bool))
    (br, bc), (bhr, bhc) = lidar.seen_cells(blank, x, y, ranges, range_max)
    for got, want in ((br, fr), (bc, fc), (bhr, hr), (bhc, hc)):
        np.testing.assert_array_equal(got, want)


def _seen_by_every_sample(g, x, y, ranges, range_max, beams):
    """The reference: every sample of the chosen beams read with `cells_of`, beam after beam;
    the ones before a beam's range seen free, the one at it seen hit (cells inside only)."""
    step = lidar.sample_step(g)
    offs = lidar._template(len(ranges), step, float(range_max))
    free, hit = [], []
    for b in np.nonzero(beams)[0]:
        rows, cols = g.cells_of(offs[b] + np.array([x, y]))
        n = len(rows) if not np.isfinite(ranges[b]) else max(int(np.rint(ranges[b] / step)) - 1, 0)
        for k in range(min(n + 1, len(rows))):
            if 0 <= rows[k] < g.shape[0] and 0 <= cols[k] < g.shape[1]:
                (free if k < n else hit).append((rows[k], cols[k]))

    def as_arrays(cells):
        return tuple(np.array([c[i] for c in cells], dtype=np.int64) for i in (0, 1))

    return as_arrays(free), as_arrays(hit)


@settings(max_examples=60, deadline=None)
@given(_scene(), st.integers(0, 2**32 - 1))
def test_seen_cells_read_every_sample_up_to_each_hit_in_order(scene, seed):
    g, x, y, n_beams, range_max = scene
    ranges = lidar.cast(g, x, y, n_beams, range_max)
    beams = np.random.default_rng(seed).random(n_beams) < 0.5
    for mask in (None, beams):
        got = lidar.seen_cells(g, x, y, ranges, range_max, mask)
        want = _seen_by_every_sample(
            g, x, y, ranges, range_max, np.ones(n_beams, bool) if mask is None else mask
        )
        for a, b in zip([*got[0], *got[1]], [*want[0], *want[1]], strict=True):
            np.testing.assert_array_equal(a, b)


@settings(max_examples=60, deadline=None)
@given(_scene())
def test_a_scan_cache_gives_the_sorted_flat_cells_a_scan_sees(scene):
    g, x, y, n_beams, range_max = scene
    (fr, fc), (hr, hc) = lidar.seen_cells(g, x, y, lidar.cast(g, x, y, n_beams, range_max), range_max)
    nx = g.shape[1]
    want = sorted({int(r) * nx + int(c) for r, c in [*zip(fr, fc, strict=True), *zip(hr, hc, strict=True)]})
    cache = lidar.ScanCache(n_beams, range_max)
    for _ in range(2):  # computed, then kept
        got = cache.seen(g, x, y)
        assert got.dtype == np.int32
        assert got.tolist() == want


@settings(max_examples=80, deadline=None)
@given(_scene())
def test_ranges_agree_with_the_grid(scene):
    g, x, y, n_beams, range_max = scene
    step = lidar.sample_step(g)
    ranges = lidar.cast(g, x, y, n_beams, range_max).astype(np.float64)
    dirs = _beam_dirs(n_beams)
    for i, r in enumerate(ranges):
        if math.isinf(r):
            continue
        # to the farther of range_max and the range: the last sample may be a hair past
        # range_max (range_max / step is rounded with a tolerance of 1e-9)
        reach = max(range_max, r)
        t = first_blocked(g, (x, y), (x + dirs[i, 0] * reach, y + dirs[i, 1] * reach))
        assert r <= range_max + 1e-5
        n = int(round(r / step))  # r is float32: locate the sample by its index
        assert r == pytest.approx(n * step, abs=1e-5)

        def sample(k, i=i):
            return x + dirs[i, 0] * (k * step), y + dirs[i, 1] * (k * step)

        # the sample at the reported range is in an occupied (or outside) cell ...
        assert g.is_occupied_cell(*g.cell_of(*sample(n))), f"beam {i}: nothing at range {r}"
        # ... every sample before it is in a free cell ...
        for k in range(1, n):
            assert not g.is_occupied_cell(*g.cell_of(*sample(k))), f"beam {i}: sample {k} inside a wall"
        # ... and the beam does cross an occupied cell no farther than that
        assert t is not None and t * reach <= r + 1e-6


def _cast_by_cells_of(g: OccupancyGrid, x: float, y: float, n_beams: int, range_max: float) -> np.ndarray:
    """The reference: every sample of every beam read with `cells_of`, the first occupied kept."""
    offs = lidar._template(n_beams, lidar.sample_step(g), float(range_max))
    rows, cols = g.cells_of(offs + np.array([x, y]))
    hit = g.occupied_at(rows, cols)
    ranges = np.full(n_beams, np.inf, dtype=np.float32)
    got = hit.any(axis=1)
    ranges[got] = ((np.argmax(hit[got], axis=1) + 1) * lidar.sample_step(g)).astype(np.float32)
    return ranges


@pytest.mark.parametrize(
    "res, origin", [(0.5, (0.0, 0.0)), (0.1, (0.0, 0.0)), (0.3, (0.7, -1.1)), (0.25, (-3.0, 2.0))]
)
def test_cast_reads_every_sample_as_cells_of_does(res, origin):
    """Bit for bit, on the fast path (zero origin, power-of-two resolution) and off it, from
    points every 3/8 of a cell, on cell boundaries too, where a rounding difference moves a
    sample into the next cell (x * (1 / 0.1) does, for some x, where x / 0.1 does not)."""
    rng = np.random.default_rng(3)
    g = OccupancyGrid(rng.random((12, 12)) < 0.3, res, origin)
    for u in range(0, 96, 3):
        for v in range(0, 96, 3):
            x, y = origin[0] + u * res / 8, origin[1] + v * res / 8
            n_beams = 720 if (u + v) % 48 == 0 else 90
            want = _cast_by_cells_of(g, x, y, n_beams, 2.9)
            np.testing.assert_array_equal(lidar.cast(g, x, y, n_beams, 2.9), want, err_msg=f"from {(x, y)}")


@pytest.mark.parametrize("res, origin", [(0.5, (0.0, 0.0)), (0.3, (0.7, -1.1)), (0.25, (-3.0, 2.0))])
def test_beams_leaving_the_grid_stop_at_its_edge_on_every_side(res, origin):
    """Outside the grid is occupied: on a free grid every beam stops at its first sample past
    the edge, on the low sides (negative cells, whose flat indices wrap into the border) as on
    the high ones, from points near each edge and corner."""
    g = OccupancyGrid(np.zeros((10, 14), dtype=bool), res, origin)
    w, h = 14 * res, 10 * res
    for fx in (0.01, 0.13, 0.5, 0.87, 0.99):
        for fy in (0.01, 0.13, 0.5, 0.87, 0.99):
            x, y = origin[0] + fx * w, origin[1] + fy * h
            got = lidar.cast(g, x, y, 360, 2 * max(w, h))
            assert np.isfinite(got).all()
            np.testing.assert_array_equal(got, _cast_by_cells_of(g, x, y, 360, 2 * max(w, h)))


@pytest.mark.parametrize("res, origin", [(0.25, (0.0, 0.0)), (0.1, (0.7, -1.1))])
def test_long_beams_cast_from_several_threads_are_cells_of(res, origin):
    """Long beams on a sparse grid, most of them going on for dozens of samples; cast from four
    threads at once (the compiled loop runs without the GIL), as a bus callback and the main
    loop may."""
    rng = np.random.default_rng(11)
    g = OccupancyGrid(rng.random((70, 70)) < 0.03, res, origin)
    span = 70 * res
    points = [(origin[0] + u * span, origin[1] + v * span) for u, v in rng.uniform(0.2, 0.8, (24, 2))]
    range_max = 50 * res
    want = [_cast_by_cells_of(g, x, y, 360, range_max) for x, y in points]
    past = np.mean([w > 48 * lidar.sample_step(g) for w in want])
    assert past > 0.25  # a good share of the beams go on past 48 samples (inf counts)

    def work(k: int) -> list[bool]:
        order = np.random.default_rng(k).permutation(len(points))
        return [
            np.array_equal(lidar.cast(g, *points[i], 360, range_max), want[i])
            for _ in range(6)
            for i in order
        ]

    with ThreadPoolExecutor(4) as pool:
        results = [ok for oks in pool.map(work, range(4)) for ok in oks]
    assert len(results) == 4 * 6 * len(points) and all(results)
