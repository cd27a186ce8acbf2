"""Strategies turn a brain's belief and team knowledge into a waypoint and what to say."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from agent.brain import Brain
    from agent.strategies.base import Strategy


def make_strategy(name: str, brain: Brain) -> Strategy:
    from agent.strategies.full import FullStrategy
    from agent.strategies.pred import PredStrategy
    from agent.strategies.search import SearchStrategy

    table = {"full": FullStrategy, "search": SearchStrategy, "pred": PredStrategy}
    if name not in table:
        raise NotImplementedError(f"strategy {name!r} is not built yet (built: {', '.join(table)})")
    return table[name](brain)
