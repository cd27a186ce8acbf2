"""Distance fields, paths and Alg. 1 against exact answers."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agent.assignment import assign
from agent.chain import (
    LINE_OF_SIGHT,
    NO_PATH,
    NOT_ENOUGH_AGENTS,
    UNREACHABLE,
    ChainGoals,
    _densify,
    chain_stands,
    feasible_chain,
    plan_chain,
    relay_goals,
)
from agent.fields import FieldCache, distance_field, reach, value_at
from agent.paths import descend, plan_path, shortcut
from protocol.geometry import distance, line_of_sight, polyline_length
from protocol.grid import OccupancyGrid


def boxed(ny: int, nx: int, res: float = 0.5) -> np.ndarray:
    occ = np.zeros((ny, nx), dtype=bool)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    return occ


def one_wall_grid() -> OccupancyGrid:
    occ = np.zeros((100, 100), dtype=bool)  # 50 m x 50 m, no outer walls needed
    occ[0:70, 50:52] = True  # wall x in [25, 26), y in [0, 35)
    return OccupancyGrid(occ, 0.5)


@pytest.mark.parametrize("target", [(35.25, 10.25), (40.25, 2.25), (30.25, 20.25), (45.25, 30.25)])
def test_field_around_one_wall_is_within_two_percent_of_the_geodesic(target):
    grid = one_wall_grid()
    src = (15.0, 10.0)
    field = distance_field(grid, src)
    # exact geodesic: straight to the wall's top-left corner, along its top, down to the target
    exact = distance(src, (25.0, 35.0)) + 1.0 + distance((26.0, 35.0), target)
    got = value_at(field, grid, target)
    assert abs(got - exact) / exact < 0.02, (got, exact)


def test_field_in_free_space_is_euclidean_and_unreachable_is_inf():
    occ = np.zeros((80, 80), dtype=bool)
    occ[40:42, :] = True  # cuts the map in two
    grid = OccupancyGrid(occ, 0.5)
    field = distance_field(grid, (10.0, 5.0))
    for p in [(30.25, 15.25), (2.25, 19.25), (10.25, 5.25)]:
        assert value_at(field, grid, p) == pytest.approx(distance((10.0, 5.0), p), rel=0.01, abs=0.05)
    assert math.isinf(value_at(field, grid, (10.0, 30.0)))  # other side of the wall
    assert math.isinf(value_at(field, grid, (10.0, 20.5)))  # inside the wall
    assert np.isinf(distance_field(grid, (10.0, 20.5))).all()  # source in a wall


def test_field_cache_computes_each_field_once():
    grid = one_wall_grid()
    cache = FieldCache()
    a = cache.field(grid, (15.0, 10.0))
    b = cache.field(OccupancyGrid(grid.occupied.copy(), 0.5), (15.0, 10.0))  # same content
    assert a is b and cache.computed == 1
    cache.field(grid.with_cells([80], [10], True), (15.0, 10.0))
    assert cache.computed == 2


def test_path_goes_around_the_wall_with_clear_segments_and_near_geodesic_length():
    grid = one_wall_grid()
    src, target = (15.0, 10.0), (35.25, 10.25)
    field = distance_field(grid, target)
    path = plan_path(field, grid, src, target)
    assert path[0] == src and path[-1] == target
    assert all(line_of_sight(grid, a, b) for a, b in zip(path, path[1:], strict=False))
    exact = distance(src, (25.0, 35.0)) + 1.0 + distance((26.0, 35.0), target)
    assert exact <= polyline_length(path) + 1e-6 <= exact * 1.03


def corridor(length_m: float, res: float = 0.5) -> tuple[OccupancyGrid, tuple, tuple]:
    nx = int(round((length_m + 10) / res))
    occ = np.zeros((12, nx), dtype=bool)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    base, goal = (3.0, 3.0), (3.0 + length_m, 3.0)
    return OccupancyGrid(occ, res), base, goal


@pytest.mark.parametrize("length", [25.0, 45.0, 70.0, 100.0, 133.0])
def test_straight_corridor_needs_ceil_length_over_range_relays(length):
    grid, base, goal = corridor(length)
    agents = {i: (4.0 + i, 3.0) for i in range(8)}
    plan = plan_chain(grid, agents, base, goal, 30.0)
    assert plan.ok, plan.reason
    assert len(plan.goals) == math.ceil(length / 30.0)
    hops = [base, *plan.goals]
    assert all(
        distance(a, b) <= 30.0 and line_of_sight(grid, a, b) for a, b in zip(hops, hops[1:], strict=False)
    )
    assert plan.goals[-1] == goal


def test_chain_fails_with_named_reasons():
    grid, base, goal = corridor(133.0)
    few = {i: (4.0 + i, 3.0) for i in range(4)}
    assert plan_chain(grid, few, base, goal, 30.0).reason == NOT_ENOUGH_AGENTS
    walled = grid.with_cells(np.arange(12), np.full(12, 100), True)
    assert plan_chain(walled, few, base, goal, 30.0).reason == NO_PATH
    # an agent on the far side of a wall cannot reach its goal
    blocked = grid.with_cells(np.arange(12), np.full(12, 35), True)  # wall at x = 17.5 m
    assert plan_chain(blocked, {0: (10.0, 3.0)}, (20.0, 3.0), (25.0, 3.0), 30.0).reason == UNREACHABLE


def test_chain_fails_on_line_of_sight_when_no_point_ahead_is_in_sight_and_range():
    # the path is sampled every half cell and every sample sees the next, so this reason
    # only shows when the range is shorter than that spacing
    grid, base, goal = corridor(25.0)
    plan = plan_chain(grid, {i: (4.0, 3.0) for i in range(300)}, base, goal, 0.2)
    assert plan.reason == LINE_OF_SIGHT


def brute_force(cost: np.ndarray) -> float | None:
    n, m = cost.shape
    best = None
    for perm in itertools.permutations(range(n), m):
        c = sum(cost[perm[j], j] for j in range(m))
        if math.isfinite(c) and (best is None or c < best):
            best = c
    return best


@settings(max_examples=150, deadline=None)
@given(
    st.integers(1, 5).flatmap(
        lambda m: st.tuples(
            st.integers(m, 6),
            st.just(m),
        )
    ),
    st.integers(0, 2**32 - 1),
)
def test_assignment_equals_brute_force(shape, seed):
    n, m = shape
    rng = np.random.default_rng(seed)
    cost = rng.uniform(0, 100, size=(n, m)).round(1)
    cost[rng.random((n, m)) < 0.2] = np.inf
    pairs = assign(cost)
    best = brute_force(cost)
    if best is None:
        assert pairs is None
    else:
        assert pairs is not None and sorted(c for _, c in pairs) == list(range(m))
        assert len({r for r, _ in pairs}) == m
        assert sum(cost[r, c] for r, c in pairs) == pytest.approx(best)


_TIED_COSTS = """
import numpy as np
rng = np.random.default_rng(9)
costs = []
for agents, goals in ((7, 7), (15, 9), (50, 30)):
    for _ in range(10):
        cost = rng.integers(0, 4, size=(agents, goals)).astype(float)
        cost[1] = cost[0]  # two agents in one cell cost the same to every goal
        costs.append(cost)
    costs.append(np.ones((agents, goals)))
"""


def test_the_assignment_solver_is_scipys_own_ties_and_all():
    """Loaded alone (in a process that never imports scipy.optimize), it is scipy's solver:
    the same pairs as scipy.optimize's on exact ties, rectangular and constant costs too."""
    import json
    import subprocess
    import sys

    from scipy.optimize import linear_sum_assignment

    alone = _TIED_COSTS + (
        "import json, sys\n"
        "from agent.assignment import linear_sum_assignment\n"
        "out = [[a.tolist() for a in linear_sum_assignment(c)] for c in costs]\n"
        "assert 'scipy.optimize' not in sys.modules\n"
        "print(json.dumps(out))\n"
    )
    p = subprocess.run([sys.executable, "-c", alone], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    scope: dict = {}
    exec(_TIED_COSTS, scope)
    want = [[a.tolist() for a in linear_sum_assignment(c)] for c in scope["costs"]]
    assert json.loads(p.stdout) == want


def test_regions_are_the_4_connected_free_regions_numbered_as_ndimage_does():
    from scipy import ndimage

    from agent.fields import regions

    rng = np.random.default_rng(4)
    for p in (0.2, 0.45, 0.6):
        grid = OccupancyGrid(rng.random((60, 80)) < p, 0.5)
        np.testing.assert_array_equal(regions(grid, FieldCache()), ndimage.label(~grid.occupied)[0])
    for _, grid in office_grids(range(1)):
        np.testing.assert_array_equal(regions(grid, FieldCache()), ndimage.label(~grid.occupied)[0])


def test_unused_agents_stay_out_of_the_chain():
    grid, base, goal = corridor(45.0)
    agents = {i: (4.0 + 2 * i, 3.0) for i in range(6)}
    plan = plan_chain(grid, agents, base, goal, 30.0)
    assert plan.ok and len(plan.assignment) == 2
    assert set(plan.paths) == set(plan.assignment)
    assert plan.order == sorted(plan.assignment, key=lambda a: plan.assignment[a])


def office_grids(seeds=range(3)):
    from deploy.inproc import trial_world
    from deploy.trials import generate
    from protocol.config import RunConfig

    for seed in seeds:
        config = RunConfig(seed=seed)
        scenario = generate(trial_world(config), config)
        yield scenario, scenario.world.prior
        yield scenario, scenario.final_truth


@pytest.mark.parametrize("within", [0.1, 8.0, 25.0, 60.0])
def test_a_field_within_a_distance_is_the_whole_field_up_to_it_bit_for_bit(within):
    rng = np.random.default_rng(int(within))
    for _, grid in office_grids(range(2)):
        free = np.argwhere(~grid.occupied)
        for r, c in free[rng.integers(len(free), size=3)]:
            src = grid.center_of(int(r), int(c))
            whole, part = distance_field(grid, src), distance_field(grid, src, within=within)
            assert np.array_equal(part[whole <= within], whole[whole <= within])
            finite = np.isfinite(part)
            assert np.array_equal(part[finite], whole[finite])  # nothing made up beyond
            assert np.isinf(part[whole > within + 2.0]).all()  # and the march stopped


def test_a_band_marched_on_a_window_is_the_band_marched_on_the_whole_grid(monkeypatch):
    """Bands round sources anywhere on office maps (near walls and the grid's edges too) are
    the same, to the last bit, marched on a window as on the whole grid; and where the
    window is too small for the march (shrunk here on purpose), that is seen, and the band
    is marched on the whole grid instead."""
    from agent import fields

    window, march = fields._window, fields._march
    used = {"window": 0, "refused": 0}

    def counted_march(grid, box, *rest):
        out = march(grid, box, *rest)
        if box[0].stop - box[0].start < grid.shape[0] or box[1].stop - box[1].start < grid.shape[1]:
            used["window" if out is not None else "refused"] += 1
        return out

    def on_whole_grid(grid, source, within):
        with monkeypatch.context() as m:
            m.setattr(fields, "_window", lambda *a: None)
            return distance_field(grid, source, within=within)

    monkeypatch.setattr(fields, "_march", counted_march)
    rng = np.random.default_rng(5)
    for _, grid in office_grids(range(2)):
        free = np.argwhere(~grid.occupied)
        for r, c in free[rng.integers(len(free), size=8)]:
            x, y = grid.center_of(int(r), int(c))
            src = (x + rng.uniform(-0.24, 0.24), y + rng.uniform(-0.24, 0.24))
            for within in (0.3, 4.0, 12.0, 30.0):
                reference = on_whole_grid(grid, src, within)
                assert np.array_equal(distance_field(grid, src, within=within), reference)
                with monkeypatch.context() as m:  # a window a third of what the band needs
                    m.setattr(fields, "_window", lambda g, r, c, reach: window(g, r, c, reach / 3))
                    assert np.array_equal(distance_field(grid, src, within=within), reference)
    assert used["window"] > 100 and used["refused"] > 30


def test_reach_is_where_the_field_is_finite():
    """Random walls with diagonal gaps (where the seed circle crosses a corner), walled-in
    and in-wall sources, and the office maps: the regions give the march's reach exactly."""
    rng = np.random.default_rng(11)
    grids = [grid for _, grid in office_grids(range(1))]
    for _ in range(6):
        occ = rng.random((30, 30)) < 0.45
        occ[10, 10], occ[9:12, 9:12][[0, 1, 1, 2], [1, 0, 2, 1]] = False, True  # a shut cell
        grids.append(OccupancyGrid(occ, 0.5))
    kinds = set()
    for grid in grids:
        cells = np.argwhere(np.ones(grid.shape, dtype=bool))
        picks = [(10, 10)] + [tuple(rc) for rc in cells[rng.integers(len(cells), size=40)]]
        for r, c in picks:
            x, y = grid.center_of(int(r), int(c))
            for dx, dy in [(0.0, 0.0), (0.24, 0.24), (-0.249, 0.249), (0.2, -0.1)]:
                src = (x + dx, y + dy)
                finite = np.isfinite(distance_field(grid, src))
                got = reach(grid, src, FieldCache())
                assert np.array_equal(got, finite), src
                kinds.add(int(finite.sum()) if finite.sum() < 2 else 2)
    assert kinds == {0, 1, 2}  # in a wall, shut in a cell of its own, and free


def test_field_cache_answers_within_from_the_whole_field_when_it_has_it():
    grid = one_wall_grid()
    cache = FieldCache()
    whole = cache.field(grid, (15.0, 10.0))
    assert cache.field(grid, (15.0, 10.0), within=5.0) is whole and cache.computed == 1
    part = cache.field(grid, (30.0, 10.0), within=5.0)
    assert np.isinf(part).sum() > np.isinf(cache.field(grid, (30.0, 10.0))).sum() and cache.computed == 3


def test_a_field_reaching_points_reads_and_descends_as_the_whole_field_there():
    """Sources and points anywhere on the office maps (in walls and shut rooms too): the
    nearest point reached reads and descends as on the whole field, to the last bit, every
    finite value is the whole field's, and a point the source cannot reach reads inf."""
    rng = np.random.default_rng(3)
    kinds = set()
    for _, grid in office_grids(range(2)):
        cache = FieldCache()
        free = np.argwhere(~grid.occupied)
        anywhere = np.argwhere(np.ones(grid.shape, dtype=bool))
        for _ in range(12):
            r, c = free[rng.integers(len(free))]
            src = grid.center_of(int(r), int(c))
            cells = anywhere[rng.integers(len(anywhere), size=int(rng.integers(1, 4)))]
            pts = [grid.center_of(int(r), int(c)) for r, c in cells]
            if rng.random() < 0.5:  # near the source: a narrow band is enough
                pts = [(src[0] + rng.uniform(-8, 8), src[1] + rng.uniform(-8, 8)) for _ in pts]
            whole = distance_field(grid, src)
            got = cache.reaching(grid, src, pts)
            finite = np.isfinite(got)
            assert np.array_equal(got[finite], whole[finite])
            near = min(value_at(whole, grid, p) for p in pts)
            assert min(value_at(got, grid, p) for p in pts) == near
            if math.isfinite(near):
                assert np.array_equal(got[whole <= near], whole[whole <= near])
            for p in pts:
                if value_at(whole, grid, p) == near:  # the nearest: the descent from it
                    assert plan_path(got, grid, p, src) == plan_path(whole, grid, p, src)
            banded = np.isinf(got).sum() > np.isinf(whole).sum()
            kinds.add("unreached" if math.isinf(near) else "band" if banded else "whole")
    assert kinds == {"unreached", "band", "whole"}


def test_a_field_reaching_a_point_is_marched_once_and_widened_only_for_a_farther_one():
    grid = one_wall_grid()
    cache = FieldCache()
    src = (15.0, 10.0)
    first = cache.reaching(grid, src, [(17.0, 10.0)])
    assert cache.computed == 1 and np.isinf(first).any()
    assert cache.reaching(grid, src, [(16.0, 11.0)]) is first and cache.computed == 1
    assert cache.field(grid, src, within=2.0) is first  # a narrower band asked for: this one
    wider = cache.reaching(grid, src, [(35.0, 30.0)])
    assert cache.computed == 2 and math.isfinite(value_at(wider, grid, (35.0, 30.0)))
    assert cache.reaching(grid, src, [(17.0, 10.0)]) is wider  # it replaced the first
    whole = cache.field(grid, src)
    assert cache.computed == 3 and cache.reaching(grid, src, [(35.0, 30.0)]) is whole


def test_a_path_is_sampled_as_the_plain_loop_samples_it_to_the_last_bit():
    from agent.chain import _densify

    def loop(path, step):  # the arithmetic relay placement was first written with
        pts, arc = [path[0]], [0.0]
        for a, b in zip(path, path[1:], strict=False):
            seg = distance(a, b)
            n = max(1, math.ceil(seg / step))
            for i in range(1, n + 1):
                f = i / n
                pts.append((a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])))
                arc.append(arc[-1] + seg / n)
        return pts, arc

    rng = np.random.default_rng(8)
    for _ in range(300):
        path = [tuple(p) for p in rng.uniform(0, 100, (int(rng.integers(1, 9)), 2)).tolist()]
        if len(path) > 2:
            path[2] = path[1]  # a repeated point: a segment of length 0
        step = float(rng.choice([0.1, 0.25, 0.3]))
        pos, arc = _densify(path, step)
        want_pts, want_arc = loop(path, step)
        assert [tuple(p) for p in pos.tolist()] == want_pts and arc.tolist() == want_arc


def test_feasible_chain_is_plan_chain_ok():
    """Agents anywhere on the office maps, in walls and shut rooms too: the cheap answer is
    Alg. 1's."""
    rng = np.random.default_rng(5)
    answers = set()
    for scenario, grid in office_grids():
        w = scenario.world
        cells = np.argwhere(np.ones(grid.shape, dtype=bool))
        for n in (3, 7, 12):
            for _ in range(4):
                picks = cells[rng.integers(len(cells), size=n)]
                agents = {i: grid.center_of(int(r), int(c)) for i, (r, c) in enumerate(picks)}
                if rng.random() < 0.5:  # most of the team where it started
                    agents.update(dict(enumerate(scenario.agents)))
                ok = plan_chain(grid, agents, w.base, w.goal, 30.0, FieldCache()).ok
                cache = FieldCache()
                assert (feasible_chain(grid, agents, w.base, w.goal, 30.0, cache) is not None) == ok
                answers.add((ok, cache.computed == 1))  # one field: told without Alg. 1
    assert {(True, True), (False, False)} <= answers


def test_a_chain_found_stands_on_a_map_changed_away_from_it_and_falls_with_a_change_across_it():
    """The conclusion test's witness. The open corridor: the chain runs along it. Walls drawn
    in the rooms north of it, and the agents moved, leave it standing (no field is marched to
    know); a wall across the corridor cuts a hop, and an agent shut in a box cannot take a
    goal: then it does not stand, and the test looks for a chain again."""
    from scenes import BASE, GOAL, corridor_cut

    g = corridor_cut()
    occ = g.occupied.copy()
    occ[1:10, 80:81] = False  # the fire door open
    open_corridor = OccupancyGrid(occ, g.resolution)
    agents = {i: (4.0 + 2 * i, 3.0) for i in range(6)}
    cache = FieldCache()
    goals = feasible_chain(open_corridor, agents, BASE, GOAL, 30.0, cache)
    assert goals is not None and goals[-1] == GOAL and len(goals) <= len(agents)

    rooms = occ.copy()
    rooms[30:40, 20:30] = True  # furniture in room 1
    moved = {i: (x + 10.0, y) for i, (x, y) in agents.items()}
    cache = FieldCache()
    assert chain_stands(OccupancyGrid(rooms, g.resolution), goals, moved, BASE, 30.0, cache)
    assert cache.computed == 0

    across = occ.copy()
    across[1:10, 100:101] = True  # a wall across the corridor at x = 50 m
    assert not chain_stands(OccupancyGrid(across, g.resolution), goals, agents, BASE, 30.0, FieldCache())
    boxed = occ.copy()
    boxed[36:45, 46:55] = True
    boxed[37:44, 47:54] = False  # a sealed box in room 2, round (25, 20)
    grid = OccupancyGrid(boxed, g.resolution)
    assert chain_stands(grid, goals, agents, BASE, 30.0, FieldCache())
    assert not chain_stands(grid, goals, {**agents, 0: (25.0, 20.0)}, BASE, 30.0, FieldCache())


def _relay_goals_in_python(grid: OccupancyGrid, path: list, c_range: float, limit: int) -> ChainGoals:
    """The rule `relay_goals` states, in Python: the reference for the compiled one."""
    pos, arc = _densify(path, grid.resolution / 2.0)
    cur, cur_s = _at(pos, 0), 0.0
    goals: list = []
    end = _at(pos, -1)
    while True:
        if distance(cur, end) <= c_range and line_of_sight(grid, cur, end):
            goals.append(end)
            return ChainGoals(tuple(path), tuple(goals))
        nxt = _farthest_visible(grid, pos, arc, cur, cur_s, c_range)
        if nxt is None:
            return ChainGoals(tuple(path), reason=LINE_OF_SIGHT)
        cur, cur_s = nxt
        goals.append(cur)
        if len(goals) >= limit:  # the goal itself still needs one more agent
            return ChainGoals(tuple(path), reason=NOT_ENOUGH_AGENTS)


def _at(pos: np.ndarray, i: int) -> tuple:
    """Sample i as a point of Python floats (what line of sight reads fastest)."""
    return (float(pos[i, 0]), float(pos[i, 1]))


def _circle_exit(a, b, centre, r):
    """Farthest point of segment a->b within distance r of centre, if the segment leaves the disc."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    fx, fy = a[0] - centre[0], a[1] - centre[1]
    qa = dx * dx + dy * dy
    if qa == 0:
        return None
    qb = 2 * (fx * dx + fy * dy)
    qc = fx * fx + fy * fy - r * r
    disc = qb * qb - 4 * qa * qc
    if disc < 0:
        return None
    t = (-qb + math.sqrt(disc)) / (2 * qa)
    if not 0.0 <= t <= 1.0:
        return None
    for _ in range(60):  # never a hair beyond the range, whatever the rounding
        p = (a[0] + t * dx, a[1] + t * dy)
        if distance(centre, p) <= r:
            return p
        t -= 1e-12 + 1e-9 * t
    return None


def _farthest_visible(grid, pos, arc, cur, cur_s, c_range):
    """The farthest point ahead on the path in range and in sight of `cur`, scanning the
    stretch before the path first leaves the range disc; None when not even the next
    sample qualifies (`pos`: the path's samples, `arc`: their arc lengths). Galloping keeps
    it to O(log n) line-of-sight checks."""
    start = int(np.searchsorted(arc, cur_s + 1e-9, side="left"))
    if start >= len(pos):
        return None
    d = np.hypot(pos[start:, 0] - cur[0], pos[start:, 1] - cur[1])
    outside = np.nonzero(d > c_range)[0]
    stop = start + (int(outside[0]) if outside.size else len(d))  # first sample out of range
    if stop == start or not line_of_sight(grid, cur, _at(pos, start)):
        return None
    ok, step = start, 1
    while ok + step < stop and line_of_sight(grid, cur, _at(pos, ok + step)):
        ok += step
        step *= 2
    hi = min(ok + step, stop)
    while hi - ok > 1:
        mid = (ok + hi) // 2
        if line_of_sight(grid, cur, _at(pos, mid)):
            ok = mid
        else:
            hi = mid
    if ok + 1 == stop and stop < len(pos):
        # the path leaves the disc next: its exact crossing point beats the last sample
        p = _circle_exit(_at(pos, ok), _at(pos, stop), cur, c_range)
        if p is not None and line_of_sight(grid, cur, p):
            return p, float(arc[ok]) + distance(_at(pos, ok), p)
    return _at(pos, ok), float(arc[ok])


def test_the_compiled_relay_goals_are_the_python_rule_to_the_bit():
    """Chain paths on the office maps (shortest paths between free cells, the base-to-goal
    path among them) at ranges from a few metres to the map's size, and every limit the
    planner uses: the same goals, to the last bit, and the same reason where there are none."""
    rng = np.random.default_rng(11)
    reasons = set()
    for scenario, grid in office_grids(range(2)):
        w = scenario.world
        free = np.argwhere(~grid.occupied)
        ends = [(w.base, w.goal)] + [
            tuple(grid.center_of(int(r), int(c)) for r, c in free[rng.integers(len(free), size=2)])
            for _ in range(12)
        ]
        paths = [[w.base, w.goal]]  # straight through the walls: no line of sight on the way
        for a, b in ends:
            path = plan_path(distance_field(grid, b), grid, a, b)
            if path is not None:
                paths.append(shortcut(grid, list(path)))
        for path in paths:
            for c_range in (2.5, 7.3, 15.0, 30.0, 80.0):
                for limit in (1, 3, 7, 10**6):
                    want = _relay_goals_in_python(grid, list(path), c_range, limit)
                    got = relay_goals(grid, list(path), c_range, limit)
                    assert got == want, (path[0], path[-1], c_range, limit)
                    reasons.add(got.reason)
    assert reasons == {None, LINE_OF_SIGHT, NOT_ENOUGH_AGENTS}


def _descent_in_python(field: np.ndarray, grid: OccupancyGrid, start) -> list:
    """The rule `descend` states, cell by cell in Python: the reference for the compiled one."""
    row, col = grid.cell_of(*start)
    ny, nx = field.shape
    occ, out = grid.occupied, []
    order = [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)]
    while True:
        best, best_rc = field[row, col], None
        for dr, dc in order:
            r, c = row + dr, col + dc
            if not (0 <= r < ny and 0 <= c < nx) or occ[r, c]:
                continue
            if dr and dc and (occ[row + dr, col] or occ[row, col + dc]):
                continue
            if field[r, c] < best:
                best, best_rc = field[r, c], (r, c)
        if best_rc is None:
            return out
        row, col = best_rc
        out.append(grid.center_of(row, col))


@pytest.mark.parametrize("backend", ["skfmm", "fast"])
def test_the_compiled_descent_steps_to_the_cells_the_rule_gives(backend):
    """On office fields, and on the same fields floored to whole metres (ties everywhere: the
    order of the neighbours decides), from starts anywhere."""
    rng = np.random.default_rng(11)
    for _, grid in office_grids(range(2)):
        free = np.argwhere(~grid.occupied)
        for r, c in free[rng.integers(len(free), size=2)]:
            src = grid.center_of(int(r), int(c))
            marched = distance_field(grid, src, backend=backend)
            for field in (marched, np.floor(marched)):
                for r2, c2 in free[rng.integers(len(free), size=20)]:
                    start = grid.center_of(int(r2), int(c2))
                    if math.isfinite(field[r2, c2]):
                        assert descend(field, grid, start, src)[1:-1] == _descent_in_python(
                            field, grid, start
                        )


def test_descents_and_paths_that_reuse_earlier_ones_are_the_same_to_the_last_bit():
    """A cached (read-only) field keeps the descents and pulled tails of earlier paths; a
    writeable copy of it keeps none: every descent and pull is done afresh."""
    rng = np.random.default_rng(5)
    cache = FieldCache()
    for _, grid in office_grids(range(2)):
        free = np.argwhere(~grid.occupied)
        for r, c in free[rng.integers(len(free), size=2)]:
            src = grid.center_of(int(r), int(c))
            field = cache.field(grid, src)
            for r2, c2 in free[rng.integers(len(free), size=30)]:
                x, y = grid.center_of(int(r2), int(c2))
                start = (x + rng.uniform(-0.2, 0.2), y + rng.uniform(-0.2, 0.2))
                cells = descend(field.copy(), grid, start, src)
                assert descend(field, grid, start, src) == cells
                # paths from starts whose descents merge share their pulled tails: the same
                assert plan_path(field, grid, start, src) == shortcut(grid, cells)
    unreachable = np.full(grid.shape, np.inf)
    assert descend(unreachable, grid, start, src) is None
