"""The optimistic belief: the best the world could be, given what has been looked at.

A plan that fails on the belief is retried on it, so the team goes to look at the doors it
has not seen instead of concluding that no chain exists (an extension of the paper, whose
agents conclude on the belief alone)."""

from __future__ import annotations

import numpy as np

from agent.memo import Memo
from protocol.grid import OccupancyGrid


class OptimisticBelief:
    def __init__(self, brain) -> None:
        self.brain = brain
        self._grids: Memo[OccupancyGrid] = Memo(16)  # by grid, and the records behind it
        self._doors: tuple | None = None

    def __call__(self, grid: OccupancyGrid, stamps: dict | None = None) -> OccupancyGrid:
        """`grid` with every door of the building plan that nobody has looked at open. A door
        looked at is what was seen of it: open if any of it was seen free (the cells seen
        occupied stay so), else closed, all of it (a cell the scans missed at the edge of a
        closed door is no way through). `stamps`: the records the grid was made from, when it
        is not my belief (another group's predicted information: the doors it has looked at
        are its own)."""
        mine = stamps is None
        key = (grid.digest, self.brain.belief.digest if mine else len(stamps))
        return self._grids.get(key, lambda: self._open(grid, *self._looked_at(stamps)))

    def _looked_at(self, stamps: dict | None) -> tuple[np.ndarray, np.ndarray]:
        """Per door cell: held a record at all, and a record of it free (`stamps`, or mine)."""
        rows, cols, cells, _, _ = self._door_index()
        if stamps is None:  # my belief's grid shows each record held where one is
            belief = self.brain.belief
            known = belief.known[rows, cols]
            return known, known & ~belief.grid.occupied[rows, cols]
        seen = [stamps.get(cell) for cell in cells]
        known = np.fromiter((st is not None for st in seen), bool, len(seen))
        seen_free = np.fromiter((st is not None and not st.occupied for st in seen), bool, len(seen))
        return known, seen_free

    def _open(self, grid: OccupancyGrid, known: np.ndarray, seen_free: np.ndarray) -> OccupancyGrid:
        rows, cols, _, starts, sizes = self._door_index()
        # door by door, spread back over its cells: looked at at all, seen free anywhere
        door_known = np.repeat(np.logical_or.reduceat(known, starts), sizes) if len(known) else known
        door_free = np.repeat(np.logical_or.reduceat(seen_free, starts), sizes) if len(known) else known
        shut = door_known & ~door_free
        opened = ~door_known | (door_free & ~known)
        out = grid
        if shut.any() and not grid.occupied[rows[shut], cols[shut]].all():
            out = out.with_cells(rows[shut], cols[shut], True)
        if opened.any() and out.occupied[rows[opened], cols[opened]].any():
            out = out.with_cells(rows[opened], cols[opened], False)
        return out

    def _door_index(self):
        """The cells of the building plan's doors end to end, as arrays and as (row, col)
        keys, with where each door starts and how many cells it has (doors of no cell left
        out: they open or shut nothing)."""
        if self._doors is None:
            node = self.brain.node
            rows, cols = node.door_cells()
            sizes = np.array([len(r) for r, _ in node.each_door_cells() if len(r)], dtype=np.int64)
            cells = list(zip(rows.tolist(), cols.tolist(), strict=True))
            self._doors = (rows, cols, cells, np.cumsum(sizes) - sizes, sizes)
        return self._doors
