"""The true map on the wire: an occupancy grid packed one bit a cell, row-major."""

from __future__ import annotations

import numpy as np

from protocol.grid import OccupancyGrid
from protocol.messages import MapSnapshot


def grid_of(snap: MapSnapshot) -> OccupancyGrid:
    bits = np.unpackbits(np.frombuffer(snap.occupied, dtype=np.uint8), count=snap.rows * snap.cols)
    return OccupancyGrid(bits.reshape(snap.rows, snap.cols).astype(bool), snap.resolution, snap.origin)


def packed(grid: OccupancyGrid) -> bytes:
    return np.packbits(grid.occupied).tobytes()
