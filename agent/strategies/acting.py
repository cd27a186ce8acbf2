"""Acting on a plan: my route's legs, one after another, and when news counts as handed over."""

from __future__ import annotations

from typing import TYPE_CHECKING

from agent.motion import PathFollower
from agent.paths import Point, plan_path
from agent.strategies.legs import Leg
from agent.strategies.teamplans import is_whole
from protocol.geometry import distance
from protocol.grid import OccupancyGrid
from protocol.messages import AgentStatus

if TYPE_CHECKING:
    from agent.strategies.group_strategy import GroupStrategy

HANDOVER_SLACK = 2.0  # s: records this recent need not have reached an intercepted agent
ARRIVED = 0.5  # m from a leg's point: there


def handed_over(brain, target: int, slack: float = HANDOVER_SLACK) -> bool:
    """Whether the target is known to hold my records (but the last `slack` s of them): an
    interception is done when the news is delivered, not when a link flickers on for a tick
    at the edge of the range, nor while the group remembers the target."""
    theirs = brain.node.held.get(target, {})
    return all(theirs.get(o, -1.0) >= t - slack for o, t in brain.belief.held.items())


def has_news_for(brain, target: int) -> bool:
    """Whether I hold records the target is not known to hold. An interception hands
    information over; a target that holds all mine plans on no less than I know, so where
    its plan still differs from mine (it knows more, or its agents stand elsewhere), a visit
    would tell it nothing."""
    return not handed_over(brain, target, slack=0.0)


class Route:
    """My legs in the plan I follow, and the path along the first."""

    def __init__(self, strategy: GroupStrategy) -> None:
        self.strategy = strategy
        self.brain = strategy.brain
        self.legs: list[Leg] = []
        self._follower: PathFollower | None = None
        self._key: tuple | None = None
        self._grid: OccupancyGrid = self.brain.belief.grid

    def take(self, legs: list[Leg]) -> None:
        """Go these legs; the same legs as now go on where they are."""
        if legs != self.legs:
            self.legs = legs
            self._follower, self._key = None, None

    def path_to(self, grid: OccupancyGrid, to: Point) -> list[Point] | None:
        """My path to a point: the descent from where I am reads the field of the point only
        as far as me."""
        b = self.brain
        return plan_path(b.cache.reaching(grid, to, [b.pose]), grid, b.pose, to)

    def follow(self, group: set[int]) -> tuple[tuple[float, float], AgentStatus]:
        """Along the legs. A leg's path is on the belief, or where the belief has none, on the
        optimistic belief (an unseen door on the way is looked at, and the news replans); a
        point neither reaches is given up (a target there counts missed)."""
        b = self.brain
        while self.legs:
            x, y, target = leg = self.legs[0]
            if leg.intercepts and target in group and len(self.legs) > 1 and handed_over(b, target):
                self._next()  # found, and it holds what we know
                continue
            key = (x, y, target, b.belief.digest)
            if self._follower is None or key != self._key:
                path = self._path(leg)
                if path is None and len(self.legs) > 1:
                    if leg.intercepts and target not in group:
                        b.node.missed[target] = b.t  # out of reach: replan without it
                    self._next()
                    continue
                f = self.strategy.following
                if path is None and f is not None and is_whole(f, b.mission.n_agents):
                    self.strategy.team.goal_unreachable(f)
                self._follower = PathFollower(path or [b.pose])
                self._key = key
            wp = self._follower.waypoint(self._grid, b.pose, b.mission.team.speed * b.mission.dt)
            if self._follower.done and distance(b.pose, (x, y)) < ARRIVED:
                if leg.intercepts and target not in group:
                    b.node.missed[target] = b.t  # not where we predicted: say so, replan
                if len(self.legs) == 1:
                    return wp, ("active" if leg.intercepts else "arrived")
                self._next()
                continue
            if self._follower.done:  # blocked short of the point: the belief will change
                return b.pose, "active"
            return wp, "active"
        return b.pose, "arrived"

    def _path(self, leg: Leg) -> list[Point] | None:
        b = self.brain
        self._grid = b.belief.grid
        path = self.path_to(self._grid, leg.point)
        if path is None:
            self._grid = self.strategy.optimistic(b.belief.grid)
            path = self.path_to(self._grid, leg.point)
        return path

    def _next(self) -> None:
        self.legs.pop(0)
        self._follower = None
