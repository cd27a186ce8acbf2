"""Whether a chain exists (agent.existence): sound, complete at the grid's resolution, and the
plan wherever Alg. 1 finds none."""

from __future__ import annotations

import numpy as np
import pytest

from agent import _hops
from agent.chain import NOT_ENOUGH_AGENTS, chain_goals, plan_chain, relay_goals
from agent.existence import chain_exists, min_chain
from agent.fields import FieldCache, regions
from agent.paths import plan_path
from protocol.comms import linked
from protocol.grid import OccupancyGrid
from tests.scenes import BASE, GOAL, RES, corridor_cut


def search(grid, base, goal, c_range, budget, every):
    allowed = regions(grid, FieldCache())
    allowed = (allowed == allowed[grid.cell_of(*base)]).astype(np.uint8).tobytes()
    ny, nx = grid.shape
    return _hops.min_hops(
        grid.flat_occupied, allowed, ny, nx, *grid.origin, RES, *base, *goal, c_range, budget, every
    )


def assert_real(grid, base, chain, c_range):
    for a, b in zip((base, *chain[:-1]), chain, strict=True):
        assert linked(grid, a, b, c_range), (a, b)


def test_a_corridor_cut_alg1_finds_no_chain_round_it_the_search_does_and_the_plan_is_that_chain():
    grid, c_range, team = corridor_cut(), 12.0, 10
    cache = FieldCache()
    path = plan_path(cache.field(grid, GOAL), grid, BASE, GOAL)
    assert relay_goals(grid, list(path), c_range, team).reason == NOT_ENOUGH_AGENTS  # Alg. 1 alone
    chain = min_chain(grid, BASE, GOAL, c_range, team, cache)
    assert chain is not None and len(chain) == 10 and chain[-1] == GOAL
    assert_real(grid, BASE, chain, c_range)
    agents = {i: (3.0 + i, 3.0) for i in range(team)}
    assert chain_exists(grid, BASE, GOAL, agents, c_range, cache)
    plan = plan_chain(grid, agents, BASE, GOAL, c_range, cache)
    assert plan.ok and plan.goals == chain and sorted(plan.assignment.values()) == list(range(team))
    # one robot fewer: no chain, and the plan says why
    fewer = dict(list(agents.items())[:-1])
    assert not chain_exists(grid, BASE, GOAL, fewer, c_range, cache)
    assert plan_chain(grid, fewer, BASE, GOAL, c_range, cache).reason == NOT_ENOUGH_AGENTS


def random_map(rng) -> OccupancyGrid:
    occ = np.zeros((40, 40), dtype=bool)
    occ[[0, -1], :] = occ[:, [0, -1]] = True
    for _ in range(rng.integers(3, 9)):
        r, c = rng.integers(1, 36, size=2)
        h, w = rng.integers(1, 14, size=2)
        occ[r : r + h, c : c + 2] = True if rng.random() < 0.5 else occ[r : r + h, c : c + 2]
        occ[r : r + 2, c : c + w] = True
    return OccupancyGrid(occ, RES)


def free_point(grid, rng):
    cells = np.argwhere(~grid.occupied)
    return grid.center_of(*cells[rng.integers(len(cells))])


@pytest.mark.parametrize("seed", range(12))
def test_the_edge_search_finds_as_few_robots_as_the_exhaustive_one_and_every_chain_is_real(seed):
    rng = np.random.default_rng(seed)
    grid = random_map(rng)
    for _ in range(4):
        base, goal = free_point(grid, rng), free_point(grid, rng)
        c_range = float(rng.uniform(3.0, 8.0))
        fast = search(grid, base, goal, c_range, 12, False)
        every = search(grid, base, goal, c_range, 12, True)
        assert (fast is None) == (every is None)
        if fast is not None:
            assert len(fast) == len(every)
            assert_real(grid, base, fast, c_range)
            assert_real(grid, base, every, c_range)


@pytest.mark.parametrize("seed", range(12))
def test_the_plan_has_a_chain_wherever_alg1_or_the_exhaustive_search_has_one_and_alg1s_where_it_has(seed):
    # Alg. 1 places relays at exactly c_range, finer than cell centres: the planner tries it
    # first, so the two together are what "a chain exists" means
    rng = np.random.default_rng(100 + seed)
    grid = random_map(rng)
    cache = FieldCache()
    for _ in range(4):
        base, goal = free_point(grid, rng), free_point(grid, rng)
        c_range = float(rng.uniform(3.0, 8.0))
        path = plan_path(cache.field(grid, goal), grid, base, goal)
        every = search(grid, base, goal, c_range, 12, True)
        for team in (2, 4, 6, 9):
            planned = chain_goals(grid, base, goal, c_range, team, cache=cache)
            alg1 = relay_goals(grid, list(path), c_range, team) if path is not None else None
            if alg1 is not None and alg1.ok:
                assert planned.goals == alg1.goals
            lattice = every is not None and len(every) <= team
            assert planned.ok == (lattice or (alg1 is not None and alg1.ok))
            if planned.ok:
                assert_real(grid, base, planned.goals, c_range)


def test_no_chain_to_a_goal_walled_off_from_the_base_nor_with_the_robots_shut_in_elsewhere():
    grid = corridor_cut()
    sealed = grid.with_cells(*grid.rect_cells(30, 5, 2, 0.5), True).with_cells(
        *grid.rect_cells(48, 5, 2, 0.5), True
    )
    cache = FieldCache()
    assert min_chain(sealed, BASE, GOAL, 12.0, 30, cache) is None
    # a chain exists, but the robots are in the rooms' other side: none can stand on it
    agents = {i: (70.0, 20.0) for i in range(12)}  # room 4, no door
    assert min_chain(grid, BASE, GOAL, 12.0, 12, cache) is not None
    assert not chain_exists(grid, BASE, GOAL, agents, 12.0, cache)


def test_the_base_in_sight_of_the_goal_needs_one_robot_at_the_goal():
    grid = corridor_cut()
    near = (12.0, 3.0)
    assert min_chain(grid, BASE, near, 12.0, 3, FieldCache()) == (near,)


def test_a_map_with_more_obstacles_than_one_without_a_chain_has_none_and_the_answer_is_the_fresh_one():
    grid, c_range = corridor_cut(), 12.0
    cache = FieldCache()
    assert min_chain(grid, BASE, GOAL, c_range, 8, cache) is None
    more = grid.with_cells(*grid.rect_cells(10, 10, 3, 3), True)
    assert min_chain(more, BASE, GOAL, c_range, 8, cache) is None
    assert min_chain(more, BASE, GOAL, c_range, 8, FieldCache()) is None
    # fewer obstacles (the fire door open): the memo does not answer for it
    opened = grid.with_cells(*grid.rect_cells(40, 0.5, 0.5, 4.5), False)
    assert min_chain(opened, BASE, GOAL, c_range, 8, cache) is not None
