"""Pred's group plan: Alg. 2 (the other groups and their predicted plans), then my group's
chain with the others where their predictions take them, then Alg. 3 (interceptions).

The leader of a group computes it when no whole-team plan stands (see the group base); a
plan that finds no chain on the belief is retried on the optimistic belief, and where even
that fails with the agents we count, my group first looks for the agents whose news it
lacks, then goes to its goals in the chain of the conclusion test.
"""

from __future__ import annotations

import math

from agent.fields import value_at
from agent.paths import Point
from agent.strategies.group_strategy import GroupStrategy
from agent.strategies.legs import Leg
from agent.strategies.pred.handshake import Handshake
from agent.strategies.pred.interception import Interception
from agent.strategies.pred.prediction import Prediction
from agent.strategies.pred.tending import TendedTeamPlans
from protocol.grid import OccupancyGrid
from protocol.messages import GroupPlan


class PredStrategy(GroupStrategy):
    keeper = TendedTeamPlans

    def __init__(self, brain) -> None:
        super().__init__(brain)
        self.cycle_fix = brain.mission.cycle_fix
        self.prediction = Prediction(self)
        self.interception = Interception(self)
        self.meeting = Handshake(self)

    def prepare(self) -> None:
        self.team.deployment()
        super().prepare()

    def handshake(self, group: set[int]) -> Point | None:
        return self.meeting.step(group)

    def compute(self, group: set[int]) -> GroupPlan:
        b = self.brain
        m, node = b.mission, b.node
        grid = b.belief.grid
        view = self.view
        others = [j for j in range(m.n_agents) if j not in group and not view.lost(j, group)]
        pred = self.prediction.predict(group, others, grid)  # Alg. 2 l. 2-7
        self.groups_seen = 1 + pred.groups
        positions = {a: node.position(a) for a in sorted(group)}
        positions.update({j: pred.where[j] for j in others})
        # the others go where their predicted plans send them: my group fills the rest
        pinned = {j: pred.plans[j].goal_of(j) for j in others if pred.plans[j].goal_of(j) is not None}
        plan = self.chain_or_optimistic(positions, pinned)
        if not plan.ok:
            seek = self.seek_unaccounted(group, grid)
            return seek if seek is not None else self.whole_team_plan(group)
        return self.told(self.interception.routes(plan, group, pred, grid), plan)  # Alg. 2 l. 8: Alg. 3

    def seek_unaccounted(self, group: set[int], grid: OccupancyGrid) -> GroupPlan | None:
        """No chain on what we know; before concluding so, find the agents whose news we
        lack (neither with us, nor known trapped, infeasible or lost): they may know more.
        (An extension of the paper.)"""
        b = self.brain
        node = b.node
        opt = self.optimistic(grid)
        done = ("trapped", "infeasible")
        sought = [
            j
            for j in range(b.mission.n_agents)
            if j not in group and node.flags.get(j) not in done and not self.view.lost(j, group)
        ]
        here = b.cache.reaching(opt, b.pose, [node.position(j) for j in sought])  # the nearest is all
        best = None
        for j in sought:
            d = value_at(here, opt, node.position(j))
            if math.isfinite(d) and (best is None or d < best[0]):
                best = (d, j)
        if best is None:
            return None
        x, y = node.position(best[1])
        return self.told({a: [Leg(x, y, best[1])] for a in group})
