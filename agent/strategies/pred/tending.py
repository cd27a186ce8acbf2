"""How Pred keeps whole-team plans, beyond the keeping it shares with Search.

The first whole-team plan is the deployment plan every agent knows from the start, so news
that breaks no link of its chain sends nobody to tell the others. A plan is given up by a
member when its leader gave it up, when one of its relays was looked for and not found, when
my goal in it is out of my reach, and when any member of my group (not only I) waits at its
goal with a chain neighbour missing.
"""

from __future__ import annotations

from agent.strategies.legs import Leg
from agent.strategies.teamplans import TeamPlans, is_whole, plan_id
from protocol.messages import GroupPlan


class TendedTeamPlans(TeamPlans):
    def __init__(self, strategy) -> None:
        super().__init__(strategy)
        self._deployment: GroupPlan | None | bool = None  # not made yet, or False: no chain on the prior

    def deployment(self) -> GroupPlan | None:
        """Alg. 1 on the prior map with everyone where it started (the deployment the team
        was caught in): the plan made with the whole team together last, so it holds like one."""
        if self._deployment is None:
            m = self.brain.mission
            chain = self.strategy.chain_plan(dict(enumerate(m.start)), m.prior)
            self._deployment = chain.ok and GroupPlan(
                leader=0,
                k=0,
                digest=m.prior.digest,
                ok=True,
                routes={a: [Leg(*(chain.goal_of(a) or m.start[a]))] for a in range(m.n_agents)},
                goals={a: chain.goal_of(a) for a in chain.assignment},
                order=chain.order,
            )
        return self._deployment or None

    def known(self) -> list[GroupPlan | None]:
        return [*super().known(), self.deployment()]

    def relays_found(self, plan: GroupPlan) -> bool:
        """None of its relays was looked for where it had to be, and not found."""
        view, me = self.strategy.view, self.brain.me
        return not any(view.lost(a, {me}) for a in plan.order)

    def endorses(self, plan: GroupPlan) -> bool:
        """Its own too: a plan of some time ago, refreshed, keeps its members to it."""
        return True

    def watchers(self, order: list[int], group: set[int]) -> list[int]:
        """The group's places, not only mine: the leader decides for the group, and its own
        neighbours may be with it while a member's is missing."""
        return [i for i, a in enumerate(order) if a in group]

    def heard_from_leader(self, led: GroupPlan) -> None:
        """My leader plans otherwise than the whole-team plans told before its plan: it gave
        them up, and so do I. A member that kept one would take it up again as soon as it is
        alone, go where it sends it, out of its group, and back."""
        n = self.brain.mission.n_agents
        if is_whole(led, n):
            return
        for p in self.brain.node.plans.values():
            if is_whole(p, n) and p.k <= led.k:
                self.abandoned.add(plan_id(p))

    def goal_unreachable(self, plan: GroupPlan) -> None:
        """Shut in since it was made, or from the start in the deployment: the plan is not mine."""
        self.abandoned.add(plan_id(plan))
