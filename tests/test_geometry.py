"""Line of sight, the supercover traversal and straight-line motion (protocol.geometry).

The supercover property tested here, in continuous cell coordinates (u, v) = grid.to_cells(x, y):

* sound:    every yielded cell's closed square, grown by 1e-6, meets the segment, and the point of
            the segment at the yielded t is within 1e-6 of that square;
* complete: every cell whose interior (the square shrunk by 1e-7) the segment meets is yielded, no
            later than the segment first reaches that interior;
* corners:  a segment that passes through a grid corner strictly between its endpoints (and is not
            axis-aligned) yields all four cells that meet at that corner;
* order:    the first item is (0, cell of a); t never decreases and stays in [0, 1]; no cell twice;
            the cell of b is yielded.

Cells touched only along an edge or only at an endpoint are neither required nor forbidden.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from protocol.geometry import advance, distance, first_blocked, line_of_sight, supercover
from protocol.grid import OccupancyGrid

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _grid(occ, resolution=0.5, origin=(0.0, 0.0)) -> OccupancyGrid:
    return OccupancyGrid(np.array(occ, dtype=bool), resolution, origin)


def _free(ny=8, nx=8, **kw) -> OccupancyGrid:
    return _grid(np.zeros((ny, nx), dtype=bool), **kw)


# --------------------------------------------------------------------------- exact oracle


def _clip(a, d, lo_u, hi_u, lo_v, hi_v):
    """Liang-Barsky: the t-interval of a + t*d, t in [0, 1], inside the closed box, or None."""
    t_lo, t_hi = 0.0, 1.0
    for p, dp, lo, hi in ((a[0], d[0], lo_u, hi_u), (a[1], d[1], lo_v, hi_v)):
        if dp == 0.0:
            if p < lo or p > hi:
                return None
            continue
        t1, t2 = (lo - p) / dp, (hi - p) / dp
        if t1 > t2:
            t1, t2 = t2, t1
        t_lo, t_hi = max(t_lo, t1), min(t_hi, t2)
        if t_lo > t_hi:
            return None
    return t_lo, t_hi


def _square(row, col, grow):
    return col - grow, col + 1 + grow, row - grow, row + 1 + grow


def _point_square_dist(p, row, col):
    du = max(col - p[0], 0.0, p[0] - (col + 1))
    dv = max(row - p[1], 0.0, p[1] - (row + 1))
    return math.hypot(du, dv)


def _check_supercover(grid: OccupancyGrid, a, b) -> list[tuple[float, int, int]]:
    items = list(supercover(grid, a, b))
    ua, ub = grid.to_cells(*a), grid.to_cells(*b)
    d = (ub[0] - ua[0], ub[1] - ua[1])
    cells = [(r, c) for _, r, c in items]
    ts = [t for t, _, _ in items]

    # order
    assert items[0][0] == 0.0 and cells[0] == grid.cell_of(*a)
    assert all(-1e-12 <= t <= 1.0 + 1e-12 for t in ts), ts
    assert all(t2 >= t1 - 1e-12 for t1, t2 in zip(ts, ts[1:], strict=False)), ts
    assert len(set(cells)) == len(cells), f"a cell yielded twice: {cells}"
    assert grid.cell_of(*b) in cells, f"end cell {grid.cell_of(*b)} missing from {cells}"

    # sound
    for t, r, c in items:
        assert _clip(ua, d, *_square(r, c, 1e-6)) is not None, f"cell {(r, c)} is off the segment"
        p = (ua[0] + t * d[0], ua[1] + t * d[1])
        assert _point_square_dist(p, r, c) <= 1e-6, f"cell {(r, c)} reported at t={t}, not there"

    # complete
    first_t = {}
    for t, r, c in items:
        first_t.setdefault((r, c), t)
    r_lo = math.floor(min(ua[1], ub[1])) - 2
    r_hi = math.floor(max(ua[1], ub[1])) + 2
    c_lo = math.floor(min(ua[0], ub[0])) - 2
    c_hi = math.floor(max(ua[0], ub[0])) + 2
    for r in range(r_lo, r_hi + 1):
        for c in range(c_lo, c_hi + 1):
            hit = _clip(ua, d, *_square(r, c, -1e-7))
            if hit is None:
                continue
            assert (r, c) in first_t, f"segment passes through the interior of {(r, c)}: {cells}"
            assert first_t[(r, c)] <= hit[0] + 1e-9, f"cell {(r, c)} announced late"
    return items


GEOMS = st.sampled_from([(0.5, (0.0, 0.0)), (1.0, (0.0, 0.0)), (0.3, (-1.25, 0.75)), (0.25, (0.1, -0.2))])


@st.composite
def _geom_and_segment(draw):
    """A grid geometry and two endpoints: arbitrary floats mixed with lattice points (on cell
    edges, corners and centres) so that the exact-boundary cases come up often."""
    res, origin = draw(GEOMS)

    def coord(o):
        lattice = st.integers(-4, 20).map(lambda k: o + k * res / 2)
        near = st.tuples(st.integers(-4, 20), st.sampled_from([-1e-7, -1e-12, 1e-12, 1e-7])).map(
            lambda kd: o + kd[0] * res / 2 + kd[1]
        )
        anywhere = st.floats(o - 2 * res, o + 10 * res, allow_nan=False)
        return st.one_of(lattice, near, anywhere)

    a = (draw(coord(origin[0])), draw(coord(origin[1])))
    b = (draw(coord(origin[0])), draw(coord(origin[1])))
    return _free(8, 8, resolution=res, origin=origin), a, b


# --------------------------------------------------------------------------- supercover


@SETTINGS
@given(_geom_and_segment())
@example((_free(8, 8, resolution=1.0), (0.5, 0.5), (3.5, 3.5)))
@example((_free(8, 8, resolution=1.0), (2.0, 2.0), (2.0, 2.0)))
@example((_free(8, 8, resolution=1.0), (1.0, 0.5), (1.0, 5.5)))
@example((_free(8, 8, resolution=1.0), (3.5, 2.5), (0.5, 2.5)))
def test_supercover_matches_brute_force(case):
    grid, a, b = case
    _check_supercover(grid, a, b)


@SETTINGS
@given(
    GEOMS,
    st.integers(0, 8),
    st.integers(0, 8),
    st.floats(0.0, 2 * math.pi),
    st.floats(0.05, 3.0),
    st.floats(0.05, 3.0),
)
def test_supercover_through_a_corner_touches_all_four_cells(geom, i, j, angle, s1, s2):
    res, origin = geom
    dx, dy = math.cos(angle), math.sin(angle)
    if min(abs(dx), abs(dy)) < 0.05:  # keep clear of axis-aligned segments
        dx, dy = math.copysign(max(abs(dx), 0.05), dx), math.copysign(max(abs(dy), 0.05), dy)
    grid = _free(8, 8, resolution=res, origin=origin)
    cx, cy = origin[0] + j * res, origin[1] + i * res  # corner shared by rows i-1, i and cols j-1, j
    a = (cx - s1 * res * dx, cy - s1 * res * dy)
    b = (cx + s2 * res * dx, cy + s2 * res * dy)
    cells = {(r, c) for _, r, c in _check_supercover(grid, a, b)}
    assert {(i - 1, j - 1), (i - 1, j), (i, j - 1), (i, j)} <= cells


def test_supercover_straight_run_in_order():
    grid = _free(4, 8, resolution=1.0)
    items = list(supercover(grid, (0.5, 1.5), (5.5, 1.5)))
    assert [(r, c) for _, r, c in items] == [(1, c) for c in range(6)]
    assert [t for t, _, _ in items] == pytest.approx([0.0, 0.1, 0.3, 0.5, 0.7, 0.9])


# --------------------------------------------------------------------------- line of sight


def test_los_blocked_by_a_wall_and_clear_without_it():
    occ = np.zeros((8, 8), dtype=bool)
    assert line_of_sight(_grid(occ), (0.75, 2.25), (3.25, 2.25))
    occ[:, 3] = True  # wall at x in [1.5, 2.0)
    g = _grid(occ)
    assert not line_of_sight(g, (0.75, 2.25), (3.25, 2.25))
    assert not line_of_sight(g, (3.25, 2.25), (0.75, 2.25))
    assert not line_of_sight(g, (0.25, 0.25), (3.75, 3.9))
    # both ends on one side of the wall: clear
    assert line_of_sight(g, (0.25, 0.25), (1.4, 3.9))


def test_los_along_a_straight_corridor():
    occ = np.ones((7, 20), dtype=bool)
    occ[3, 1:19] = False  # one-cell corridor, y in [1.5, 2.0)
    g = _grid(occ)
    assert line_of_sight(g, (0.75, 1.75), (9.25, 1.75))
    assert line_of_sight(g, (9.25, 1.6), (0.6, 1.9))  # diagonal inside the corridor
    assert not line_of_sight(g, (0.75, 1.75), (9.75, 1.75))  # last cell is the corridor's end wall
    assert not line_of_sight(g, (0.75, 1.75), (9.25, 2.1))  # leaves the corridor


def _diagonal_gap(orientation: str) -> OccupancyGrid:
    """Two wall cells that touch only at the corner (1.5, 1.5); the other two cells there are free."""
    occ = np.zeros((6, 6), dtype=bool)
    if orientation == "/":  # free (2,2) and (3,3); walls (2,3) and (3,2)
        occ[2, 3] = occ[3, 2] = True
    else:  # free (2,3) and (3,2); walls (2,2) and (3,3)
        occ[2, 2] = occ[3, 3] = True
    return _grid(occ)


CORNER = (1.5, 1.5)


@pytest.mark.parametrize("orientation", ["/", "\\"])
@pytest.mark.parametrize("direction", [(1.0, 1.0), (0.3, 0.1), (0.1, 0.3), (1.0, 0.7)])
@pytest.mark.parametrize("offset", [0.0, 1e-13, -1e-13, 1e-9, -1e-9, 1e-6, -1e-6, 1e-3, -1e-3])
def test_los_never_slips_through_a_diagonal_gap(orientation, direction, offset):
    g = _diagonal_gap(orientation)
    dx, dy = direction
    if orientation == "\\":
        dx = -dx
    n = math.hypot(dx, dy)
    dx, dy = dx / n, dy / n
    # a line through the corner, shifted sideways by `offset` metres
    cx, cy = CORNER[0] - dy * offset, CORNER[1] + dx * offset
    s = 0.24
    a, b = (cx - s * dx, cy - s * dy), (cx + s * dx, cy + s * dy)
    assert g.is_free(*a) and g.is_free(*b), "endpoints must sit in the two free cells"
    assert not line_of_sight(g, a, b)
    assert not line_of_sight(g, b, a)
    # control: with the walls removed the same segment is clear
    assert line_of_sight(g.with_occupied(np.zeros((6, 6), dtype=bool)), a, b)


@pytest.mark.parametrize("wall", [(2, 3), (3, 2)])
@pytest.mark.parametrize("offset", [0.0, 1e-13, -1e-13])
@pytest.mark.parametrize("direction", [(1.0, 1.0), (0.3, 0.1), (0.1, 0.3)])
def test_los_exactly_through_a_corner_is_blocked_by_either_side_cell(wall, offset, direction):
    """The supercover's corner rule: the segment touches both side cells, so one wall is enough."""
    occ = np.zeros((6, 6), dtype=bool)
    occ[wall] = True
    g = _grid(occ)
    n = math.hypot(*direction)
    dx, dy = direction[0] / n, direction[1] / n
    cx, cy = CORNER[0] - dy * offset, CORNER[1] + dx * offset
    a, b = (cx - 0.24 * dx, cy - 0.24 * dy), (cx + 0.24 * dx, cy + 0.24 * dy)
    assert g.cell_of(*a) == (2, 2) and g.cell_of(*b) == (3, 3)
    assert not line_of_sight(g, a, b)
    assert not line_of_sight(g, b, a)


def test_los_passing_clearly_beside_a_corner_sees_past_the_other_cell():
    occ = np.zeros((6, 6), dtype=bool)
    occ[3, 2] = True  # the cell above-left of the corner (1.5, 1.5)
    g = _grid(occ)
    # 1e-4 m below-right of the corner: through (2, 3), which is free
    assert line_of_sight(g, (1.2, 1.2 - 1.4e-4), (1.8, 1.8 - 1.4e-4))


def test_los_through_a_diagonal_gap_between_cell_centres():
    g = _diagonal_gap("/")
    assert not line_of_sight(g, (1.25, 1.25), (1.75, 1.75))
    assert not line_of_sight(g, (0.25, 0.25), (2.75, 2.75))
    assert not line_of_sight(g, (1.75, 1.75), (1.25, 1.25))


@pytest.mark.parametrize(
    "a, b",
    [
        ((1.0, 1.0), (5.0, 1.0)),  # ends right of the grid (x in [0, 4))
        ((5.0, 1.0), (1.0, 1.0)),
        ((1.0, 1.0), (1.0, -0.01)),  # below
        ((1.0, 1.0), (-0.2, 3.0)),
        ((-1.0, -1.0), (-0.5, -0.2)),  # wholly outside
        ((0.25, 3.75), (3.75, 4.2)),  # leaves through the top edge
    ],
)
def test_los_out_of_grid_is_blocked(a, b):
    g = _free(8, 8)
    assert not line_of_sight(g, a, b)


def test_los_to_the_far_edge_inside_the_grid_is_clear():
    g = _free(8, 8)
    assert line_of_sight(g, (0.0, 0.0), (3.999, 3.999))


_OCC = st.lists(st.booleans(), min_size=64, max_size=64).map(lambda bits: np.array(bits).reshape(8, 8))


@st.composite
def _point(draw):
    lattice = st.integers(-1, 17).map(lambda k: k * 0.25)
    anywhere = st.floats(-0.5, 4.5, allow_nan=False)
    c = st.one_of(lattice, anywhere)
    return draw(c), draw(c)


@SETTINGS
@given(_OCC, _point(), _point())
def test_los_is_symmetric(occ, a, b):
    g = _grid(occ)
    assert line_of_sight(g, a, b) == line_of_sight(g, b, a)


def test_los_symmetric_from_a_grid_corner():
    """Regression: an endpoint exactly on a grid corner (the default base (5, 5) is one, at 0.5 m
    cells) makes the traversal yield the corner's cells at one end only."""
    occ = np.zeros((20, 20), dtype=bool)
    occ[9, 9] = True  # the cell below-left of the corner (5.0, 5.0)
    g = _grid(occ)
    a, b = (5.0, 5.0), (4.75, 5.25)  # from the corner into the cell up-left of it
    assert line_of_sight(g, a, b) == line_of_sight(g, b, a)


def test_los_symmetric_for_a_nearly_vertical_segment_across_a_grid_line():
    """Regression: |du| below the traversal's 1e-9 cell threshold, but the segment crosses x = 1."""
    occ = np.zeros((10, 10), dtype=bool)
    occ[5, 1] = True
    g = _grid(occ, resolution=1.0)
    a, b = (1 - 4e-10, 0.5), (1 + 4e-10, 9.5)
    assert line_of_sight(g, a, b) == line_of_sight(g, b, a)


# --------------------------------------------------------------------------- first_blocked / advance


def test_first_blocked_fraction():
    occ = np.zeros((4, 8), dtype=bool)
    occ[1, 5] = True  # x in [2.5, 3.0)
    g = _grid(occ)
    assert first_blocked(g, (0.5, 0.75), (3.5, 0.75)) == pytest.approx(2.0 / 3.0)
    assert first_blocked(g, (0.5, 0.75), (2.0, 0.75)) is None


def test_advance_stops_before_a_wall():
    occ = np.zeros((4, 8), dtype=bool)
    occ[:, 5] = True  # x in [2.5, 3.0)
    g = _grid(occ)
    x, y = advance(g, (0.5, 0.75), (3.5, 0.75))
    assert y == pytest.approx(0.75)
    assert 2.5 - 2e-3 < x < 2.5
    assert g.is_free(x, y)


def test_advance_goes_all_the_way_in_free_space():
    g = _free(8, 8)
    assert advance(g, (0.3, 0.4), (3.7, 2.9)) == (3.7, 2.9)
    assert advance(g, (0.3, 0.4), (0.3, 0.4)) == (0.3, 0.4)


def test_advance_stops_at_a_diagonal_gap():
    g = _diagonal_gap("/")
    x, y = advance(g, (1.25, 1.25), (1.75, 1.75))
    assert g.cell_of(x, y) == (2, 2)
    assert distance((x, y), CORNER) == pytest.approx(1e-3, abs=1e-9)


def test_advance_leaving_the_grid_stops_inside():
    g = _free(8, 8)
    x, y = advance(g, (3.0, 1.0), (6.0, 1.0))
    assert 4.0 - 2e-3 < x < 4.0 and y == pytest.approx(1.0)
    assert g.is_free(x, y)


@st.composite
def _free_start(draw):
    occ = draw(_OCC)
    r, c = draw(st.integers(0, 7)), draw(st.integers(0, 7))
    occ = occ.copy()
    occ[r, c] = False
    fu = draw(st.floats(0.0, 1.0, exclude_max=True))
    fv = draw(st.floats(0.0, 1.0, exclude_max=True))
    g = _grid(occ)
    a = (g.origin[0] + (c + fu) * g.resolution, g.origin[1] + (r + fv) * g.resolution)
    if g.cell_of(*a) != (r, c):  # rounding put it on the next cell's edge
        a = g.center_of(r, c)
    return g, a


@SETTINGS
@given(_free_start(), _point())
def test_advance_never_ends_in_an_occupied_cell(start, b):
    g, a = start
    end = advance(g, a, b)
    assert g.is_free(*end), f"advance({a}, {b}) ended at {end}, in an occupied cell"
    length = distance(a, b)
    # on the segment a -> b
    travelled = distance(a, end)
    assert travelled <= length + 1e-12
    cross = (b[0] - a[0]) * (end[1] - a[1]) - (b[1] - a[1]) * (end[0] - a[0])
    assert abs(cross) <= 1e-9 * max(length, 1.0)
    if line_of_sight(g, a, b):
        assert end == (float(b[0]), float(b[1]))
    else:
        t = first_blocked(g, a, b)
        assert t is not None
        assert travelled == pytest.approx(max(0.0, t * length - 1e-3), abs=1e-9)
        assert line_of_sight(g, a, end), "the robot cannot see the point where it stopped"


def test_supercover_yields_the_end_cell_after_many_crossings():
    """Regression: t_max accumulates 1/9 nine times to 1.0000000000000002 > 1, so the last
    crossing (exactly at b, which lies on a cell edge) is dropped and b's own cell is never seen."""
    g = _free(10, 2)
    cells = [(r, c) for _, r, c in supercover(g, (0.25, 0.0), (0.25, 4.5))]
    assert cells[-1] == g.cell_of(0.25, 4.5) == (9, 0)


def test_advance_does_not_end_inside_a_wall_cell_at_the_target():
    occ = np.zeros((10, 2), dtype=bool)
    occ[9, 0] = True  # the target (0.25, 4.5) lies in this cell (on its lower edge)
    g = _grid(occ)
    end = advance(g, (0.25, 0.0), (0.25, 4.5))
    assert g.is_free(*end), f"ended at {end}, inside the wall cell {g.cell_of(*end)}"
    assert not line_of_sight(g, (0.25, 0.0), (0.25, 4.5))


def test_advance_does_not_leave_the_grid_on_a_tiny_sideways_move():
    """Regression: a move whose cross-axis component is below 1e-9 cells is treated as axis
    aligned, so crossing the grid's bottom edge (y = 0) goes unnoticed."""
    g = _free(8, 8)
    end = advance(g, (2.0, 0.0), (2.1, -1e-11))
    assert g.is_free(*end), f"ended outside the grid at {end}"


def _first_blocked_of_the_supercover(g: OccupancyGrid, a, b) -> float | None:
    """The reference: the entry fraction of the first cell of the walk that is off the grid or occupied."""
    ny, nx = g.shape
    for t, r, c in supercover(g, a, b):
        if not (0 <= r < ny and 0 <= c < nx) or g.occupied[r, c]:
            return t
    return None


@SETTINGS
@given(_OCC, _point(), _point())
def test_first_blocked_is_the_first_blocked_cell_of_the_supercover(occ, a, b):
    g = _grid(occ)
    assert first_blocked(g, a, b) == _first_blocked_of_the_supercover(g, a, b)


def test_first_blocked_agrees_with_the_supercover_on_the_office():
    """The compiled walk and the Python one, to the last bit, on segments of every length and
    direction over the office's walls, from cell centres, corners and anywhere."""
    from world_sim.maps import load_map

    g = load_map("office").prior
    rng = np.random.default_rng(0)
    lattice = rng.integers(0, 400, size=(1500, 4)) * 0.25
    anywhere = rng.uniform(-1.0, 101.0, size=(1500, 4))
    for x0, y0, x1, y1 in np.vstack([lattice, anywhere]):
        a, b = (float(x0), float(y0)), (float(x1), float(y1))
        assert first_blocked(g, a, b) == _first_blocked_of_the_supercover(g, a, b), (a, b)


def test_first_blocked_refuses_a_coordinate_that_is_not_finite():
    g = _free(4, 4)
    with pytest.raises(ValueError, match="not finite"):
        first_blocked(g, (0.5, 0.5), (math.inf, 0.5))
