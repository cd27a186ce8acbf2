"""Following a path one tick at a time.

The waypoint sent to the world is the point one tick's travel ahead along the path, so the
robot covers its path at full speed. Where that point lies past a corner and the chord to
it is not clear in the belief, the corner itself is the waypoint.
"""

from __future__ import annotations

from agent.paths import Point
from protocol.geometry import distance, line_of_sight
from protocol.grid import OccupancyGrid

REACHED = 1e-6


class PathFollower:
    def __init__(self, path: tuple[Point, ...] | list[Point] = ()) -> None:
        self.remaining: list[Point] = list(path[1:]) if len(path) > 1 else list(path)

    @property
    def done(self) -> bool:
        return not self.remaining

    @property
    def end(self) -> Point | None:
        return self.remaining[-1] if self.remaining else None

    def waypoint(self, grid: OccupancyGrid, pose: Point, step: float) -> Point:
        while self.remaining and distance(pose, self.remaining[0]) <= REACHED:
            self.remaining.pop(0)
        if not self.remaining:
            return pose
        left, here = step, pose
        for i, v in enumerate(self.remaining):
            d = distance(here, v)
            if d >= left:
                f = left / d if d > 0 else 0.0
                carrot = (here[0] + f * (v[0] - here[0]), here[1] + f * (v[1] - here[1]))
                if i == 0 or line_of_sight(grid, pose, carrot):
                    del self.remaining[:i]  # the corners before the carrot are cut
                    return carrot
                return self.remaining[0]
            left -= d
            here = v
        end = self.remaining[-1]
        if len(self.remaining) == 1 or line_of_sight(grid, pose, end):
            del self.remaining[:-1]
            return end
        return self.remaining[0]
