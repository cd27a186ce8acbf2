"""Search: the paper's baseline (Sect. 5.2). The group closest to the base that is not
trapped searches; every other group waits where it is. The searchers move as one pack
toward the nearest missing agent's last known position (the member nearest to it leads,
the others take the same way, so they stay within range of each other); whoever they meet
joins them, and the next target is chosen by proximity again. An agent not found where it
was last known is dropped from the search. Once nobody is missing, the chain comes from
Alg. 1 as in every other strategy. The group base (leader, whole-team plans kept as the
baseline keeps them, the trapped routine, the conclusion) is the one Pred stands on.
"""

from __future__ import annotations

import math

from agent.fields import value_at
from agent.strategies.group_strategy import GroupStrategy
from agent.strategies.legs import Leg, stay
from protocol.comms import comm_graph, components
from protocol.messages import GroupPlan

PATIENCE = 30.0  # s a group waits to be found before it goes searching itself


class SearchStrategy(GroupStrategy):
    def __init__(self, brain) -> None:
        super().__init__(brain)
        self._waiting: tuple[frozenset, float] | None = None
        self.reunited = False  # once everybody was found, the team only forms its chain

    def chain_for_all(self, group: set[int]) -> GroupPlan:
        """Alg. 1 with every agent where it was last known: no predictions, no interception."""
        b = self.brain
        m, node = b.mission, b.node
        everyone = {a: node.position(a) for a in range(m.n_agents) if not self.view.lost(a, group)}
        plan = self.chain_or_optimistic(everyone)
        if not plan.ok:
            return self.whole_team_plan(group)
        routes = {a: stay(plan.goal_of(a) if a in plan.assignment else node.position(a)) for a in group}
        return self.told(routes, plan)

    def compute(self, group: set[int]) -> GroupPlan:
        b = self.brain
        m, node = b.mission, b.node
        grid = b.belief.grid
        search_grid = self.optimistic(grid)
        missing = [j for j in range(m.n_agents) if j not in group and not self.view.lost(j, group)]
        self.reunited = self.reunited or not missing
        if self.reunited:
            return self.chain_for_all(group)
        base_field = b.cache.field(search_grid, m.base)
        reachable = [j for j in missing if math.isfinite(value_at(base_field, search_grid, node.position(j)))]
        if not reachable:
            return self.chain_for_all(group)  # nobody left to find: form the chain
        if self.waits(group, missing, base_field, search_grid):
            return self.told({a: stay(node.position(a)) for a in group})
        target = self.nearest(group, reachable, search_grid)
        if target is None:
            return self.chain_for_all(group)
        tx, ty = node.position(target)
        return self.told({a: [Leg(tx, ty, target)] for a in group})

    def waits(self, group: set[int], missing: list[int], base_field, search_grid) -> bool:
        """Another group, by what we know of it, is closer to the base: it searches, we wait
        for it, for PATIENCE s from the last time someone new joined us (a link that flickers
        between the same agents is no news; what we know of the others may be stale)."""
        b = self.brain
        m, node = b.mission, b.node
        mine = min(value_at(base_field, search_grid, node.position(a)) for a in group)
        last = {j: node.position(j) for j in missing}
        if self._waiting is None or not set(group) <= self._waiting[0]:
            met = frozenset(group) | (self._waiting[0] if self._waiting else frozenset())
            self._waiting = (met, b.t)
        patient = b.t - self._waiting[1] < PATIENCE
        for g in components(comm_graph(b.belief.grid, last, m.team.c_range)):
            theirs = min(value_at(base_field, search_grid, last[j]) for j in g)
            if patient and (theirs, min(g)) < (mine, min(group)):
                return True
        return False

    def nearest(self, group: set[int], reachable: list[int], search_grid) -> int | None:
        """The nearest missing agent, by the distance from the nearest member. The fields are
        the targets' (where they were last known changes only with news of them), read where
        the members are and marched only as far as the nearest of them: a replan as the pack
        moves costs no FMM until the pack leaves a band, which then doubles."""
        b = self.brain
        node = b.node
        best = None
        members = [node.position(a) for a in group]
        for j in reachable:
            field = b.cache.reaching(search_grid, node.position(j), members)
            d = min(value_at(field, search_grid, p) for p in members)
            if math.isfinite(d) and (best is None or d < best[0]):
                best = (d, j)
        return None if best is None else best[1]
