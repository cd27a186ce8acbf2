"""The group view: who is in my group, and which teammates outside it are silent or lost.

Both group strategies (Pred and Search) plan for "my group" and reason about the agents
outside it from their last news; this is where those words are defined.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from protocol.geometry import distance, line_of_sight

GROUP_MEMORY = 10  # ticks an agent stays in my group after its last link to me
SILENT = 2.5  # s without news, just past GROUP_MEMORY, before an agent that should be heard is missed


class GroupView:
    def __init__(self, brain) -> None:
        self.brain = brain
        self._links_seen: deque[tuple[int, frozenset[int]]] = deque()
        self._group: tuple[int, set[int]] = (-1, set())

    def members(self) -> set[int]:
        """Whoever I was connected to during the last GROUP_MEMORY ticks (an extension of the
        paper's "group", which is the connected component of now). An agent at the edge of a
        link (a door jamb, the range limit) drops in and out of it tick by tick; a group that
        followed it would replan every tick between two plans that move the agent back and
        forth across that edge, forever. With a memory the group changes only once."""
        b = self.brain
        if self._group[0] != b.k:
            seen = self._links_seen
            seen.append((b.k, frozenset(b.node.connected(b.t, b.mission.dt) | {b.me})))
            while seen[0][0] <= b.k - GROUP_MEMORY:
                seen.popleft()
            self._group = (b.k, set().union(*(g for _, g in seen)))
        return set(self._group[1])

    def look_for_silent(self, group: set[int]) -> None:
        """A teammate that has lost its radio (an extension of the paper, which assumes
        radios never fail): one that left my group SILENT s ago, and could not have got out of
        my hearing since (wherever it went at full speed from its last known place, I would
        see it in range), counts missed, as at an interception point, and silent. A robot
        whose process died stays where it stopped, silent; without this the team would count
        on it as a relay, or wait for it, forever. One that is heard again is back."""
        b = self.brain
        node, c, v = b.node, b.mission.team.c_range, b.mission.team.speed
        grid = b.belief.grid
        for j in range(b.mission.n_agents):
            x, y, tj = node.poses[j]
            silent = b.t - tj
            if j in group or silent < SILENT or node.missed_since_news(j):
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
        """Trapped, or looked for and not found since its last news (and after the `travel` m
        its predicted path takes, when given): no more interceptions of it, nor a place in a
        chain, until there is news of it."""
        node = self.brain.node
        if j in group:
            return False
        if node.flags.get(j) == "trapped":
            return True
        return node.missed_since_news(j, travel / self.brain.mission.team.speed)
