"""What Pred and Search share: a group that follows one plan, its leader's.

The group's leader (its lowest id) plans for the group and relays the plan; members follow
the newest plan of their leader, so a group converges on one plan (DESIGN section 6: plans
carry the digest of the information they came from). A whole-team plan that still stands is
kept (see agent.strategies.teamplans); otherwise the leader computes one (`compute`, which
each strategy gives). An agent with no chain, or a spare, looks first whether it can reach
anything at all (the trapped routine, paper Sect. 4.2). The team concludes `infeasible` only
when not even the optimistic belief gives a chain for everyone where last known.
"""

from __future__ import annotations

import math

from agent.chain import ChainPlan
from agent.fields import value_at
from agent.memo import Memo
from agent.strategies.acting import Route, handed_over
from agent.strategies.base import Strategy
from agent.strategies.group import GroupView
from agent.strategies.legs import Leg
from agent.strategies.optimistic import OptimisticBelief
from agent.strategies.teamplans import REPLAN_EVERY, TeamPlans
from agent.trapped import TrappedRoutine
from protocol.grid import OccupancyGrid
from protocol.messages import AgentStatus, GroupPlan

CONCLUDED = ("infeasible", "trapped")  # flags of agents that know there is no chain for them
Decision = tuple[tuple[float, float], AgentStatus]


class GroupStrategy(Strategy):
    keeper = TeamPlans  # how whole-team plans are kept

    def __init__(self, brain) -> None:
        super().__init__(brain)
        self.view = GroupView(brain)
        self.optimistic = OptimisticBelief(brain)
        self.following: GroupPlan | None = None
        self.team = self.keeper(self)
        self.route = Route(self)
        self.trapped = TrappedRoutine(brain)
        self.groups_seen = 1  # groups my information showed at the last planning step
        self._own: tuple[tuple | None, int, GroupPlan | None] = (None, -(10**9), None)  # key, tick, plan
        self._no_chain: Memo[bool] = Memo(0)
        self._witness: tuple | None = None  # the goals of the chain the last test found

    def prepare(self) -> None:
        """The chain on the prior, everyone at the start: the first conclusion test's witness
        (the optimistic belief of tick 0 mostly keeps it standing)."""
        m = self.brain.mission
        self._witness = self.feasible_chain(dict(enumerate(m.start)), m.prior)

    @property
    def legs(self) -> list[Leg]:
        return self.route.legs

    def compute(self, group: set[int]) -> GroupPlan:
        """The leader's plan for its group when no whole-team plan stands."""
        raise NotImplementedError

    def handshake(self, group: set[int]) -> tuple[float, float] | None:
        """Where to stay with an agent just met, before anything else (nowhere, here)."""
        return None

    # -- a tick ----------------------------------------------------------------------------
    def decide(self) -> Decision:
        group = self.view.members()
        self.view.look_for_silent(group)
        if self.no_chain():
            return self.conclude(group)
        wp = self.handshake(group)
        if wp is not None:
            return wp, "active"
        plan = self.plan_to_follow(group)
        if plan is not self.following:
            self.following = plan
            self.route.take([Leg(*leg) for leg in plan.routes.get(self.brain.me, [])])
        return self.act(plan, group)

    def plan_to_follow(self, group: set[int]) -> GroupPlan:
        """The leader decides for its group: a member follows what the leader tells, so a
        group never follows two plans (one member a whole-team plan, another its own)."""
        b = self.brain
        leader = min(group)
        if leader != b.me:
            heard = b.node.plans.get(leader)
            if heard is not None and b.me in heard.routes and b.k - heard.k <= 2 * REPLAN_EVERY:
                self.team.heard_from_leader(heard)
                return heard
        plan = self.team.standing()
        if plan is not None:
            return self.team.endorse(plan) if leader == b.me and self.team.endorses(plan) else plan
        return self.plan_for(group)

    def plan_for(self, group: set[int]) -> GroupPlan:
        """My group's own plan, made again on news (information, group, misses, flags) and
        every REPLAN_EVERY ticks."""
        b = self.brain
        node = b.node
        key = (
            b.belief.digest,
            frozenset(group),
            tuple(sorted(node.missed.items())),
            tuple(sorted(node.flags.items())),
        )
        old_key, made, plan = self._own
        if plan is None or key != old_key or b.k - made >= REPLAN_EVERY:
            plan = self.compute(group)
            self._own = (key, b.k, plan)
        return plan

    def act(self, plan: GroupPlan, group: set[int]) -> Decision:
        b = self.brain
        if not plan.ok or b.me not in plan.goals:
            # no chain, or a spare: see whether there is anything to reach at all
            wp, status = self.trapped.step(self.optimistic(b.belief.grid))
            if status == "trapped":
                return b.pose, "trapped"
            if status == "touring":
                return wp, "active"
            if not plan.ok:
                return b.pose, "active"  # no chain with whom we know of; not a conclusion
        wp, status = self.route.follow(group)
        self.team.watch_for_stall(plan, group, status)
        return wp, status

    def plan_to_tell(self) -> GroupPlan | None:
        return self.following

    def mode(self, status: AgentStatus) -> str:
        if status != "active":
            return status
        if self.legs and self.legs[0].intercepts:
            return f"intercept {self.legs[0].target}"
        return "to goal" if self.legs else super().mode(status)

    # -- the conclusion --------------------------------------------------------------------
    def no_chain(self) -> bool:
        """The conclusion: no chain for the whole team, every agent where it was last known,
        even on the optimistic belief (unseen cells can only be worse than the optimistic
        belief shows them, so news is taken to bring no chain back). "No chain" is the
        planner's: Alg. 1, the routes through doors, then the search for the fewest robots
        (agent.existence), which is complete at the grid's resolution, so a chain of whole
        cells on that map is never missed."""
        grid, positions = self.conclusion_inputs()
        key = (grid.digest, tuple(sorted(positions.items())))
        return self._no_chain.get(key, lambda: self._no_chain_on(grid, positions))

    def _no_chain_on(self, grid: OccupancyGrid, positions: dict) -> bool:
        """The test, on the chain last found: a belief that changed away from it (cells seen
        elsewhere, the agents moved) keeps it, and it is not looked for again."""
        self._witness = self.feasible_chain(positions, grid, self._witness)
        return self._witness is None

    def conclusion_inputs(self) -> tuple[OccupancyGrid, dict]:
        b = self.brain
        node = b.node
        # an agent found silent since its last news has lost its radio: it is not counted on
        positions = {a: node.position(a) for a in range(b.mission.n_agents) if not node.is_silent(a)}
        return self.optimistic(b.belief.grid), positions

    def conclude(self, group: set[int]) -> Decision:
        """No chain can be formed: say so, and carry the news (and the information behind it)
        to the agents not known to have concluded, nearest first, each where it was last
        known; one not found there is looked for again only when there is news of it. One in
        my group is visited too until it is known to hold my records: a group joined for a
        tick at the edge of a link carries none of them (a packet's records are chosen for the
        neighbours heard the tick before), and an agent that turned back there would return,
        and turn back, for as long as the trial lasts."""
        b = self.brain
        node = b.node
        self.following = None
        opt = self.optimistic(b.belief.grid)
        wp, status = self.trapped.step(opt)  # shut in: look for an access first (paper Sect. 4.2)
        if status == "touring":
            return wp, "active"
        if status == "trapped":
            return b.pose, "trapped"
        best = None
        for j in range(b.mission.n_agents):
            if j == b.me or node.flags.get(j) in CONCLUDED or node.missed_since_news(j):
                continue
            if j in group and handed_over(b, j, slack=0.0):
                continue
            d = value_at(b.cache.reaching(opt, node.position(j), [b.pose]), opt, b.pose)
            if math.isfinite(d) and (best is None or (d, j) < best):
                best = (d, j)
        if best is None:
            self.route.take([])
            return b.pose, "infeasible"
        self.route.take([Leg(*node.position(best[1]), best[1])])
        wp, _ = self.route.follow(group)
        return wp, "infeasible"

    # -- plans -----------------------------------------------------------------------------
    def chain_or_optimistic(self, positions, pinned=None) -> ChainPlan:
        """Alg. 1 on the belief; where that finds no chain, on the optimistic belief; then the
        fewest-robot chain on each (`first_chain`). The goals of the plan my group follows
        are kept where they still fit (`prefer`)."""
        f = self.following
        prefer = {a: tuple(g) for a, g in f.goals.items()} if f is not None and f.ok else None
        grid = self.brain.belief.grid
        return self.first_chain(positions, grid, lambda: self.optimistic(grid), prefer, pinned)

    def whole_team_plan(self, group: set[int]) -> GroupPlan:
        """The chain of the conclusion test (everyone where last known, optimistic belief),
        for when the agents we count cannot form one: it exists, or we would have concluded,
        so my group goes to its goals in it, and looks at what it has not seen on the way."""
        b = self.brain
        grid, positions = self.conclusion_inputs()
        plan = self.chain_plan(positions, grid)
        if not plan.ok:
            return GroupPlan(leader=b.me, k=b.k, digest=b.belief.digest, ok=False, reason=plan.reason)
        node = b.node
        return self.told({a: [Leg(*(plan.goal_of(a) or node.position(a)))] for a in group}, plan)

    def told(self, routes: dict[int, list[Leg]], plan: ChainPlan | None = None) -> GroupPlan:
        """My group's plan as it is told: the routes, and the chain's goals and order if any."""
        b = self.brain
        chain = {}
        if plan is not None:
            chain = {"goals": {a: plan.goal_of(a) for a in plan.assignment}, "order": plan.order}
        return GroupPlan(leader=b.me, k=b.k, digest=b.belief.digest, ok=True, routes=routes, **chain)
