"""Alg. 1, the chain planner: chain path, relay goals, Hungarian assignment, agent paths.

Where Alg. 1 places no chain, the fewest-robot chain of agent.existence is the plan: a team
that can form a chain is never told it cannot.

Fields are computed from the goals, not from the agents: the mission goal's field gives
the chain path (descending from the base) and, like every relay goal's field, the cost
of every agent to that goal. So a plan costs one FMM per goal, and a replan after the
agents moved on an unchanged map costs none (the fields are cached by map and source).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from agent import _relays
from agent.assignment import assign
from agent.existence import min_chain
from agent.fields import FieldCache, regions, value_at, values_at
from agent.paths import Point, plan_path, shortcut
from protocol.comms import linked
from protocol.geometry import distance, polyline_length
from protocol.grid import OccupancyGrid

# weight (1/m) of the squared distances that break ties between assignments of equal total
# distance: agents strung along one corridor toward goals further along it cost the same
# whichever goes where, and an arbitrary pick that flips as they move swaps their goals back
# and forth at every replan; the squares prefer the order-keeping one (the agent ahead takes
# the goal ahead), which stays the same as they go
TIE_BREAK = 1e-4
# cost (m) taken off the goal an agent already heads for: a replan moves it to another goal
# only when that saves more than this, so two agents whose costs cross on the way (one sent
# back to intercept, the other ahead) do not trade goals at each replan and turn round
STICKY = 10.0
SAME_GOAL = 1.0  # m: a goal of the new chain this close to an agent's old goal is that goal
# cost (m) added to every goal but its own for an agent pinned to a goal: large, so that it
# keeps that goal whenever any assignment allows, and finite, so that one still exists when
# two agents are pinned to one goal
PIN = 1e6

NO_PATH = "no-path"  # no path from the base to the goal
NOT_ENOUGH_AGENTS = "not-enough-agents"  # the chain needs more relays than there are agents
LINE_OF_SIGHT = "line-of-sight"  # no point ahead on the path is both in range and in sight
UNREACHABLE = "unreachable"  # the agents cannot reach the goals


@dataclass(frozen=True)
class ChainGoals:
    """Alg. 1 l. 1-2: the chain path and the relay goals along it (the last is the mission
    goal), or the reason there are none. They depend on the map, not on the agents."""

    path: tuple[Point, ...] = ()
    goals: tuple[Point, ...] = ()
    reason: str | None = None

    @property
    def ok(self) -> bool:
        return self.reason is None


@dataclass(frozen=True)
class ChainPlan:
    ok: bool
    reason: str | None
    chain_path: tuple[Point, ...] = ()
    goals: tuple[Point, ...] = ()  # in chain order from the base; the last is the mission goal
    assignment: Mapping[int, int] = field(default_factory=dict)  # agent -> index into goals
    paths: Mapping[int, tuple[Point, ...]] = field(default_factory=dict)

    def goal_of(self, agent: int) -> Point | None:
        j = self.assignment.get(agent)
        return None if j is None else self.goals[j]

    @property
    def order(self) -> list[int]:
        """Assigned agents in chain order, base side first."""
        return sorted(self.assignment, key=self.assignment.__getitem__)

    def path_length(self, agent: int) -> float:
        return polyline_length(self.paths.get(agent, ()))


def relay_goals(grid: OccupancyGrid, path: list[Point], c_range: float, limit: int) -> ChainGoals:
    """Greedy farthest-visible relay placement along the chain path (fewest relays).

    From the base, each next goal is the point farthest along the path that is within
    c_range of and in line of sight with the previous one (a sample of the path every half
    cell, or the exact point where the path leaves the range disc); the last is the path's
    end. Compiled (agent/_relays.c), step for step the rule tests/test_planning.py states.
    """
    pos, arc = _densify(path, grid.resolution / 2.0)
    ny, nx = grid.shape
    x0, y0 = map(float, grid.origin)
    status, goals = _relays.goals(
        grid.flat_occupied, ny, nx, x0, y0, float(grid.resolution), np.ascontiguousarray(pos),
        np.ascontiguousarray(arc), len(pos), float(c_range), int(limit), math.hypot,
    )  # fmt: skip
    if status == 1:
        return ChainGoals(tuple(path), reason=LINE_OF_SIGHT)
    if status == 2:
        return ChainGoals(tuple(path), reason=NOT_ENOUGH_AGENTS)
    return ChainGoals(tuple(path), tuple(goals))


def _densify(path: list[Point], step: float) -> tuple[np.ndarray, np.ndarray]:
    """The path sampled at most `step` apart, each segment evenly, as an (n, 2) array, and the
    arc length at each sample. The arithmetic of the loop it replaced, sample by sample (a +
    (i / n) * (b - a), the arc summed in order), so the same floats to the last bit."""
    counts, steps = [], []
    for a, b in zip(path, path[1:], strict=False):
        seg = distance(a, b)
        n = max(1, int(math.ceil(seg / step)))
        counts.append(n)
        steps.append(seg / n)
    if not counts:
        return np.asarray(path[:1], dtype=float), np.zeros(1)
    ends = np.asarray(path, dtype=float)
    n = np.asarray(counts)
    seg_of = np.repeat(np.arange(len(counts)), n)
    i = np.arange(1, int(n.sum()) + 1) - np.repeat(np.cumsum(n) - n, n)  # 1..n within each segment
    f = i / n[seg_of]
    a, b = ends[:-1][seg_of], ends[1:][seg_of]
    inner = a + f[:, None] * (b - a)
    arc = np.cumsum(np.concatenate([[0.0], np.repeat(steps, n)]))  # in order, as `+=` did
    return np.concatenate([ends[:1], inner]), arc


def _chain_goals(g, base, goal, c_range, n_agents, vias, goal_field, cache, fewest=True) -> ChainGoals:
    """Chain path and relay goals: they depend on the map, not on where the agents are, so
    they are computed once per map and kept beside its fields. `fewest`: where Alg. 1 and the
    vias place none, the chain of the fewest robots (agent.existence) is the plan."""
    key = ("chain", g.digest, tuple(base), tuple(goal), c_range, n_agents, tuple(vias), fewest)
    hit = cache.extra.get(key)
    if hit is not None:
        return hit
    if fewest:
        out = _chain_goals(g, base, goal, c_range, n_agents, vias, goal_field, cache, fewest=False)
        if not out.ok and out.reason != NO_PATH:
            # Alg. 1 is a planner, not an existence test: where it finds no chain, the search
            # for the fewest robots may (a way round through rooms, off the shortest path)
            relays = min_chain(g, base, goal, c_range, n_agents, cache)
            if relays is not None:
                out = ChainGoals((tuple(base), *relays), relays)
    else:
        path = plan_path(goal_field, g, base, goal) if g.is_free(*base) else None
        if path is None:
            out = ChainGoals(reason=NO_PATH)
        else:
            out = relay_goals(g, list(path), c_range, limit=n_agents)
            if out.reason == NOT_ENOUGH_AGENTS and vias:
                out = _chain_via(g, base, goal, c_range, n_agents, vias, goal_field, cache) or out
    cache.extra[key] = out
    return out


def chain_goals(
    grid, base, goal, c_range, n_agents, vias=(), cache: FieldCache | None = None, fewest: bool = True
) -> ChainGoals:
    """Alg. 1's chain path and relay goals for a team of n_agents (or the reason there are
    none): what the map and the range alone decide."""
    cache = cache or FieldCache()
    return _chain_goals(grid, base, goal, c_range, n_agents, vias, cache.field(grid, goal), cache, fewest)


def _chain_via(grid, base, goal, c_range, n_agents, vias, goal_field, cache) -> ChainGoals | None:
    base_field = cache.field(grid, base)
    through = []
    for v in vias:
        length = value_at(base_field, grid, v) + value_at(goal_field, grid, v)
        if math.isfinite(length):
            through.append((length, tuple(v)))
    for _, v in sorted(through):
        first = plan_path(base_field, grid, v, base)
        second = plan_path(goal_field, grid, v, goal)
        if first is None or second is None:
            continue
        found = relay_goals(grid, shortcut(grid, first[::-1] + second[1:]), c_range, limit=n_agents)
        if found.ok:
            return found
    return None


def plan_chain(
    grid: OccupancyGrid,
    agents: Mapping[int, Point],
    base: Point,
    goal: Point,
    c_range: float,
    cache: FieldCache | None = None,
    vias: Sequence[Point] = (),
    prefer: Mapping[int, Point] | None = None,
    pinned: Mapping[int, Point] | None = None,
    fewest: bool = True,
) -> ChainPlan:
    """Alg. 1 for the agents given (their current positions) on the map given.

    The chain path is the shortest path from the base to the goal. Where it needs more
    relays than there are agents, a longer path with fewer turns may not: the paths through
    each of `vias` (door centres, say) are tried in order of length, and the first the team
    can cover is the chain path; so too where some agents cannot reach the goal at all and
    the others are too few. This extends the paper's Alg. 1, which gives up there.
    `prefer` (agent -> the goal it heads for now) makes the assignment keep those goals
    unless another saves more than STICKY metres. `pinned` (agent -> a goal it is taken to
    go to whatever this plan says: another group's, by prediction) keeps an agent on that
    goal when it is one of this chain's, so the others' goals are planned around it.
    """
    cache = cache or FieldCache()
    g = grid
    goal_field = cache.field(g, goal)
    found = _chain_goals(g, base, goal, c_range, len(agents), vias, goal_field, cache, fewest)
    if found.ok and vias:
        # agents that cannot reach the goal (shut in) count for no relay: a chain path that
        # needs more relays than the others are is looked for through the vias, as above
        able = int(np.isfinite(values_at([goal_field], g, list(agents.values()))).sum())
        if len(found.goals) > able:
            found = _chain_goals(g, base, goal, c_range, able, vias, goal_field, cache, fewest)
    chain, goals = found.path, found.goals
    if not found.ok:
        return ChainPlan(False, found.reason, chain_path=chain)
    ids = sorted(agents)
    relays = iter(cache.fields(g, [gj for gj in goals if gj != goal]))  # together, where they can
    fields = [goal_field if gj == goal else next(relays) for gj in goals]
    cost = values_at(fields, g, [agents[a] for a in ids])
    weighed = np.where(
        np.isfinite(cost), cost + TIE_BREAK * np.square(np.where(np.isfinite(cost), cost, 0)), cost
    )
    for r, a in enumerate(ids):
        p = (prefer or {}).get(a)
        if p is not None:
            for j, gj in enumerate(goals):
                if distance(gj, p) <= SAME_GOAL and np.isfinite(weighed[r, j]):
                    weighed[r, j] = max(weighed[r, j] - STICKY, 0.0)
    for r, a in enumerate(ids):
        p = (pinned or {}).get(a)
        own = [j for j, gj in enumerate(goals) if p is not None and distance(gj, p) <= SAME_GOAL]
        if own:
            others = np.ones(len(goals), dtype=bool)
            others[own] = False
            weighed[r, others] += PIN
    pairs = assign(weighed)
    if pairs is None:
        return ChainPlan(False, UNREACHABLE, chain_path=chain, goals=goals)
    assignment = {ids[r]: j for r, j in pairs}
    paths = LazyPaths(g, {a: (agents[a], goals[j], fields[j]) for a, j in assignment.items()})
    return ChainPlan(True, None, chain, goals, assignment, paths)


def feasible_chain(
    grid: OccupancyGrid,
    agents: Mapping[int, Point],
    base: Point,
    goal: Point,
    c_range: float,
    cache: FieldCache | None = None,
    vias: Sequence[Point] = (),
) -> tuple[Point, ...] | None:
    """The goals (chain order, the last the mission goal) of the chain `plan_chain` with these
    arguments forms, or None where it forms none; at one field per map where that can be
    told without the others: the march reaches exactly the 4-connected free region of its
    source, so with every agent in the region of every goal every cost is finite, and the
    assignment exists as soon as there are agents enough. Otherwise Alg. 1 decides."""
    cache = cache or FieldCache()
    found = chain_goals(grid, base, goal, c_range, len(agents), vias, cache)
    if not found.ok:
        return None
    if formable(grid, found.goals, agents, cache):
        return found.goals
    plan = plan_chain(grid, agents, base, goal, c_range, cache, vias)
    return plan.goals if plan.ok else None


def formable(
    grid: OccupancyGrid, goals: Sequence[Point], agents: Mapping[int, Point], cache: FieldCache
) -> bool:
    """Whether these agents can take these goals, by the short proof: agents enough, and every
    goal and agent in one free region, so that every assignment has its paths."""
    return len(agents) >= len(goals) and one_region(grid, [*goals, *agents.values()], cache)


def chain_stands(
    grid: OccupancyGrid,
    goals: Sequence[Point],
    agents: Mapping[int, Point],
    base: Point,
    c_range: float,
    cache: FieldCache,
) -> bool:
    """Whether a chain found on another map (its goals, as `feasible_chain` gave them) is one
    on this map that these agents can form: every hop in range and in sight, and `formable`.
    A map that changed away from the chain (a door elsewhere, cells seen, a robot moved) keeps
    it, and knowing so marches no field."""
    hops = zip((base, *goals[:-1]), goals, strict=True)
    return all(linked(grid, a, b, c_range) for a, b in hops) and formable(grid, goals, agents, cache)


def one_region(grid: OccupancyGrid, points: Sequence[Point], cache: FieldCache) -> bool:
    """Whether the points are free and in one 4-connected free region of the grid: the
    region a field's march from any of them reaches, so a path joins every two of them."""
    labels = regions(grid, cache)
    rows, cols = grid.cells_of(np.asarray(points, dtype=float).reshape(-1, 2))
    ny, nx = grid.shape
    if not len(rows) or not ((rows >= 0) & (rows < ny) & (cols >= 0) & (cols < nx)).all():
        return False
    found = labels[rows, cols]
    return bool(found[0] != 0 and (found == found[0]).all())


class LazyPaths(Mapping):
    """Agents' paths, descended only when asked for: a planner that predicts other groups'
    plans needs few of them, and a path costs more than the assignment it follows from."""

    def __init__(self, grid: OccupancyGrid, legs: dict[int, tuple[Point, Point, np.ndarray]]) -> None:
        self._grid, self._legs, self._done = grid, legs, {}

    def __getitem__(self, agent: int) -> tuple[Point, ...]:
        if agent not in self._done:
            start, goal, field_ = self._legs[agent]  # KeyError for an agent without a goal
            # a finite cost (the assignment checked it) guarantees a path
            self._done[agent] = tuple(plan_path(field_, self._grid, start, goal) or (start, goal))
        return self._done[agent]

    def __iter__(self):
        return iter(self._legs)

    def __len__(self) -> int:
        return len(self._legs)
