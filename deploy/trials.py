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
from agent.paths import point_at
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
    agents = _place_team(world, prior, config, rng, cache or FieldCache())

    closures, openings = door_changes(world, config)
    open_doors = sorted(d.name for d in world.doors if d.open)
    closed_doors = sorted(d.name for d in world.doors if not d.open)
    events = [ChangeEvent(0.0, "door-close", str(n)) for n in _pick(rng, open_doors, closures)]
    events += [ChangeEvent(0.0, "door-open", str(n)) for n in _pick(rng, closed_doors, openings)]
    doors_now = {d.name: d.open for d in world.doors}
    for ev in events:
        doors_now[ev.door] = ev.kind == "door-open"
    grid = world.grid(doors_now)
    keep_clear = [world.base, world.goal, *agents]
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


def _place_obstacle(grid: OccupancyGrid, keep_clear, config: RunConfig, rng, tries: int = 2000):
    tc = config.trial
    res = grid.resolution
    for _ in range(tries):
        w = round(rng.uniform(tc.obstacle_min, tc.obstacle_max) / res) * res
        h = round(rng.uniform(tc.obstacle_min, tc.obstacle_max) / res) * res
        x = round(rng.uniform(0, grid.width - w) / res) * res + grid.origin[0]
        y = round(rng.uniform(0, grid.height - h) / res) * res + grid.origin[1]
        rr, cc = grid.rect_cells(x, y, w, h)
        if grid.occupied[rr, cc].any():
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
