"""Alg. 2, l. 2-7: the other groups, the information each is predicted to hold, and the
plan each is predicted to follow, all from my own information."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from agent.chain import ChainPlan, LazyPaths
from agent.memo import Memo
from agent.paths import Point, point_at
from agent.strategies.teamplans import plan_id
from protocol.comms import comm_graph, components
from protocol.geometry import polyline_length
from protocol.grid import OccupancyGrid
from protocol.lidar import ScanCache
from protocol.messages import GroupPlan


@dataclass
class Predictions:
    """For every agent j of another group: its group's predicted plan, where it is by now,
    how far its predicted path takes it, when it should be in place, and its group's leader."""

    plans: dict[int, ChainPlan] = field(default_factory=dict)
    where: dict[int, Point] = field(default_factory=dict)
    travel: dict[int, float] = field(default_factory=dict)
    due: dict[int, float] = field(default_factory=dict)
    leader_of: dict[int, int] = field(default_factory=dict)
    groups: int = 0


class Prediction:
    def __init__(self, strategy) -> None:
        self.strategy = strategy
        self.brain = b = strategy.brain
        team = b.mission.team
        self._scans = ScanCache(team.lidar_beams, team.v_range, capacity=max(64, 4 * b.mission.n_agents))
        self._information: Memo[tuple[OccupancyGrid, dict]] = Memo(16)
        self._plans: Memo[ChainPlan] = Memo(16)

    def predict(self, group: set[int], others: list[int], grid: OccupancyGrid) -> Predictions:
        """The others grouped by their last known positions on my map (Alg. 2 l. 2), each
        group's plan (l. 4-7), and each agent moved along its predicted path for the time
        since its news; an agent missed on its way is predicted at the path's end."""
        b = self.brain
        node, v = b.node, b.mission.team.speed
        last = {j: node.position(j) for j in others}
        parts = components(comm_graph(grid, last, b.mission.team.c_range)) if last else []
        out = Predictions(groups=len(parts))
        for g in parts:
            plan = self.predicted_plan(g, group, grid)
            for j in g:
                out.leader_of[j] = min(g)
                out.plans[j] = plan
                path = list(plan.paths.get(j) or [last[j]])
                out.travel[j] = polyline_length(path)
                out.due[j] = node.poses[j].t + out.travel[j] / v  # when it should be in place
                elapsed = b.t - node.poses[j].t
                out.where[j] = path[-1] if node.missed_since_news(j) else point_at(path, v * elapsed)
        return out

    def predicted_plan(self, g: list[int], group: set[int], grid: OccupancyGrid) -> ChainPlan:
        """Group g's plan by Alg. 1 on its predicted information (Alg. 2 l. 6), or the
        whole-team plan it keeps to; where neither gives a chain, Alg. 1 on its optimistic
        information, as my group would plan. Made once per news of g (an extension of the
        paper): g planned with what it knew when we parted, not with where my group has gone
        since. Re-made as my group moves, the prediction (and the interception point taken
        from it) would move with us, and a lone interceptor would turn back and forth forever."""
        b = self.brain
        node = b.node
        info, stamps = self.predicted_information(g, grid)
        view = self.strategy.view
        counted = frozenset(a for a in range(b.mission.n_agents) if not view.lost(a, group))
        whole = self.strategy.team.whole()
        key = (info.digest, tuple(g), tuple(node.poses[j] for j in g), counted, tuple(map(plan_id, whole)))

        def make() -> ChainPlan:
            positions = {a: node.position(a) for a in sorted(counted)}
            # as my group would: where Alg. 1 has no chain, go and look at the doors it has not seen
            return self.kept_plan(whole, positions, info) or self.strategy.first_chain(
                positions, info, lambda: self.strategy.optimistic(info, stamps)
            )

        return self._plans.get(key, make)

    def predicted_information(self, g: list[int], grid: OccupancyGrid) -> tuple[OccupancyGrid, dict]:
        """I_i^k (Alg. 2 l. 5): what group g is known to hold, plus what it would see from
        where it was, with cell states from my belief; and the records it is made of."""
        b = self.brain
        node = b.node
        key = (b.belief.digest, tuple(g), tuple(node.poses[j] for j in g))
        return self._information.get(key, lambda: self._information_of(g, grid))

    def _information_of(self, g: list[int], grid: OccupancyGrid) -> tuple[OccupancyGrid, dict]:
        b = self.brain
        node = b.node
        held: dict[int, float] = {}
        for j in g:
            for o, t in node.held.get(j, {}).items():
                held[o] = max(held.get(o, -1.0), t)
        seen = np.zeros(grid.shape, dtype=bool)
        m = b.mission
        for j in g:
            seen.flat[self._scans.seen(grid, *node.position(j))] = True
        occ = m.prior.occupied.copy()
        stamps = {}
        for (r, c), st in b.belief.stamps.items():
            if st.t <= held.get(st.observer, -1.0) or seen[r, c]:
                occ[r, c] = st.occupied
                stamps[(r, c)] = st
        return m.prior.with_occupied(occ), stamps

    def kept_plan(self, whole: list[GroupPlan], positions, info: OccupancyGrid) -> ChainPlan | None:
        """The whole-team plan a group that knows `info` keeps to, as Alg. 1 would give it
        from where the agents are."""
        cache = self.brain.cache
        for plan in whole:
            if any(a not in positions for a in plan.order) or not self.strategy.team.holds(plan, info):
                continue
            goals = tuple(tuple(plan.goals[a]) for a in plan.order)
            fields = cache.fields(info, goals)
            legs = {a: (positions[a], goals[i], fields[i]) for i, a in enumerate(plan.order)}
            assignment = {a: i for i, a in enumerate(plan.order)}
            return ChainPlan(True, None, (), goals, assignment, LazyPaths(info, legs))
        return None
