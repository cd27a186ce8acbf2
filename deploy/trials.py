"""The trial generator of paper Sect. 5.1, and the `solvable` judgement.

Both need the planner and the world, which is why they live in `deploy`: the team is
staged along its initial chain plan (computed on the prior map), and a trial is solvable
when the planner finds a chain on the true map for the team where it stands (Alg. 1's, or
where it finds none the fewest-robot chain of agent.existence, complete at the grid's
resolution).
"""

from __future__ import annotations

import numpy as np

from agent.chain import ChainPlan, plan_chain
from agent.fields import FieldCache
from agent.paths import plan_path, point_at
from protocol.config import RunConfig
from protocol.geometry import polyline_length
from protocol.grid import OccupancyGrid
from world_sim.scenario import ChangeEvent, Scenario
from world_sim.worldmap import WorldMap

GENERATOR_TAG = 0x5E1A  # keeps trial streams apart from any other use of the same seed


class TrialError(ValueError):
    pass


def trial_rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([GENERATOR_TAG, seed]))


def generate(
    world: WorldMap, config: RunConfig, seed: int | None = None, cache: FieldCache | None = None
) -> Scenario:
    """A seeded trial: doors closed and opened, obstacles dropped, the team staged. `cache`:
    fields to plan the staging with (those of the prior map serve every seed)."""
    seed = config.seed if seed is None else seed
    rng = trial_rng(seed)
    tc = config.trial
    prior = world.prior
    cache = cache or FieldCache()
    agents = _place_team(world, prior, config, rng, cache)

    closures, openings = door_changes(world, config)
    open_doors = sorted(d.name for d in world.doors if d.open)
    closed_doors = sorted(d.name for d in world.doors if not d.open)
    keep_clear = [world.base, world.goal, *agents]
    if tc.profile == "paper":
        events = _on_routes(world, config, rng, cache, keep_clear)
        return Scenario(world, tuple(events), tuple(agents), seed, {"placement": tc.placement})
    events = [ChangeEvent(0.0, "door-close", str(n)) for n in _pick(rng, open_doors, closures)]
    events += [ChangeEvent(0.0, "door-open", str(n)) for n in _pick(rng, closed_doors, openings)]
    doors_now = {d.name: d.open for d in world.doors}
    for ev in events:
        doors_now[ev.door] = ev.kind == "door-open"
    grid = world.grid(doors_now)
    for _ in range(tc.obstacles):
        rect = _place_obstacle(grid, keep_clear, config, rng)
        events.append(ChangeEvent(0.0, "obstacle", rect=rect))
        rr, cc = grid.rect_cells(*rect)
        grid = grid.with_cells(rr, cc, True)
    return Scenario(world, tuple(events), tuple(agents), seed, {"placement": tc.placement})


def door_changes(world: WorldMap, config: RunConfig) -> tuple[int, int]:
    """How many doors a trial closes and opens: what the trial asks for, or all the map has
    where it has fewer (a map_server map has none: its trials drop obstacles only)."""
    open_doors = sum(d.open for d in world.doors)
    return min(config.trial.closures, open_doors), min(config.trial.openings, len(world.doors) - open_doors)


def _pick(rng, names: list[str], n: int) -> list:
    return list(rng.choice(names, n, replace=False)) if n else []


DOORWAY_M = 0.25  # a route point this close to a door's rectangle goes through the door
NARROWEST_OF = 16  # an obstacle on a route stands at the narrowest of this many of its points


def _on_routes(world: WorldMap, config: RunConfig, rng, cache: FieldCache, keep_clear) -> list[ChangeEvent]:
    """The paper profile: the openings anywhere, then each closure a door on the route a chain
    takes at that moment, and each obstacle across that route at a narrow point of it (a
    doorway, a corridor), so that every change forces the next route elsewhere."""
    from scipy import ndimage  # here: the default profile's trials (and every `relink run`) need none

    closures, openings = door_changes(world, config)
    doors_now = {d.name: d.open for d in world.doors}
    opened = _pick(rng, sorted(n for n, o in doors_now.items() if not o), openings)
    events = [ChangeEvent(0.0, "door-open", str(n)) for n in opened]
    doors_now.update(dict.fromkeys(opened, True))
    rects = {d.name: d.rect for d in world.doors}
    for _ in range(closures):
        route = _route(world, world.grid(doors_now), cache)
        shut = [n for n, o in doors_now.items() if o and n not in opened]
        near = [n for n in shut if route is not None and _through(route, rects[n])]
        (door,) = _pick(rng, sorted(near or shut), 1)
        events.append(ChangeEvent(0.0, "door-close", str(door)))
        doors_now[door] = False
    grid = world.grid(doors_now)
    for _ in range(config.trial.obstacles):
        route = _route(world, grid, cache)
        at, span = None, 0.0
        if route is not None:
            free = ndimage.distance_transform_edt(~grid.occupied)
            picks = [route[i] for i in rng.integers(len(route), size=NARROWEST_OF)]
            at = min(picks, key=lambda p: free[grid.cell_of(*p)])
            span = 2.0 * free[grid.cell_of(*at)] * grid.resolution  # the free width there
        rect = _place_obstacle(grid, keep_clear, config, rng, at, span)
        events.append(ChangeEvent(0.0, "obstacle", rect=rect))
        rr, cc = grid.rect_cells(*rect)
        grid = grid.with_cells(rr, cc, True)
    return events


def _route(world: WorldMap, grid: OccupancyGrid, cache: FieldCache) -> list[tuple[float, float]] | None:
    """The shortest path from the base to the goal on `grid`, a point every half metre: the
    route a chain takes (its relays stand along it)."""
    path = plan_path(cache.field(grid, world.goal), grid, world.base, world.goal)
    if not path:
        return None
    return [point_at(path, s) for s in np.arange(0.0, polyline_length(path) + 0.5, 0.5)]


def _through(route, rect) -> bool:
    """The route goes through the door (a point of it within the door's rectangle)."""
    x, y, w, h = rect
    px, py, m = *np.asarray(route).T, DOORWAY_M
    return bool(((px >= x - m) & (px <= x + w + m) & (py >= y - m) & (py <= y + h + m)).any())


def _place_team(
    world: WorldMap, prior: OccupancyGrid, config: RunConfig, rng, cache: FieldCache
) -> list[tuple[float, float]]:
    n = config.team.n_agents
    if config.trial.placement == "uniform":
        reach = np.isfinite(cache.field(prior, world.base))
        cells = np.argwhere(reach)
        picks = cells[rng.choice(len(cells), n, replace=False)]
        return [_jitter(prior, r, c, rng) for r, c in picks]
    # deployment: the team left the base along its initial plan and is caught on the way
    start = dict.fromkeys(range(n), world.base)
    plan = plan_chain(prior, start, world.base, world.goal, config.team.c_range, cache, door_centres(world))
    if not plan.ok:
        raise TrialError(f"map {world.name!r}: no initial chain on the prior map ({plan.reason})")
    out = []
    for i in range(n):
        path = plan.paths.get(i) or plan.chain_path
        frac = rng.uniform(0.0, 1.0)
        out.append(point_at(list(path), frac * polyline_length(path)))
    return out


def _jitter(grid: OccupancyGrid, r: int, c: int, rng) -> tuple[float, float]:
    x, y = grid.center_of(int(r), int(c))
    h = grid.resolution * 0.4
    return (float(x + rng.uniform(-h, h)), float(y + rng.uniform(-h, h)))


def _place_obstacle(
    grid: OccupancyGrid, keep_clear, config: RunConfig, rng, at=None, span: float = 0.0, tries: int = 2000
):
    """An obstacle in free space away from base, goal and robots; or (`at`) one centred on that
    point, at least `span` wide where the sizes allow, which may lean on walls (a crate across
    a corridor blocks it), where one fits there."""
    tc = config.trial
    res = grid.resolution
    for attempt in range(tries):
        centred = at is not None and attempt < tries // 2
        low = min(tc.obstacle_max, max(tc.obstacle_min, span)) if centred else tc.obstacle_min
        w = round(rng.uniform(low, tc.obstacle_max) / res) * res
        h = round(rng.uniform(low, tc.obstacle_max) / res) * res
        if centred:
            x = round((at[0] - w / 2 - grid.origin[0]) / res) * res + grid.origin[0]
            y = round((at[1] - h / 2 - grid.origin[1]) / res) * res + grid.origin[1]
        else:
            x = round(rng.uniform(0, grid.width - w) / res) * res + grid.origin[0]
            y = round(rng.uniform(0, grid.height - h) / res) * res + grid.origin[1]
        rr, cc = grid.rect_cells(x, y, w, h)
        # on a route it may lean on walls (a crate across a corridor blocks it); elsewhere it
        # stands in free space
        if grid.occupied[rr, cc].all() if centred else grid.occupied[rr, cc].any():
            continue
        if any(_rect_distance((x, y, w, h), p) < tc.clearance for p in keep_clear):
            continue
        return (float(x), float(y), float(w), float(h))
    raise TrialError("could not place an obstacle in free space away from base, goal and robots")


def _rect_distance(rect, p) -> float:
    x, y, w, h = rect
    dx = max(x - p[0], 0.0, p[0] - (x + w))
    dy = max(y - p[1], 0.0, p[1] - (y + h))
    return float(np.hypot(dx, dy))


def door_centres(world: WorldMap) -> tuple[tuple[float, float], ...]:
    return tuple((x + w / 2, y + h / 2) for x, y, w, h in (d.rect for d in world.doors))


def truth_plan(scenario: Scenario, config: RunConfig, cache: FieldCache | None = None) -> ChainPlan:
    """The planner (Alg. 1, or the fewest-robot chain) on the final true map for the team
    where it starts."""
    agents = dict(enumerate(scenario.agents))
    w = scenario.world
    return plan_chain(
        scenario.final_truth, agents, w.base, w.goal, config.team.c_range, cache, door_centres(w)
    )


def solvable(scenario: Scenario, config: RunConfig, cache: FieldCache | None = None) -> bool:
    return truth_plan(scenario, config, cache).ok
