"""Scenes several test modules stage: small maps drawn for one situation each."""

from __future__ import annotations

import numpy as np

from protocol.grid import OccupancyGrid

RES = 0.5
BASE, GOAL = (2.0, 3.0), (78.0, 3.0)  # the corridor's two ends
FIRE_DOOR = (40.0, 0.5, 0.5, 4.5)  # x, y, w, h: across the corridor half way


def corridor_cut(between_rooms: tuple[float, float] = (20.0, 22.0)) -> OccupancyGrid:
    """A corridor (80 m, east-west) with its fire door closed half way, and rooms north of it:
    the way round goes up into one room, through a door into the next, and down again."""
    occ = np.zeros((60, 160), dtype=bool)

    def wall(x0, y0, x1, y1, v=True):
        occ[round(y0 / RES) : round(y1 / RES), round(x0 / RES) : round(x1 / RES)] = v

    wall(0, 0, 80, 0.5), wall(0, 29.5, 80, 30), wall(0, 0, 0.5, 30), wall(79.5, 0, 80, 30)
    wall(0, 5, 80, 5.5)  # the corridor's north wall
    for x in (20, 40, 60):
        wall(x, 5.5, x + 0.5, 29.5)  # between rooms
    wall(40, 0.5, 40.5, 5)  # the fire door, closed
    wall(30, 5, 32, 5.5, False)  # corridor -> room 2
    wall(40, between_rooms[0], 40.5, between_rooms[1], False)  # room 2 -> room 3
    wall(48, 5, 50, 5.5, False)  # room 3 -> corridor
    return OccupancyGrid(occ, RES)
