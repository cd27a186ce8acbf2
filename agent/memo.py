"""Small caches for a planner's repeated questions: emptied whole, or the most recent kept."""

from __future__ import annotations

from collections import OrderedDict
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


class Recent(OrderedDict):
    """A mapping that keeps its `capacity` most recently used entries: answers that cost a
    search (a map's chains, its regions) outlive a burst of new questions, in bounded memory."""

    def __init__(self, capacity: int) -> None:
        super().__init__()
        self.capacity = capacity

    def get(self, key, default=None):
        if key not in self:
            return default
        self.move_to_end(key)
        return super().__getitem__(key)

    def __getitem__(self, key):
        self.move_to_end(key)
        return super().__getitem__(key)

    def __setitem__(self, key, value) -> None:
        super().__setitem__(key, value)
        self.move_to_end(key)
        while len(self) > self.capacity:
            self.popitem(last=False)

    def setdefault(self, key, default=None):
        if key not in self:
            self[key] = default
        return self[key]
