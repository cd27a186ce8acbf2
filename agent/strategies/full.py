"""Full: the ideal baseline. Every agent knows the changed map (the world reveals it as
data) and hears everyone (the radio runs ideal links), so all agents compute the same
Alg. 1 plan from the same inputs and go straight to their goals."""

from __future__ import annotations

from agent.strategies.base import Strategy


class FullStrategy(Strategy):
    senses = False  # the truth arrives whole in the observation; a scan adds nothing

    def __init__(self, brain) -> None:
        super().__init__(brain)
        self.planned_on: str | None = None

    def decide(self):
        b = self.brain
        if self.planned_on != b.belief.digest:
            # everyone plans on the positions all of them know: the start, or the poses of the
            # previous tick as broadcast, so the plans agree without a word of negotiation
            if b.k == 0:
                positions = dict(enumerate(b.mission.start))
            else:
                positions = {a: b.node.position(a) for a in b.node.poses}
                positions[b.me] = b.sent_pose
            self.follow(self.chain_plan(positions))
            self.planned_on = b.belief.digest
        return self.step_toward_goal()
