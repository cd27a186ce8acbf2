"""Whole-team plans: plans made with every agent together, kept while they stand.

An extension of the paper (whose groups replan at every split): a plan made with the whole
team together holds while nothing new is known. A link that breaks on the way to the chain
is no reason to start predicting again, and news that leaves the chain standing (a door seen
open, a shorter way) no reason to plan another: the others, who do not know it, keep to the
plan, and so the chain forms. This is the keeping both group strategies share; Pred tends
its plans further (see agent.strategies.pred.tending).
"""

from __future__ import annotations

from itertools import pairwise
from typing import TYPE_CHECKING

from agent.memo import Memo
from protocol.geometry import distance, line_of_sight
from protocol.grid import OccupancyGrid
from protocol.messages import GroupPlan

if TYPE_CHECKING:
    from agent.strategies.group_strategy import GroupStrategy

GOAL_MATCH = 1.0  # goals closer than this (m) are the same goal
STALL = 15.0  # s at a goal with the chain's neighbours missing before the plan is given up
REPLAN_EVERY = 25  # ticks: predictions move with time even when information does not


def plan_id(plan: GroupPlan) -> tuple:
    """What makes two whole-team plans the same plan, whoever tells it."""
    return (plan.digest, tuple(plan.order), tuple(sorted((a, tuple(g)) for a, g in plan.goals.items())))


def is_whole(plan: GroupPlan, n_agents: int) -> bool:
    return len(plan.routes) >= n_agents


class TeamPlans:
    def __init__(self, strategy: GroupStrategy) -> None:
        self.strategy = strategy
        self.brain = strategy.brain
        self.abandoned: set[tuple] = set()  # whole-team plans given up
        self._stalled_since: float | None = None
        self._endorsed: GroupPlan | None = None
        self._links: Memo[bool] = Memo(255)  # asked every tick, rarely new

    # -- what differs between keepers ------------------------------------------------------
    def known(self) -> list[GroupPlan | None]:
        """The plans to choose from: the one followed and the newest heard from each leader."""
        return [self.strategy.following, *self.brain.node.plans.values()]

    def relays_found(self, plan: GroupPlan) -> bool:
        """Whether the plan's relays may still be where it needs them (always, here)."""
        return True

    def endorses(self, plan: GroupPlan) -> bool:
        """Whether a leader tells this plan as its own: another's, refreshed."""
        return plan.leader != self.brain.me

    def watchers(self, order: list[int], group: set[int]) -> list[int]:
        """The places in the chain order whose neighbours are watched for a stall: mine."""
        return [i for i, a in enumerate(order) if a in group and a == self.brain.me]

    def heard_from_leader(self, led: GroupPlan) -> None:
        """A member follows its leader's plan (nothing more to do here)."""

    def goal_unreachable(self, plan: GroupPlan) -> None:
        """My goal in this whole-team plan is out of my reach (nothing more to do here)."""

    # -- the keeping -----------------------------------------------------------------------
    def whole(self) -> list[GroupPlan]:
        """The whole-team plans I know of and have not given up, newest first."""
        n = self.brain.mission.n_agents
        whole = [
            p
            for p in self.known()
            if p is not None and p.ok and is_whole(p, n) and plan_id(p) not in self.abandoned
        ]
        return sorted(whole, key=lambda p: (p.k, p.leader), reverse=True)

    def standing(self) -> GroupPlan | None:
        """The newest whole-team plan that still stands: the members of a team that split
        follow one plan."""
        for plan in self.whole():
            if self.holds(plan):
                return plan
        return None

    def holds(self, plan: GroupPlan, grid: OccupancyGrid | None = None) -> bool:
        """Whether the plan's chain still stands on what this agent now believes (or on
        `grid`): its links clear, and none of its relays found silent or lost since."""
        if any(self.brain.node.is_silent(a) for a in plan.order) or not self.relays_found(plan):
            return False
        return self.links_hold([plan.goals[a] for a in plan.order if a in plan.goals], grid)

    def links_hold(self, goals, grid: OccupancyGrid | None = None) -> bool:
        """Whether a chain through these goals (from the base on) stands on my belief (or
        on `grid`): every goal free, every link in range and in sight."""
        b = self.brain
        grid = b.belief.grid if grid is None else grid

        def stands() -> bool:
            c = b.mission.team.c_range
            hops = [b.mission.base, *goals]
            return all(grid.is_free(*p) for p in goals) and all(
                distance(p, q) <= c and line_of_sight(grid, p, q) for p, q in pairwise(hops)
            )

        return self._links.get((grid.digest, *(tuple(p) for p in goals)), stands)

    def endorse(self, plan: GroupPlan) -> GroupPlan:
        """A leader that follows a whole-team plan tells it as its own (same routes, goals and
        information digest), refreshed so that its members keep to it: one told long ago they
        would take for stale, and plan anew."""
        mine = self._endorsed
        if mine is None or plan_id(mine) != plan_id(plan) or self.brain.k - mine.k >= REPLAN_EVERY:
            mine = plan.model_copy(update={"leader": self.brain.me, "k": self.brain.k})
            self._endorsed = mine
        return mine

    def watch_for_stall(self, plan: GroupPlan, group: set[int], status: str) -> None:
        """At my goal in a whole-team plan, with a chain neighbour missing: after STALL s the
        plan is given up, and the group plans anew."""
        b = self.brain
        order = list(plan.order)
        if not is_whole(plan, b.mission.n_agents) or status != "arrived" or b.me not in order:
            self._stalled_since = None
            return
        members = self.watchers(order, group)
        node = b.node
        at_goals = all(distance(node.position(order[i]), plan.goals[order[i]]) < GOAL_MATCH for i in members)
        neighbours = [order[j] for i in members for j in (i - 1, i + 1) if 0 <= j < len(order)]
        if not at_goals or all(n in group for n in neighbours):
            self._stalled_since = None
            return
        if self._stalled_since is None:
            self._stalled_since = b.t
        elif b.t - self._stalled_since > STALL:
            self.abandoned.add(plan_id(plan))
            self._stalled_since = None
