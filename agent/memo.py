"""One small cache for a planner's repeated questions."""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

V = TypeVar("V")


class Memo(Generic[V]):
    """Answers by key, emptied whole once it holds more than `capacity` of them: a planner asks
    the same few questions tick after tick, and then moves on to new ones all at once (a new
    belief, a new group), so the old answers are dropped together. `capacity=0` keeps the last
    answer only. An answer is reused for as long as its key is asked again."""

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self._answers: dict[Hashable, V] = {}

    def get(self, key: Hashable, make: Callable[[], V]) -> V:
        hit = self._answers.get(key)
        if hit is None:
            hit = make()
            if len(self._answers) > self.capacity:
                self._answers.clear()
            self._answers[key] = hit
        return hit
