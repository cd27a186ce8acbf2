"""`relink monitor`: a live subscriber to a running system.

It listens to everything under `relink/<run>/**` and shows the map with the agents, the
groups and links, each agent's status, mode and goal, and the tick rate; `--plain` prints
one line per tick instead (for logs and scripts); `--record FILE.mcap` writes every sample
to an MCAP file that `relink plot --from` draws; `--foxglove HOST:PORT` serves the scene to
the Foxglove app (deploy.foxglove_live). It only listens: attaching or detaching a monitor
never changes a trial.
"""

from __future__ import annotations

import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

from protocol.codec import DecodeError, decode
from protocol.grid import OccupancyGrid
from protocol.keys import Keys
from protocol.messages import LinkGraph, MapSnapshot, Telemetry, TrialEnd, WorldState
from protocol.mission import Mission
from protocol.snapshot import grid_of
from protocol.transport.bus import Bus, Delivery
from protocol.transport.security import Credentials, Tls


@dataclass
class View:
    """What the monitor knows, folded from the samples it saw (no I/O here)."""

    keys: Keys
    mission: Mission | None = None
    grid: OccupancyGrid | None = None
    state: WorldState | None = None
    links: LinkGraph | None = None
    agents: dict[int, Telemetry] = field(default_factory=dict)
    end: TrialEnd | None = None
    tick_times: deque = field(default_factory=lambda: deque(maxlen=50))
    bad: int = 0

    def take(self, key: str, payload: bytes, now: float) -> str | None:
        """Fold one sample in; returns 'state' when a tick completed, 'end' at the end."""
        keys, node = self.keys, self.keys.node_of(key)
        try:
            if key == keys.state():
                self.state = decode(payload, WorldState)
                self.tick_times.append((self.state.k, now))
                return "state"
            if key == keys.map():
                self.grid = grid_of(decode(payload, MapSnapshot))
            elif key == keys.radio_links():
                self.links = decode(payload, LinkGraph)
            elif node is not None and key == keys.agent_status(node):
                tel = decode(payload, Telemetry)
                self.agents[tel.agent] = tel
            elif key == keys.end():
                self.end = decode(payload, TrialEnd)
                return "end"
        except DecodeError:
            self.bad += 1
        return None

    @property
    def rate(self) -> float:
        """Ticks per second of wall time, over the last ticks seen."""
        if len(self.tick_times) < 2:
            return 0.0
        (k0, t0), (k1, t1) = self.tick_times[0], self.tick_times[-1]
        return (k1 - k0) / (t1 - t0) if t1 > t0 else 0.0

    def line(self) -> str:
        s = self.state
        if s is None:
            return "waiting for the world..."
        edges = len(self.links.edges) if self.links else 0
        status = " ".join(f"{a}:{st}" for a, st in sorted(s.status.items()))
        return (
            f"tick {s.k} t={s.t:.1f} s groups {s.groups} agents {len(s.poses)} links {edges} "
            f"rate {self.rate:.1f}/s distance {s.distance_m:.0f} m  {status}"
        )

    def ascii_map(self, cols: int = 64) -> str:
        g = self.grid if self.grid is not None else (self.mission.prior if self.mission else None)
        if g is None:
            return "(no map yet)"
        h, w = g.shape
        step = max(1, w // cols)
        rows_step = step * 2  # terminal cells are about twice as tall as wide
        canvas = []
        for r in range(h - 1, -1, -rows_step):
            block = g.occupied[max(0, r - rows_step + 1) : r + 1]
            canvas.append(
                ["#" if block[:, c : c + step].mean() > 0.3 else " " for c in range(0, w - step + 1, step)]
            )

        def put(x: float, y: float, ch: str) -> None:
            r, c = g.cell_of(x, y)
            rr, cc = (h - 1 - r) // rows_step, c // step
            if 0 <= rr < len(canvas) and 0 <= cc < len(canvas[rr]):
                canvas[rr][cc] = ch

        if self.mission is not None:
            put(*self.mission.base, "B")
            put(*self.mission.goal, "G")
        if self.state is not None:
            for p in self.state.poses:
                put(p.x, p.y, str(p.agent % 10))
        return "\n".join("".join(row) for row in canvas)

    def panel(self):
        from rich.console import Group
        from rich.table import Table
        from rich.text import Text

        table = Table(show_edge=False, pad_edge=False)
        for col in ("agent", "x", "y", "status", "mode", "goal", "step ms"):
            table.add_column(col, justify="right" if col in ("x", "y", "step ms") else "left")
        for a, tel in sorted(self.agents.items()):
            table.add_row(
                str(a),
                f"{tel.x:.1f}",
                f"{tel.y:.1f}",
                tel.status,
                tel.mode,
                f"({tel.waypoint[0]:.1f}, {tel.waypoint[1]:.1f})",
                f"{tel.step_ms:.1f}",
            )
        return Group(Text(self.line(), style="bold"), Text(self.ascii_map()), table)


def _mission(bus: Bus, keys: Keys) -> tuple[Mission | None, bytes | None]:
    data = bus.fetch(keys.mission(), timeout=2.0)
    return (Mission.from_bytes(data), data) if data else (None, None)


def run_monitor(
    connect: tuple[str, ...],
    run: str = "default",
    record: Path | None = None,
    plain: bool = False,
    duration: float | None = None,
    credentials: Credentials | None = None,
    tls: Tls | None = None,
    foxglove: tuple[str, int] | None = None,
) -> int:
    keys = Keys(run)
    view = View(keys)
    recorder = server = None
    if foxglove is not None:  # first: a port in use is refused before the bus is joined
        from deploy.foxglove_live import LiveView

        server = LiveView(foxglove, keys)
        print(f"Foxglove: open connection {server.url}", file=sys.stderr, flush=True)
    if record is not None:
        from deploy.recording import Recorder

        recorder = Recorder(record)

    def tap(key: str, payload: bytes, time_ns: int) -> None:
        """A sample to the recording and the Foxglove view."""
        if recorder is not None:
            recorder.write(key, payload, time_ns)
        if server is not None:
            server.write(key, payload, time_ns)

    start = time.monotonic()
    live = None
    try:
        with Bus("monitor", connect, credentials=credentials, tls=tls) as bus:
            bus.subscribe(keys.all(), "any")
            view.mission, raw = _mission(bus, keys)
            snap = bus.fetch(keys.map(), timeout=2.0)
            now_ns = time.time_ns()
            if raw is not None:
                tap(keys.mission(), raw, now_ns)
            if snap:
                view.take(keys.map(), snap, time.monotonic())
                tap(keys.map(), snap, now_ns)
            if not plain:
                from rich.live import Live

                live = Live(view.panel(), refresh_per_second=4, transient=False)
                live.start()
            last_draw = 0.0
            while duration is None or time.monotonic() - start < duration:
                if server is not None:
                    server.refresh_if_due()
                d: Delivery | None = bus.recv(timeout=0.25)
                if d is None:
                    continue
                tap(d.key, d.payload, time.time_ns())
                what = view.take(d.key, d.payload, time.monotonic())
                if view.mission is None and what == "state":
                    view.mission, raw = _mission(bus, keys)
                    if raw is not None:
                        tap(keys.mission(), raw, time.time_ns())
                if what == "state" and plain:
                    print(view.line(), flush=True)
                if live is not None and time.monotonic() - last_draw > 0.2:
                    live.update(view.panel())
                    last_draw = time.monotonic()
                if what == "end":
                    break
    finally:
        if live is not None:
            live.update(view.panel())
            live.stop()
        if recorder is not None:
            recorder.close()
        if server is not None:
            server.close()
    if view.end is not None:
        from deploy.report import summary_text

        print(summary_text(view.end.result), flush=True)
    if recorder is not None:
        print(f"recorded {recorder.count} messages to {record}", file=sys.stderr)
    return 0
