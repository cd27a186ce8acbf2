"""What a process learns from the world when it joins a run: the mission.

Only the world reads scenario files; everyone else asks it over the bus, so a process on
another host needs nothing but the router's endpoint and the run id.
"""

from __future__ import annotations

import time

from protocol.keys import Keys
from protocol.mission import Mission
from protocol.transport.bus import Bus


def fetch_mission(bus: Bus, keys: Keys, timeout: float = 60.0) -> Mission:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        data = bus.fetch(keys.mission(), timeout=1.0)
        if data:
            return Mission.from_bytes(data)
        time.sleep(0.2)
    raise TimeoutError(f"no world answered on {keys.mission()} within {timeout:g} s")
