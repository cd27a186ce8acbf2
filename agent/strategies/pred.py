"""Pred: the paper's prediction-based planner (Alg. 2 and Alg. 3).

The group's leader (its lowest id) plans for the group and relays the plan; members follow
the newest plan of their leader, so a group converges on one plan. A plan made with the
whole team together holds while it stands on what the agent knows, and the first is the
deployment plan every agent knows from the start (Alg. 1 on the prior map, everyone where it
started): news that breaks no link of its chain (a door seen open, a shorter way) sends
nobody to tell the others, who keep to it too. Otherwise a plan is computed:

1. groups from own information: my group is whoever I heard of within a few ticks; the
   others are grouped by their last known positions (range and line of sight on my map);
2. for every other group, its predicted information (the records it is known to hold, plus
   what it would see from where it was, with cell states from my belief) and its
   predicted plan (Alg. 2, l. 4-7): the whole-team plan it keeps to if that stands on its
   predicted information, else Alg. 1 on it;
3. my group's plan by Alg. 1 on my information, with the others where their predicted
   plans have taken them by now; then, in chain order, a member whose parent or child is
   in another group that (by prediction) heads for a different goal first intercepts it
   to hand over the information (Alg. 3).

A member that reaches an interception point and does not find its target says so (`missed`);
the target is then predicted at the end of its path, and once missed there it counts as
lost and the chain is planned without it. A relay of another group long overdue at its goal is
looked for by a spare of my group (a wrong prediction: somebody must go and see). A plan that
fails on the belief is retried on the optimistic belief (unverified doors of the building plan
open): the team goes to look, and concludes `infeasible` only when even that fails. An agent
that can reach nothing tours its region (see `agent.trapped`) and reports itself trapped.
"""

from __future__ import annotations

import math
from collections import deque
from itertools import pairwise

import numpy as np

from agent.chain import ChainPlan, LazyPaths
from agent.fields import value_at
from agent.motion import PathFollower
from agent.paths import Point, plan_path, point_at
from agent.strategies.base import Strategy
from agent.trapped import TrappedRoutine
from protocol.comms import BASE, comm_graph, components, hop_path
from protocol.geometry import distance, line_of_sight, polyline_length
from protocol.grid import OccupancyGrid
from protocol.lidar import ScanCache
from protocol.messages import GroupPlan

CONCLUDED = ("infeasible", "trapped")  # flags of agents that know there is no chain for them
GOAL_MATCH = 1.0  # goals closer than this (m) are the same goal
OVERDUE_SLACK = 10.0  # s after its predicted arrival an expected agent is looked for
EARLY_INTERCEPT = True  # meet a target on its way (paper); False: where its path ends
STALL = 15.0  # s at a goal with the chain's neighbours missing before the plan is given up
REPLAN_EVERY = 25  # ticks: predictions move with time even when information does not
HANDOVER_SLACK = 2.0  # s: records this recent need not have reached an intercepted agent
GROUP_MEMORY = 10  # ticks an agent stays in my group after its last link to me
SILENT = 2.5  # s without news, just past GROUP_MEMORY, before an agent that should be heard is missed
HANDSHAKE = 5.0  # s an interceptor stays with the target it met until they hold the same records
HANDSHAKE_GAP = 5.0  # m: close enough to a target met; nearer, the interceptor waits where it is
Leg = tuple[float, float, int]


def plan_id(plan: GroupPlan) -> tuple:
    """What makes two whole-team plans the same plan, whoever tells it."""
    return (plan.digest, tuple(plan.order), tuple(sorted((a, tuple(g)) for a, g in plan.goals.items())))


class PredStrategy(Strategy):
    handshakes = True  # an interceptor stays with the target it met (see handshake)
    keeps_deployment = True  # the plan the team was deployed on holds until news breaks it
    # whole-team plans tended as Pred needs them: a member gives up the ones its leader gave up
    # (superseded), a leader refreshes its own (endorse), one I cannot reach is given up
    tends_team_plans = True

    def __init__(self, brain) -> None:
        super().__init__(brain)
        self.own_plan: GroupPlan | None = None
        self.own_key: tuple | None = None
        self.own_k = -(10**9)
        self.following: GroupPlan | None = None
        self.legs: list[Leg] = []
        self.leg_follower: PathFollower | None = None
        self.leg_key: tuple | None = None
        self.leg_grid: OccupancyGrid = brain.belief.grid
        self.trapped = TrappedRoutine(brain)
        self._info_cache: dict[tuple, OccupancyGrid] = {}
        team = brain.mission.team
        self._scans = ScanCache(team.lidar_beams, team.v_range, capacity=max(64, 4 * brain.mission.n_agents))
        self._predicted: dict[tuple, ChainPlan] = {}
        self.cycle_fix = brain.mission.cycle_fix
        self.early_intercept = EARLY_INTERCEPT
        self.abandoned: set[tuple] = set()  # whole-team plans given up as stalled
        self._stalled_since: float | None = None
        self._endorsed: GroupPlan | None = None
        self._optimistic: dict[tuple, OccupancyGrid] = {}  # by grid, and the records behind it
        self._doors: tuple | None = None  # see _door_index
        self._no_chain: tuple[tuple, bool] | None = None  # inputs of the conclusion test, and its answer
        self._links: dict[tuple, bool] = {}  # links_hold by map and goals: asked every tick, rarely new
        self._links_seen: deque[tuple[int, frozenset[int]]] = deque()
        self._group: tuple[int, set[int]] = (-1, set())
        self._handshake: tuple[int, float] = (-1, 0.0)  # interception target met, and until when
        self._handshaken: Leg | None = None  # the interception leg whose handshake is over
        self.groups_seen = 1  # groups my information showed at the last planning step
        self._deployment: GroupPlan | None | bool = None  # not made yet, or False: no chain on the prior

    # -- the group ----------------------------------------------------------------------
    def group(self) -> set[int]:
        """Whoever I was connected to during the last GROUP_MEMORY ticks. An agent at the edge
        of a link (a door jamb, the range limit) drops in and out of it tick by tick; a group
        that followed it would replan every tick between two plans that move the agent back
        and forth across that edge, forever. With a memory the group changes only once."""
        b = self.brain
        if self._group[0] != b.k:
            seen = self._links_seen
            seen.append((b.k, frozenset(b.node.connected(b.t, b.mission.dt) | {b.me})))
            while seen[0][0] <= b.k - GROUP_MEMORY:
                seen.popleft()
            self._group = (b.k, set().union(*(g for _, g in seen)))
        return set(self._group[1])

    def look_for_silent(self, group: set[int]) -> None:
        """An agent that left my group SILENT s ago, and could not have got out of my hearing
        since (wherever it went at full speed from its last known place, I would see it in
        range), has lost its radio: it counts missed, as at an interception point. A robot
        whose process died stays where it stopped, silent; without this the team would count
        on it as a relay, or wait for it, forever. One that is heard again is back."""
        b = self.brain
        node, c, v = b.node, b.mission.team.c_range, b.mission.team.speed
        grid = b.belief.grid
        for j in range(b.mission.n_agents):
            x, y, tj = node.poses[j]
            silent = b.t - tj
            if j in group or silent < SILENT or node.missed.get(j, -1.0) > tj:
                continue
            r = v * silent  # how far it may have gone
            if distance(b.pose, (x, y)) + r > c:
                continue
            around = [
                (x + r * math.cos(a), y + r * math.sin(a))
                for a in np.linspace(0, 2 * math.pi, 8, endpoint=False)
            ]
            if all(line_of_sight(grid, b.pose, q) for q in [(x, y), *around]):
                node.missed[j] = node.silent[j] = b.t

    def lost(self, j: int, group: set[int], travel: float = 0.0) -> bool:
        """Trapped, or looked for at the end of its predicted path and not found there: no
        more interceptions of it until there is news of it."""
        node = self.brain.node
        if j in group:
            return False
        if node.flags.get(j) == "trapped":
            return True
        return node.missed.get(j, -1.0) > node.poses[j][2] + travel / self.brain.mission.team.speed

    # -- decide -------------------------------------------------------------------------
    def decide(self):
        b = self.brain
        group = self.group()
        self.look_for_silent(group)
        if self.no_chain():
            return self.concluded(group)
        wp = self.handshake(group) if self.handshakes else None
        if wp is not None:
            return wp, "active"
        leader = min(group)
        plan = None
        if leader != b.me:
            # the leader decides for its group: a member follows what the leader tells, so a
            # group never follows two plans (one member a whole-team plan, another its own)
            heard = b.node.plans.get(leader)
            if heard is not None and b.me in heard.routes and b.k - heard.k <= 2 * REPLAN_EVERY:
                plan = heard
                if self.tends_team_plans:
                    self.superseded(heard)
        if plan is None:
            plan = self.team_plan()
            if plan is not None and leader == b.me and (plan.leader != b.me or self.tends_team_plans):
                plan = self.endorse(plan)
        if plan is None:
            plan = self.plan_for(group)
        if plan is not self.following:
            self.adopt(plan)
        if not plan.ok or b.me not in plan.goals:
            # no chain, or a spare: see whether there is anything to reach at all
            wp, status = self.trapped.step(self.optimistic(b.belief.grid))
            if status == "trapped":
                return b.pose, "trapped"
            if status == "touring":
                return wp, "active"
            if not plan.ok:
                return b.pose, "active"  # no chain with whom we know of; not a conclusion
        wp, status = self.follow_legs(group)
        self.watch_for_stall(plan, group, status)
        return wp, status

    def handshake(self, group: set[int]) -> tuple[float, float] | None:
        """On meeting the target of my interception, stay with it until the two of us hold
        the same records. Meeting puts us in one group, and the group's plan, made on what
        the first tick of contact carried (poses, not yet the records), may send us apart at
        once: at the edge of a link (a corner, the range) the two of us would then meet and
        part every few ticks, each time without the news, for as long as the trial lasts."""
        b = self.brain
        target, until = self._handshake
        leg = self.legs[0] if self.legs else None
        if target < 0 and leg is not None and leg[2] >= 0 and leg[2] in group and leg != self._handshaken:
            target, until = leg[2], b.t + HANDSHAKE
        if target < 0 or target not in group or b.t > until or self.exchanged(target):
            if target >= 0:
                self._handshaken = leg  # one handshake per interception: no endless retries
            self._handshake = (-1, 0.0)
            return None
        self._handshake = (target, until)
        there = b.node.position(target)
        near = distance(b.pose, there) < HANDSHAKE_GAP
        # toward it only in a straight line it can take: through a wall it would stand still
        return b.pose if near or not line_of_sight(b.belief.grid, b.pose, there) else there

    def exchanged(self, target: int) -> bool:
        """The target holds my records and I hold the ones it says it holds."""
        mine = self.brain.belief.held
        theirs = self.brain.node.held.get(target, {})
        return self.handed_over(target, slack=0.0) and all(mine.get(o, -1.0) >= t for o, t in theirs.items())

    def concluded(self, group: set[int]):
        """No chain can be formed: say so, and carry the news (and the information behind it)
        to the agents not known to have concluded, nearest first, each where it was last
        known; one not found there is looked for again only when there is news of it."""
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
            if j in group or node.flags.get(j) in CONCLUDED or node.missed.get(j, -1.0) > node.poses[j][2]:
                continue
            d = value_at(b.cache.reaching(opt, node.position(j), [b.pose]), opt, b.pose)
            if math.isfinite(d) and (best is None or (d, j) < best):
                best = (d, j)
        if best is None:
            self.legs = []
            return b.pose, "infeasible"
        leg = (*node.position(best[1]), best[1])
        if self.legs != [leg]:
            self.legs, self.leg_follower, self.leg_key = [leg], None, None
        wp, _ = self.follow_legs(group)
        return wp, "infeasible"

    def watch_for_stall(self, plan: GroupPlan, group: set[int], status: str) -> None:
        """My group at its goals of a whole-team plan, and a chain neighbour of one of us is
        not with us: after a while the plan is given up, and prediction (with interception)
        takes over. The group's neighbours, not only mine: the leader decides for the group,
        and its own neighbours may be with it while a member's is missing (with interceptions
        at the path's end, trial 25 waited so until the time ran out)."""
        b = self.brain
        order = list(plan.order)
        whole = len(plan.routes) >= b.mission.n_agents
        if not whole or status != "arrived" or b.me not in order:
            self._stalled_since = None
            return
        # Search keeps the watch of the baseline measured in session 4: mine only
        members = [i for i, a in enumerate(order) if a in group and (self.tends_team_plans or a == b.me)]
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

    def superseded(self, led: GroupPlan) -> None:
        """My leader plans otherwise than the whole-team plans told before its plan: it gave
        them up (see watch_for_stall), and so do I. A member that kept one would take it up
        again as soon as it is alone, go where it sends it, out of its group, and back."""
        n = self.brain.mission.n_agents
        if len(led.routes) >= n:
            return
        for p in self.brain.node.plans.values():
            if len(p.routes) >= n and p.k <= led.k:
                self.abandoned.add(plan_id(p))

    def prepare(self) -> None:
        if self.keeps_deployment:
            self.deployment()

    def deployment(self) -> GroupPlan | None:
        """The plan every agent knows from the start: Alg. 1 on the prior map with everyone
        where it started (the deployment the team was caught in). It is the plan made with
        the whole team together last, so it holds like one (see team_plan)."""
        if self._deployment is None:
            m = self.brain.mission
            chain = self.chain_plan(dict(enumerate(m.start)), m.prior)
            self._deployment = chain.ok and GroupPlan(
                leader=0,
                k=0,
                digest=m.prior.digest,
                ok=True,
                routes={a: [(*(chain.goal_of(a) or m.start[a]), -1)] for a in range(m.n_agents)},
                goals={a: chain.goal_of(a) for a in chain.assignment},
                order=chain.order,
            )
        return self._deployment or None

    def whole_plans(self) -> list[GroupPlan]:
        """The plans made with the whole team together that I know of and have not given up,
        newest first."""
        n = self.brain.mission.n_agents
        candidates = [self.following, *self.brain.node.plans.values()]
        if self.keeps_deployment:
            candidates.append(self.deployment())
        whole = [
            p
            for p in candidates
            if p is not None and p.ok and len(p.routes) >= n and plan_id(p) not in self.abandoned
        ]
        return sorted(whole, key=lambda p: (p.k, p.leader), reverse=True)

    def team_plan(self) -> GroupPlan | None:
        """A plan made with the whole team together holds while nothing new is known: a link
        that breaks on the way to the chain is no reason to start predicting again, and news
        that leaves the chain standing no reason to plan another (a door seen open, a shorter
        way): the others, who do not know it, keep to the plan, and so the chain forms."""
        # the newest that still stands: the members of a team that split follow one plan
        for plan in self.whole_plans():
            if self.chain_holds(plan):
                return plan
        return None

    def kept_plan(self, whole: list[GroupPlan], positions, info: OccupancyGrid) -> ChainPlan | None:
        """The whole-team plan a group that knows `info` keeps to (see team_plan), as Alg. 1
        would give it from where the agents are."""
        for plan in whole:
            if any(a not in positions for a in plan.order) or not self.chain_holds(plan, info):
                continue
            goals = tuple(tuple(plan.goals[a]) for a in plan.order)
            fields = [self.brain.cache.field(info, g) for g in goals]
            legs = {a: (positions[a], goals[i], fields[i]) for i, a in enumerate(plan.order)}
            assignment = {a: i for i, a in enumerate(plan.order)}
            return ChainPlan(True, None, (), goals, assignment, LazyPaths(info, legs))
        return None

    def chain_holds(self, plan: GroupPlan, grid: OccupancyGrid | None = None) -> bool:
        """Whether the plan's chain still stands on what this agent now believes (or on
        `grid`): its links clear, and none of its relays found silent or lost since."""
        b = self.brain
        if any(b.node.is_silent(a) for a in plan.order):
            return False
        if self.tends_team_plans and any(self.lost(a, {b.me}) for a in plan.order):
            return False  # one of its relays was looked for where it had to be, and not found
        return self.links_hold([plan.goals[a] for a in plan.order if a in plan.goals], grid)

    def links_hold(self, goals, grid: OccupancyGrid | None = None) -> bool:
        """Whether a chain through these goals (from the base on) stands on my belief (or
        on `grid`): every goal free, every link in range and in sight."""
        b = self.brain
        grid = b.belief.grid if grid is None else grid
        key = (grid.digest, *(tuple(p) for p in goals))
        hit = self._links.get(key)
        if hit is None:
            c = b.mission.team.c_range
            hops = [b.mission.base, *goals]
            hit = all(grid.is_free(*p) for p in goals) and all(
                distance(p, q) <= c and line_of_sight(grid, p, q) for p, q in pairwise(hops)
            )
            if len(self._links) >= 256:
                self._links.clear()
            self._links[key] = hit
        return hit

    def endorse(self, plan: GroupPlan) -> GroupPlan:
        """A leader that follows a whole-team plan (another's, or its own of some time ago)
        tells it as its own (same routes, goals and information digest), refreshed so that
        its members keep to it: one told long ago they would take for stale, and plan anew."""
        mine = self._endorsed
        if mine is None or plan_id(mine) != plan_id(plan) or self.brain.k - mine.k >= REPLAN_EVERY:
            mine = plan.model_copy(update={"leader": self.brain.me, "k": self.brain.k})
            self._endorsed = mine
        return mine

    def plan_to_tell(self) -> GroupPlan | None:
        return self.following

    def plan_for(self, group: set[int]) -> GroupPlan:
        b = self.brain
        node = b.node
        key = (
            b.belief.digest,
            frozenset(group),
            tuple(sorted(node.missed.items())),
            tuple(sorted(node.flags.items())),
        )
        if self.own_plan is None or key != self.own_key or b.k - self.own_k >= REPLAN_EVERY:
            self.own_plan = self.compute(group)
            self.own_key, self.own_k = key, b.k
        return self.own_plan

    def adopt(self, plan: GroupPlan) -> None:
        self.following = plan
        legs = [tuple(leg) for leg in plan.routes.get(self.brain.me, [])]
        if legs != self.legs:
            self.legs = legs
            self.leg_follower, self.leg_key = None, None

    # -- Alg. 2 and 3 -------------------------------------------------------------------
    def compute(self, group: set[int]) -> GroupPlan:
        b = self.brain
        m, node = b.mission, b.node
        grid = b.belief.grid
        t, v = b.t, m.team.speed
        others = [j for j in range(m.n_agents) if j not in group and not self.lost(j, group)]
        # Alg. 2: the other groups, their information and their plans, from my information
        predicted: dict[int, ChainPlan] = {}
        where: dict[int, tuple[float, float]] = {}
        travel: dict[int, float] = {}
        due: dict[int, float] = {}
        last = {j: node.position(j) for j in others}
        leader_of: dict[int, int] = {}
        parts = components(comm_graph(grid, last, m.team.c_range)) if last else []
        self.groups_seen = 1 + len(parts)
        for g in parts:
            plan = self.predicted_plan(g, group, grid)
            for j in g:
                leader_of[j] = min(g)
                predicted[j] = plan
                path = list(plan.paths.get(j) or [last[j]])
                travel[j] = polyline_length(path)
                due[j] = node.poses[j][2] + travel[j] / v  # when it should be in place
                elapsed = t - node.poses[j][2]
                missed_on_way = node.missed.get(j, -1.0) > node.poses[j][2]
                where[j] = path[-1] if missed_on_way else point_at(path, v * elapsed)
        positions = {a: node.position(a) for a in sorted(group)}
        positions.update({j: where[j] for j in others})
        # the others go where their predicted plans send them: my group fills the rest
        pinned = {j: predicted[j].goal_of(j) for j in others if predicted[j].goal_of(j) is not None}
        plan = self.chain_or_optimistic(positions, pinned)
        if not plan.ok:
            seek = self.seek_unaccounted(group, grid)
            if seek is not None:
                return seek
            return self.whole_team_plan(group)
        # Alg. 3: interceptions along the chain order, for the members of my group
        order = plan.order
        meet = self.plans_meet(plan, group, predicted, where)
        # interceptions my group is on: one is seen through (see below)
        f = self.following
        on = {(a, leg[2]) for a, legs in (f.routes.items() if f else ()) for leg in legs if leg[2] >= 0}
        routes: dict[int, list[Leg]] = {}
        for idx, a in enumerate(order):
            if a not in group:
                continue
            legs: list[Leg] = []
            for nb in (order[idx - 1] if idx > 0 else None, order[idx + 1] if idx + 1 < len(order) else None):
                if nb is None or nb in group or nb not in predicted or self.lost(nb, group, travel[nb]):
                    continue
                if self.cycle_fix and self.cycling(nb, leader_of, group) and t <= due[nb] + 3 * OVERDUE_SLACK:
                    continue  # that group intercepts us: our chain stays fixed for it to come to
                theirs = predicted[nb].goal_of(nb)
                ours = plan.goal_of(nb)
                differ = theirs is None or ours is None or distance(theirs, ours) > GOAL_MATCH
                late = t > due[nb] + OVERDUE_SLACK
                # overdue: it should be where my goal's link would reach it, and I am there
                overdue = late and distance(node.position(a), plan.goal_of(a)) < GOAL_MATCH
                # one decided is seen through until the news is delivered: decided afresh at
                # every replan, the reasons (the time, where the agent is, who is in my group
                # as it leaves) change on the way and send it back and forth between two plans
                # (an overdue one goes on until the target is met or missed: it is looked for)
                going = (a, nb) in on and (late or not self.handed_over(nb))
                if (differ and not meet and self.has_news_for(nb)) or going or overdue:
                    legs.append(self.intercept(a, nb, predicted[nb], grid))
            goal = plan.goal_of(a)
            legs.append((goal[0], goal[1], -1))
            routes[a] = legs
        self.one_interceptor_each(routes, on)
        self.send_spares(routes, plan, group, predicted, due, grid)
        goals = {a: plan.goal_of(a) for a in plan.assignment}
        return GroupPlan(
            leader=b.me, k=b.k, digest=b.belief.digest, ok=True, routes=routes, goals=goals, order=order
        )

    def one_interceptor_each(self, routes: dict[int, list[Leg]], on=frozenset()) -> None:
        """A target between two members of my group in the chain order is the parent of one
        and the child of the other: only one of them goes to meet it (the other goes to its
        goal), as two who carry the same news need not both cross the building. One already
        on the way (`on`: (member, target) pairs of the plan followed) goes on; else the
        nearer goes. Choosing afresh, a member that left alone to meet the target would be
        sent back whenever it comes in range of the other, who goes only while they are one
        group: the two would take turns for ever."""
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
        groups that each count on the other to fill a relay point wait for ever."""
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
            routes[a] = [self.intercept(a, j, predicted[j], grid), (*node.position(a), -1)]
        for a in spares:
            routes[a] = [(*node.position(a), -1)]  # stays where it is

    def plans_meet(self, plan: ChainPlan, group: set[int], predicted, where) -> bool:
        """Whether my group going to its goals and every other group to the goals of its
        predicted plan forms a chain from the base to the goal. Goals come out
        of an assignment that depends on where the agents are, so two groups with the same
        information may give one relay point to different agents; that is no reason to
        intercept anyone: the chain forms all the same. (On the optimistic belief, as the
        plans are: the doors nobody has looked at are gone to and looked at.)"""
        m = self.brain.mission
        final = {a: plan.goal_of(a) for a in group if plan.goal_of(a) is not None}
        for j, theirs in predicted.items():
            final[j] = theirs.goal_of(j) or where[j]
        final[BASE] = m.base
        adj = comm_graph(self.optimistic(self.brain.belief.grid), final, m.team.c_range)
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
        return any(node.missed.get(j, -1.0) > node.poses[j][2] for j in mates)

    def chain_or_optimistic(self, positions, pinned=None) -> ChainPlan:
        """Alg. 1 on the belief; where that finds no chain, on the optimistic belief. The
        goals of the plan my group follows are kept where they still fit (see STICKY)."""
        f = self.following
        prefer = {a: tuple(g) for a, g in f.goals.items()} if f is not None and f.ok else None
        plan = self.chain_plan(positions, prefer=prefer, pinned=pinned)
        if not plan.ok:
            grid = self.brain.belief.grid
            optimistic = self.optimistic(grid)
            if optimistic is not grid:
                plan = self.chain_plan(positions, optimistic, prefer=prefer, pinned=pinned)
        return plan

    def seek_unaccounted(self, group: set[int], grid: OccupancyGrid) -> GroupPlan | None:
        """No chain on what we know; before concluding so, find the agents whose news we
        lack (neither with us, nor known trapped, infeasible or lost): they may know more."""
        b = self.brain
        node = b.node
        opt = self.optimistic(grid)
        done = ("trapped", "infeasible")
        sought = [
            j
            for j in range(b.mission.n_agents)
            if j not in group and node.flags.get(j) not in done and not self.lost(j, group)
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
        routes = {a: [(x, y, best[1])] for a in group}
        return GroupPlan(leader=b.me, k=b.k, digest=b.belief.digest, ok=True, routes=routes)

    def predicted_plan(self, g: list[int], group: set[int], grid: OccupancyGrid) -> ChainPlan:
        """Group g's plan by Alg. 1 on its predicted information, made once per news of g:
        g planned with what it knew when we parted, not with where my group has gone since.
        Re-made as my group moves, the prediction (and the interception point taken from it)
        would move with us, and a lone interceptor would turn back and forth forever."""
        b = self.brain
        node = b.node
        info, stamps = self.predicted_information(g, grid)
        counted = frozenset(a for a in range(b.mission.n_agents) if not self.lost(a, group))
        whole = self.whole_plans()
        key = (info.digest, tuple(g), tuple(node.poses[j] for j in g), counted, tuple(map(plan_id, whole)))
        hit = self._predicted.get(key)
        if hit is None:
            if len(self._predicted) > 16:
                self._predicted.clear()
            positions = {a: node.position(a) for a in sorted(counted)}
            hit = self.kept_plan(whole, positions, info) or self.chain_plan(positions, info)
            if not hit.ok:  # as my group would: go and look at the doors it has not seen
                hit = self.chain_plan(positions, self.optimistic(info, stamps))
            self._predicted[key] = hit
        return hit

    def predicted_information(self, g: list[int], grid: OccupancyGrid) -> tuple[OccupancyGrid, dict]:
        """I_i^k: what group g is known to hold, plus what it would see from where it was;
        and the records it is made of."""
        b = self.brain
        node = b.node
        key = (b.belief.digest, tuple(g), tuple(node.poses[j] for j in g))
        hit = self._info_cache.get(key)
        if hit is not None:
            return hit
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
            t, o, state = st
            if t <= held.get(o, -1.0) or seen[r, c]:
                occ[r, c] = state
                stamps[(r, c)] = st
        info = m.prior.with_occupied(occ)
        if len(self._info_cache) > 16:
            self._info_cache.clear()
        self._info_cache[key] = (info, stamps)
        return info, stamps

    def intercept(self, a: int, nb: int, theirs: ChainPlan, grid: OccupancyGrid) -> Leg:
        """Earliest point of nb's predicted path that agent a reaches in time, else its end."""
        b = self.brain
        node, v = b.node, b.mission.team.speed
        path = list(theirs.paths.get(nb) or [node.position(nb)])
        end = path[-1]
        if node.missed.get(nb, -1.0) > node.poses[nb][2]:
            return (end[0], end[1], nb)
        if not self.early_intercept:
            return (end[0], end[1], nb)
        t_nb, length = node.poses[nb][2], polyline_length(path)
        # a point farther from me than this cannot be reached in time, wherever it is on the path
        farthest = v * (t_nb - b.t) + length
        if farthest < 0:
            return (end[0], end[1], nb)
        mine = b.cache.field(grid, node.position(a), within=farthest)
        steps = max(1, int(math.ceil(length)))
        for i in range(steps + 1):
            s = length * i / steps
            q = point_at(path, s)
            reach = value_at(mine, grid, q)
            if math.isfinite(reach) and b.t + reach / v <= t_nb + s / v:
                return (q[0], q[1], nb)
        return (end[0], end[1], nb)

    def optimistic(self, grid: OccupancyGrid, stamps: dict | None = None) -> OccupancyGrid:
        """The belief with every door of the building plan that nobody has looked at open:
        the best the world could be. A door looked at is what was seen of it: open if any
        of it was seen free (the cells seen occupied stay so), else closed, all of it (a
        cell the scans missed at the edge of a closed door is no way through). `stamps`:
        the records the grid was made from, when it is not my belief (another group's
        predicted information: the doors it has looked at are its own)."""
        mine = stamps is None
        key = (grid.digest, self.brain.belief.digest if mine else len(stamps))
        hit = self._optimistic.get(key)
        if hit is not None:
            return hit
        stamps = self.brain.belief.stamps if mine else stamps
        rows, cols, cells, starts, sizes = self._door_index()
        seen = [stamps.get(cell) for cell in cells]
        known = np.fromiter((st is not None for st in seen), bool, len(seen))
        seen_free = np.fromiter((st is not None and not st[2] for st in seen), bool, len(seen))
        # door by door, spread back over its cells: looked at at all, seen free anywhere
        door_known = np.repeat(np.logical_or.reduceat(known, starts), sizes) if len(seen) else known
        door_free = np.repeat(np.logical_or.reduceat(seen_free, starts), sizes) if len(seen) else known
        shut = door_known & ~door_free
        opened = ~door_known | (door_free & ~known)
        out = grid
        if shut.any() and not grid.occupied[rows[shut], cols[shut]].all():
            out = out.with_cells(rows[shut], cols[shut], True)
        if opened.any() and out.occupied[rows[opened], cols[opened]].any():
            out = out.with_cells(rows[opened], cols[opened], False)
        if len(self._optimistic) > 16:
            self._optimistic.clear()
        self._optimistic[key] = out
        return out

    def _door_index(self):
        """The cells of the building plan's doors end to end, as arrays and as (row, col)
        keys, with where each door starts and how many cells it has (doors of no cell left
        out: they open or shut nothing)."""
        if self._doors is None:
            node = self.brain.node
            rows, cols = node.door_cells()
            sizes = np.array([len(r) for r, _ in node.each_door_cells() if len(r)], dtype=np.int64)
            cells = list(zip(rows.tolist(), cols.tolist(), strict=True))
            self._doors = (rows, cols, cells, np.cumsum(sizes) - sizes, sizes)
        return self._doors

    def no_chain(self) -> bool:
        """The conclusion: Alg. 1 finds no chain for the whole team, every agent where it was
        last known, even on the optimistic belief. Unseen cells can only be worse than the
        optimistic belief shows them, so news is taken to bring no chain back (DESIGN section
        5: a trial's `solvable` is Alg. 1 on the truth). Not a proof: Alg. 1 is not monotone
        in the map (a more open map may give a shortest route with more corners); the door
        routes tried where the team is too few cover the case seen (seed 57)."""
        grid, positions = self.conclusion_inputs()
        key = (grid.digest, tuple(sorted(positions.items())))
        if self._no_chain is None or self._no_chain[0] != key:
            self._no_chain = (key, self.chain_feasible(positions, grid))
        return not self._no_chain[1]

    def conclusion_inputs(self) -> tuple[OccupancyGrid, dict]:
        b = self.brain
        node = b.node
        # an agent found silent since its last news has lost its radio: it is not counted on
        positions = {a: node.position(a) for a in range(b.mission.n_agents) if not node.is_silent(a)}
        return self.optimistic(b.belief.grid), positions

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
        routes = {a: [(*(plan.goal_of(a) or node.position(a)), -1)] for a in group}
        goals = {a: plan.goal_of(a) for a in plan.assignment}
        return GroupPlan(
            leader=b.me, k=b.k, digest=b.belief.digest, ok=True, routes=routes, goals=goals, order=plan.order
        )

    # -- acting -------------------------------------------------------------------------
    def handed_over(self, target: int, slack: float = HANDOVER_SLACK) -> bool:
        """Whether the target is known to hold my records (but the last HANDOVER_SLACK s of
        them): an interception is done when the news is delivered, not when a link flickers
        on for a tick at the edge of the range, nor while the group remembers the target."""
        b = self.brain
        theirs = b.node.held.get(target, {})
        return all(theirs.get(o, -1.0) >= t - slack for o, t in b.belief.held.items())

    def has_news_for(self, target: int) -> bool:
        """Whether I hold records the target is not known to hold. An interception hands
        information over; a target that holds all mine plans on no less than I know, so
        where its plan still differs from mine (it knows more, or its agents stand elsewhere),
        a visit would tell it nothing."""
        return not self.handed_over(target, slack=0.0)

    def path_on(self, grid: OccupancyGrid, to: Point) -> list[Point] | None:
        """My path to a point: the descent from where I am reads the field of the point only
        as far as me."""
        b = self.brain
        return plan_path(b.cache.reaching(grid, to, [b.pose]), grid, b.pose, to)

    def follow_legs(self, group: set[int]):
        """Along the legs of my route. A leg's path is on the belief, or where the belief
        has none, on the optimistic belief (an unseen door on the way is looked at, and the
        news replans); a point neither reaches is given up (a target there counts missed)."""
        b = self.brain
        while self.legs:
            x, y, target = self.legs[0]
            if target >= 0 and target in group and len(self.legs) > 1 and self.handed_over(target):
                self.legs.pop(0)  # found, and it holds what we know
                self.leg_follower = None
                continue
            key = (x, y, target, b.belief.digest)
            if self.leg_follower is None or key != self.leg_key:
                self.leg_grid = b.belief.grid
                path = self.path_on(self.leg_grid, (x, y))
                if path is None:
                    self.leg_grid = self.optimistic(b.belief.grid)
                    path = self.path_on(self.leg_grid, (x, y))
                if path is None and len(self.legs) > 1:
                    if target >= 0 and target not in group:
                        b.node.missed[target] = b.t  # out of reach: replan without it
                    self.legs.pop(0)
                    self.leg_follower = None
                    continue
                f = self.following
                whole = f is not None and len(f.routes) >= b.mission.n_agents
                if path is None and whole and self.tends_team_plans:
                    # my goal in a whole-team plan is out of my reach (shut in since it was
                    # made, or from the start in the deployment): the plan is not mine
                    self.abandoned.add(plan_id(f))
                self.leg_follower = PathFollower(path or [b.pose])
                self.leg_key = key
            wp = self.leg_follower.waypoint(self.leg_grid, b.pose, b.mission.team.speed * b.mission.dt)
            if self.leg_follower.done and distance(b.pose, (x, y)) < 0.5:
                if target >= 0 and target not in group:
                    b.node.missed[target] = b.t  # not where we predicted: say so, replan
                if len(self.legs) == 1:
                    return wp, ("arrived" if target < 0 else "active")
                self.legs.pop(0)
                self.leg_follower = None
                continue
            if self.leg_follower.done:  # blocked short of the point: the belief will change
                return b.pose, "active"
            return wp, "active"
        return b.pose, "arrived"
