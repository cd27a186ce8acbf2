"""Staying with the agent I went to meet until the two of us hold the same records (an
extension of the paper, whose interception ends on contact)."""

from __future__ import annotations

from agent.paths import Point
from agent.strategies.acting import handed_over
from agent.strategies.legs import Leg
from protocol.geometry import distance, line_of_sight

HANDSHAKE = 5.0  # s an interceptor stays with the target it met until they hold the same records
HANDSHAKE_GAP = 5.0  # m: close enough to a target met; nearer, the interceptor waits where it is


class Handshake:
    def __init__(self, strategy) -> None:
        self.strategy = strategy
        self.brain = strategy.brain
        self._meeting: tuple[int, float] = (-1, 0.0)  # interception target met, and until when
        self._done: Leg | None = None  # the interception leg whose handshake is over

    def step(self, group: set[int]) -> Point | None:
        """Where to stay on meeting the target of my interception, or None. Meeting puts us in
        one group, and the group's plan, made on what the first tick of contact carried
        (poses, not yet the records), may send us apart at once: at the edge of a link (a
        corner, the range) the two of us would then meet and part every few ticks, each time
        without the news, for as long as the trial lasts."""
        b = self.brain
        target, until = self._meeting
        legs = self.strategy.legs
        leg = legs[0] if legs else None
        if target < 0 and leg is not None and leg.intercepts and leg.target in group and leg != self._done:
            target, until = leg.target, b.t + HANDSHAKE
        if target < 0 or target not in group or b.t > until or self.exchanged(target):
            if target >= 0:
                self._done = leg  # one handshake per interception: no endless retries
            self._meeting = (-1, 0.0)
            return None
        self._meeting = (target, until)
        there = b.node.position(target)
        near = distance(b.pose, there) < HANDSHAKE_GAP
        # toward it only in a straight line it can take: through a wall it would stand still
        return b.pose if near or not line_of_sight(b.belief.grid, b.pose, there) else there

    def exchanged(self, target: int) -> bool:
        """The target holds my records and I hold the ones it says it holds."""
        mine = self.brain.belief.held
        theirs = self.brain.node.held.get(target, {})
        return handed_over(self.brain, target, slack=0.0) and all(
            mine.get(o, -1.0) >= t for o, t in theirs.items()
        )
