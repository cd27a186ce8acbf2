"""What a process learns from the world when it joins a run: the mission and the true map.

Only the world reads scenario files; everyone else asks it over the bus, so a process on
another host needs nothing but the router's endpoint and the run id.
"""

from __future__ import annotations

import time

import numpy as np

from protocol.bus import Bus
from protocol.grid import OccupancyGrid
from protocol.keys import Keys
from protocol.messages import MapSnapshot
from protocol.mission import Mission


def fetch_mission(bus: Bus, keys: Keys, timeout: float = 60.0) -> Mission:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        data = bus.fetch(keys.mission(), timeout=1.0)
        if data:
            return Mission.from_bytes(data)
        time.sleep(0.2)
    raise TimeoutError(f"no world answered on {keys.mission()} within {timeout:g} s")


def grid_of(snap: MapSnapshot) -> OccupancyGrid:
    bits = np.unpackbits(np.frombuffer(snap.occupied, dtype=np.uint8), count=snap.rows * snap.cols)
    return OccupancyGrid(bits.reshape(snap.rows, snap.cols).astype(bool), snap.resolution, snap.origin)


def packed(grid: OccupancyGrid) -> bytes:
    return np.packbits(grid.occupied).tobytes()
