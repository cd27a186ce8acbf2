"""Whether a chain exists: the fewest robots that carry one from the base to the goal.

Alg. 1 is a planner (a shortest path, relays placed greedily along it, a door as a via), not
an existence test: it is neither monotone in the map nor complete, and finds no chain on maps
that have one. This is the test: a breadth-first search over the centres of free cells
(agent/_hops.c), a hop at most c_range long with line of sight, the last robot at the goal.
It is sound (every chain it returns is checked hop by hop with the radio's own test) and
complete at the grid's resolution: a chain that needs robots placed finer than a cell can be
missed (Alg. 1 places relays at exactly c_range: agent.chain tries it first), one of whole
cells cannot.

Robots and relays are in the base's free region: no line of sight crosses from one
4-connected free region into another (a supercover does not slip between diagonal wall
cells), so a chain lies in the region of the base, and only the robots there can form it.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from agent import _hops
from agent.fields import FieldCache, regions
from protocol.comms import linked
from protocol.grid import OccupancyGrid

Point = tuple[float, float]
NO_CHAIN_MAPS = 16  # maps without a chain kept per base and goal, to answer their supersets


def min_chain(
    grid: OccupancyGrid, base: Point, goal: Point, c_range: float, max_robots: int, cache: FieldCache
) -> tuple[Point, ...] | None:
    """The relay positions of a chain of the fewest robots, at most `max_robots` (the last at
    the goal), or None where there is none; kept per map in `cache`."""
    key = ("min-chain", grid.digest, *map(float, (*base, *goal, c_range)), int(max_robots))
    if key in cache.extra:
        return cache.extra[key]
    # a map with more obstacles than one that had no chain has none either (fewer cells, fewer
    # hops): a belief that only grew its obstacles costs no search
    frame = (grid.shape, grid.origin, float(grid.resolution))
    none_on = cache.extra.setdefault(("no-chain", frame, *map(float, (*base, *goal, c_range))), [])
    if any(budget >= max_robots and not (occ > grid.occupied).any() for occ, budget in none_on):
        return None
    chain = None
    allowed = _base_region(grid, base, cache)
    goal_cell = grid.cell_of(*goal)
    if allowed is not None and grid.in_bounds(*goal_cell) and allowed[goal_cell]:
        ny, nx = grid.shape
        cells = allowed.astype(np.uint8).tobytes()
        at = (*map(float, grid.origin), float(grid.resolution), *map(float, base), *map(float, goal))
        found = _hops.min_hops(grid.flat_occupied, cells, ny, nx, *at, float(c_range), int(max_robots), False)
        if found is not None:
            chain = tuple((float(x), float(y)) for x, y in found)
            hops = list(zip((base, *chain[:-1]), chain, strict=True))
            if not all(linked(grid, a, b, c_range) for a, b in hops):
                raise AssertionError(f"min_hops returned a chain the radio would not carry: {chain}")
    if chain is None and len(none_on) < NO_CHAIN_MAPS:
        none_on.append((grid.occupied, int(max_robots)))
    cache.extra[key] = chain
    return chain


def chain_exists(
    grid: OccupancyGrid,
    base: Point,
    goal: Point,
    agents: Mapping[int, Point],
    c_range: float,
    cache: FieldCache,
) -> bool:
    """Whether the robots at `agents` can form a chain on `grid`: the fewest a chain needs are
    no more than those in the base's region (they reach every cell of it)."""
    allowed = _base_region(grid, base, cache)
    if allowed is None:
        return False
    cells = [grid.cell_of(*p) for p in agents.values()]
    here = sum(1 for c in cells if grid.in_bounds(*c) and allowed[c])
    chain = min_chain(grid, base, goal, c_range, len(agents), cache)
    return chain is not None and len(chain) <= here


def _base_region(grid: OccupancyGrid, base: Point, cache: FieldCache) -> np.ndarray | None:
    cell = grid.cell_of(*base)
    if not grid.in_bounds(*cell) or grid.is_occupied_cell(*cell):
        return None
    labels = regions(grid, cache)
    return labels == labels[cell]
