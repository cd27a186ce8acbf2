"""Bad input is never fatal: it is dropped, counted per (source, reason) and logged once per
pair, so a flood of garbage costs one log line. Shared by the Zenoh shell and the cores."""

from __future__ import annotations

import logging
from collections import Counter

log = logging.getLogger("relink.drops")


class Drops:
    """Bad input is dropped, counted per (source, reason) and logged once per pair."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.counts: Counter[tuple[str, str]] = Counter()

    def add(self, source: str, reason: str) -> None:
        pair = (source, reason)
        if pair not in self.counts:
            log.warning("%s: dropping %s payloads from %s (counted from now on)", self.name, reason, source)
        self.counts[pair] += 1

    @property
    def total(self) -> int:
        return sum(self.counts.values())
