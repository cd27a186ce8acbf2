"""A route is a list of legs: points to go to, each either to meet an agent there (an
interception) or the chain goal, last. On the wire a leg is the tuple (x, y, target)."""

from __future__ import annotations

from typing import NamedTuple

from agent.paths import Point

GOAL = -1  # the target of the leg to my own goal


class Leg(NamedTuple):
    x: float
    y: float
    target: int = GOAL  # the agent met there, or GOAL

    @property
    def point(self) -> Point:
        return (self.x, self.y)

    @property
    def intercepts(self) -> bool:
        return self.target >= 0


def stay(p: Point) -> list[Leg]:
    """The route of an agent told to go (or stay) at p and wait there."""
    return [Leg(p[0], p[1])]
