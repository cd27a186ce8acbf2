"""What every strategy shares: the current plan and following one's own path in it."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from agent.chain import ChainPlan, chain_stands, feasible_chain, plan_chain
from agent.motion import PathFollower
from agent.strategies.legs import Leg
from protocol.messages import AgentStatus, GroupPlan

if TYPE_CHECKING:
    from agent.brain import Brain


class Strategy:
    senses = True  # whether the brain turns lidar scans into records
    legs: Sequence[Leg] = ()  # the route being followed, for monitors and traces

    def __init__(self, brain: Brain) -> None:
        self.brain = brain
        self.plan: ChainPlan | None = None
        self.follower = PathFollower()

    def prepare(self) -> None:
        """Make what needs the mission alone, before the first tick (nothing by default)."""

    def chain_plan(self, positions, grid=None, prefer=None, pinned=None, fewest=True) -> ChainPlan:
        """Alg. 1 for the mission, on the belief unless another map is given; `prefer`: the
        goals agents head for now, kept unless others are clearly better; `fewest`: the chain
        of the fewest robots where Alg. 1 places none (agent.chain.plan_chain)."""
        m = self.brain.mission
        grid = self.brain.belief.grid if grid is None else grid
        return plan_chain(
            grid, positions, m.base, m.goal, m.team.c_range, self.brain.cache, m.door_centres, prefer, pinned,
            fewest,
        )  # fmt: skip

    def first_chain(self, positions, known, maybe, prefer=None, pinned=None) -> ChainPlan:
        """Alg. 1 on what is known, then on what may be (`maybe()`: the optimistic belief, made
        only when asked for), and only where neither has a chain by it, the fewest-robot chain
        on each in turn: Alg. 1's chain follows the shortest path, and one on a map with doors
        still to look at is worth going to look for before a chain of the fewest robots that
        takes the long way round."""
        plan = self.chain_plan(positions, known, prefer, pinned, False)
        if plan.ok:
            return plan
        optimistic = maybe()
        tries = (
            [(known, True)]
            if optimistic is known
            else [(optimistic, False), (known, True), (optimistic, True)]
        )
        for grid, fewest in tries:
            plan = self.chain_plan(positions, grid, prefer, pinned, fewest)
            if plan.ok:
                return plan
        return plan

    def feasible_chain(self, positions, grid, witness=None) -> tuple | None:
        """The goals of the chain `chain_plan(positions, grid)` forms, or None where it forms
        none (see agent.chain.feasible_chain); `witness`, the goals of a chain found before:
        where it still stands on this map for these agents, it is the answer, unmarched."""
        m = self.brain.mission
        c, cache = m.team.c_range, self.brain.cache
        if witness is not None and chain_stands(grid, witness, positions, m.base, c, cache):
            return witness
        return feasible_chain(grid, positions, m.base, m.goal, c, cache, m.door_centres)

    def follow(self, plan: ChainPlan) -> None:
        self.plan = plan
        path = plan.paths.get(self.brain.me) if plan.ok else None
        self.follower = PathFollower(path or ())

    def step_toward_goal(self) -> tuple[tuple[float, float], AgentStatus]:
        b = self.brain
        if self.plan is None or not self.plan.ok:
            return b.pose, "infeasible"
        wp = self.follower.waypoint(b.belief.grid, b.pose, b.mission.team.speed * b.mission.dt)
        return wp, ("arrived" if self.follower.done else "active")

    def decide(self) -> tuple[tuple[float, float], AgentStatus]:
        raise NotImplementedError

    def mode(self, status: AgentStatus) -> str:
        """A word for monitors on what the agent is doing."""
        return status if status != "active" else self.brain.mission.strategy

    def plan_to_tell(self) -> GroupPlan | None:
        """The group plan this agent relays (a leader's own, or the one it follows)."""
        return None
