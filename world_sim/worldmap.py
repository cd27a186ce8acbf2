"""The map a world is built on: walls, named doors, base and goal, as plain immutable data.

Walls and doors are kept apart so that a door can change state without touching the walls:
`walls` is the grid with every door open, and `grid(door_open)` lays the closed doors over it.
The prior map every robot starts from is `grid()` with the doors' initial states.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from protocol.grid import OccupancyGrid


@dataclass(frozen=True)
class Door:
    name: str
    rect: tuple[float, float, float, float]  # x, y, w, h in metres: the gap in a wall the door fills
    open: bool  # initial state

    def __post_init__(self) -> None:
        object.__setattr__(self, "rect", tuple(float(v) for v in self.rect))
        object.__setattr__(self, "open", bool(self.open))
        if len(self.rect) != 4:
            raise ValueError(f"door {self.name!r}: rect must be x, y, w, h")


@dataclass(frozen=True, eq=False)
class WorldMap:
    name: str
    walls: OccupancyGrid  # walls only (every door open)
    doors: tuple[Door, ...]
    base: tuple[float, float]
    goal: tuple[float, float]
    agents: int | None = None  # the team it is drawn for (a run's default), None: the default team;
    # not part of equality, which is the floor's: geometry, doors, base and goal

    def __post_init__(self) -> None:
        object.__setattr__(self, "doors", tuple(self.doors))
        object.__setattr__(self, "base", (float(self.base[0]), float(self.base[1])))
        object.__setattr__(self, "goal", (float(self.goal[0]), float(self.goal[1])))

    # Equality by content: the grid compares by its digest, not by identity.
    def _key(self) -> tuple:
        return (self.name, self.walls.digest, self.doors, self.base, self.goal)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, WorldMap):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    @cached_property
    def _doors_by_name(self) -> dict[str, Door]:
        return {d.name: d for d in self.doors}

    @cached_property
    def _cells(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        out = {}
        for d in self.doors:
            rows, cols = self.walls.rect_cells(*d.rect)
            rows.setflags(write=False)
            cols.setflags(write=False)
            out[d.name] = (rows, cols)
        return out

    @property
    def door_names(self) -> tuple[str, ...]:
        return tuple(d.name for d in self.doors)

    def door(self, name: str) -> Door:
        try:
            return self._doors_by_name[name]
        except KeyError:
            known = ", ".join(self.door_names) or "none"
            raise KeyError(f"map {self.name!r} has no door {name!r} (doors: {known})") from None

    def door_cells(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Rows and columns of the cells the door fills when closed."""
        self.door(name)
        return self._cells[name]

    def door_states(self, door_open: Mapping[str, bool] | None = None) -> dict[str, bool]:
        """Every door's state: the initial one unless `door_open` says otherwise."""
        states = {d.name: d.open for d in self.doors}
        for name, is_open in (door_open or {}).items():
            self.door(name)  # a misspelt door must not pass silently
            states[name] = bool(is_open)
        return states

    def grid(self, door_open: Mapping[str, bool] | None = None) -> OccupancyGrid:
        """Walls plus the doors that are closed; doors missing from `door_open` take their initial state."""
        states = self.door_states(door_open)
        occ = self.walls.occupied.copy()
        for name, is_open in states.items():
            if not is_open:
                rows, cols = self._cells[name]
                occ[rows, cols] = True
        return self.walls.with_occupied(occ)

    @cached_property
    def prior(self) -> OccupancyGrid:
        """The map every robot starts from: doors in their initial states."""
        return self.grid()
