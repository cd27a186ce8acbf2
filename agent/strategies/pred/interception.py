"""Alg. 3: who of my group first meets an agent of another group, and where; the spares
that go to look for a relay long overdue; the paper's cycle fix."""

from __future__ import annotations

import math

from agent.chain import ChainPlan
from agent.fields import value_at
from agent.paths import point_at
from agent.strategies.acting import handed_over, has_news_for
from agent.strategies.legs import Leg
from agent.strategies.pred.prediction import Predictions
from agent.strategies.teamplans import GOAL_MATCH
from protocol.comms import BASE, comm_graph, hop_path
from protocol.geometry import distance, polyline_length
from protocol.grid import OccupancyGrid

OVERDUE_SLACK = 10.0  # s after its predicted arrival an expected agent is looked for
EARLY_INTERCEPT = True  # meet a target on its way (paper); False: where its path ends


class Interception:
    def __init__(self, strategy) -> None:
        self.strategy = strategy
        self.brain = strategy.brain
        self.early = EARLY_INTERCEPT

    def routes(self, plan: ChainPlan, group: set[int], pred: Predictions, grid: OccupancyGrid) -> dict:
        """Alg. 3 for the members of my group, in chain order (l. 1): each first intercepts
        its parent (l. 2-6) and its child (l. 7-11) where they are in another group that
        heads for another goal, then goes to its own goal (l. 12). Spares stay, or look for
        a relay long overdue."""
        meet = self.plans_meet(plan, group, pred)
        # interceptions my group is on: one is seen through (see the legs below)
        f = self.strategy.following
        on = {(a, leg[2]) for a, legs in (f.routes.items() if f else ()) for leg in legs if leg[2] >= 0}
        order = plan.order
        routes: dict[int, list[Leg]] = {}
        for idx, a in enumerate(order):
            if a not in group:
                continue
            neighbours = (
                order[idx - 1] if idx > 0 else None,
                order[idx + 1] if idx + 1 < len(order) else None,
            )
            legs = [
                self.intercept(a, nb, pred.plans[nb], grid)
                for nb in neighbours
                if self.goes(a, nb, plan, group, pred, meet, on)
            ]
            routes[a] = [*legs, Leg(*plan.goal_of(a))]
        self.one_interceptor_each(routes, on)
        self.send_spares(routes, plan, group, pred.plans, pred.due, grid)
        return routes

    def goes(
        self, a: int, nb: int | None, plan: ChainPlan, group: set[int], pred: Predictions, meet: bool, on
    ) -> bool:
        """Whether member a first intercepts its chain neighbour nb (Alg. 3 l. 2-3 and 7-8)."""
        b = self.brain
        t = b.t
        if (
            nb is None
            or nb in group
            or nb not in pred.plans
            or self.strategy.view.lost(nb, group, pred.travel[nb])
        ):
            return False
        if (
            self.strategy.cycle_fix
            and self.cycling(nb, pred.leader_of, group)
            and t <= pred.due[nb] + 3 * OVERDUE_SLACK
        ):
            return False  # that group intercepts us: our chain stays fixed for it to come to
        theirs = pred.plans[nb].goal_of(nb)
        ours = plan.goal_of(nb)
        differ = theirs is None or ours is None or distance(theirs, ours) > GOAL_MATCH  # l. 3
        late = t > pred.due[nb] + OVERDUE_SLACK
        # overdue (an extension): it should be where my goal's link would reach it, and I am there
        overdue = late and distance(b.node.position(a), plan.goal_of(a)) < GOAL_MATCH
        # one decided is seen through until the news is delivered (an extension): decided
        # afresh at every replan, the reasons (the time, where the agent is, who is in my
        # group as it leaves) change on the way and send it back and forth between two plans
        # (an overdue one goes on until the target is met or missed: it is looked for)
        going = (a, nb) in on and (late or not handed_over(b, nb))
        # the goals differ, but no visit is needed where the chain forms all the same or the
        # neighbour already holds everything I could tell it (extensions)
        return (differ and not meet and has_news_for(b, nb)) or going or overdue

    def intercept(self, a: int, nb: int, theirs: ChainPlan, grid: OccupancyGrid) -> Leg:
        """Alg. 3 l. 4: the earliest point of nb's predicted path that agent a reaches in
        time, else its end (the paper's fallback: nb will be at the end of its path)."""
        b = self.brain
        node, v = b.node, b.mission.team.speed
        path = list(theirs.paths.get(nb) or [node.position(nb)])
        end = path[-1]
        if node.missed_since_news(nb) or not self.early:
            return Leg(end[0], end[1], nb)
        t_nb, length = node.poses[nb].t, polyline_length(path)
        # a point farther from me than this cannot be reached in time, wherever it is on the path
        farthest = v * (t_nb - b.t) + length
        if farthest < 0:
            return Leg(end[0], end[1], nb)
        mine = b.cache.field(grid, node.position(a), within=farthest)
        steps = max(1, int(math.ceil(length)))
        for i in range(steps + 1):
            s = length * i / steps
            q = point_at(path, s)
            reach = value_at(mine, grid, q)
            if math.isfinite(reach) and b.t + reach / v <= t_nb + s / v:
                return Leg(q[0], q[1], nb)
        return Leg(end[0], end[1], nb)

    def one_interceptor_each(self, routes: dict[int, list[Leg]], on=frozenset()) -> None:
        """A target between two members of my group in the chain order is the parent of one
        and the child of the other: only one of them goes to meet it (the other goes to its
        goal), as two who carry the same news need not both cross the building. One already
        on the way (`on`: (member, target) pairs of the plan followed) goes on; else the
        nearer goes. Choosing afresh, a member that left alone to meet the target would be
        sent back whenever it comes in range of the other, who goes only while they are one
        group: the two would take turns for ever. (An extension of Alg. 3.)"""
        node = self.brain.node
        by_target: dict[int, list[tuple[bool, float, int]]] = {}
        for a, legs in routes.items():
            for x, y, j in legs:
                if j >= 0:
                    near = distance(node.position(a), (x, y))
                    by_target.setdefault(j, []).append(((a, j) not in on, near, a))
        for j, who in by_target.items():
            for *_, a in sorted(who)[1:]:
                routes[a] = [leg for leg in routes[a] if leg[2] != j]

    def send_spares(self, routes, plan: ChainPlan, group: set[int], predicted, due, grid) -> None:
        """A spare stays where it is; but an agent of the chain in another group long overdue
        at its goal (OVERDUE_SLACK s past the time its predicted path takes) is looked for by
        the spare nearest to it: the chain has not formed, so some prediction is wrong, and the
        relays of my group cannot leave their goals to find out which. With spares only, two
        groups that each count on the other to fill a relay point wait for ever. (An extension
        of Alg. 3, whose spares take no part.)"""
        b = self.brain
        node = b.node
        spares = [a for a in sorted(group) if a not in routes]
        overdue = [j for j in plan.order if j in due and b.t > due[j] + OVERDUE_SLACK]  # others only
        for j in overdue:
            if not spares:
                break
            end = (predicted[j].paths.get(j) or [node.position(j)])[-1]
            here = b.cache.reaching(grid, end, [node.position(s) for s in spares])
            d, a = min((value_at(here, grid, node.position(s)), s) for s in spares)
            if not math.isfinite(d):
                continue
            spares.remove(a)
            routes[a] = [self.intercept(a, j, predicted[j], grid), Leg(*node.position(a))]
        for a in spares:
            routes[a] = [Leg(*node.position(a))]  # stays where it is

    def plans_meet(self, plan: ChainPlan, group: set[int], pred: Predictions) -> bool:
        """Whether my group going to its goals and every other group to the goals of its
        predicted plan forms a chain from the base to the goal. Goals come out of an
        assignment that depends on where the agents are, so two groups with the same
        information may give one relay point to different agents; that is no reason to
        intercept anyone: the chain forms all the same (an extension of Alg. 3 l. 3). On the
        optimistic belief, as the plans are: the doors nobody has looked at are gone to."""
        m = self.brain.mission
        final = {a: plan.goal_of(a) for a in group if plan.goal_of(a) is not None}
        for j, theirs in pred.plans.items():
            final[j] = theirs.goal_of(j) or pred.where[j]
        final[BASE] = m.base
        adj = comm_graph(self.strategy.optimistic(self.brain.belief.grid), final, m.team.c_range)
        at_goal = [a for a, p in final.items() if a != BASE and distance(p, m.goal) <= m.team.goal_tolerance]
        return any(hop_path(adj, BASE, a) is not None for a in at_goal)

    def cycling(self, nb: int, leader_of: dict[int, int], group: set[int]) -> bool:
        """The paper's cycle fix (end of Sect. 5), on a cycle detected: one of nb's group was
        missed where we went to meet it (it was on its way to meet us, most likely), and of
        the two groups only the one whose leader has the smaller id goes on intercepting;
        the other keeps its chain and is come to. Before any miss both go: the group that
        sees a difference may be the only one that knows of it."""
        node = self.brain.node
        if leader_of[nb] >= min(group):
            return False
        mates = [j for j, lead in leader_of.items() if lead == leader_of[nb]]
        return any(node.missed_since_news(j) for j in mates)
