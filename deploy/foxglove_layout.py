"""A picture of docs/foxglove-layout.json drawn from a recording's Foxglove channels: the 3D
panel seen from above (the map Grid, base and goal, agents, links, goals, chain) at the end of
the recording, and the Log panel beside it. Every mark comes from the decoded protobuf
messages, none from the raw channels, so it shows what Foxglove is given to draw; it is not a
screenshot of Foxglove.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from deploy.recording import RecordingError

LEVELS = {1: "DEBUG", 2: "INFO", 3: "WARN", 4: "ERROR", 5: "FATAL"}
LOG_LINES = 26


@dataclass
class SceneRecord:
    """The newest message of each scene topic, and every log line, decoded."""

    latest: dict[str, object] = field(default_factory=dict)
    logs: list[object] = field(default_factory=list)


def read_scene(path: str | os.PathLike) -> SceneRecord:
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    from deploy.foxglove_scene import TOPICS

    out = SceneRecord()
    try:
        with open(path, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            for _, channel, _, msg in reader.iter_decoded_messages(topics=list(TOPICS.values())):
                if channel.topic == TOPICS["log"]:
                    out.logs.append(msg)
                else:
                    out.latest[channel.topic] = msg
    except FileNotFoundError:
        raise
    except Exception as exc:  # the mcap and protobuf readers raise several unrelated types
        raise RecordingError(
            f"{os.fspath(path)}: no readable Foxglove channels ({type(exc).__name__})"
        ) from None
    if TOPICS["map"] not in out.latest:
        raise RecordingError(
            f"{os.fspath(path)}: the recording has no Foxglove map (recorded before the scene?)"
        )
    return out


def _rgba(c, alpha: float | None = None) -> tuple[float, float, float, float]:
    return (c.r, c.g, c.b, c.a if alpha is None else alpha)


def _yaw(q) -> float:
    return 2.0 * math.atan2(q.z, q.w)


def _grid_image(grid) -> tuple[np.ndarray, list[float]]:
    rows = len(grid.data) // grid.row_stride
    cells = np.frombuffer(grid.data, dtype=np.uint8).reshape(rows, grid.column_count, grid.cell_stride)
    offset = {f.name: f.offset for f in grid.fields}
    rgba = np.stack([cells[..., offset[c]] for c in ("red", "green", "blue", "alpha")], axis=-1)
    x0, y0 = grid.pose.position.x, grid.pose.position.y
    extent = [x0, x0 + grid.column_count * grid.cell_size.x, y0, y0 + rows * grid.cell_size.y]
    return rgba, extent


def draw_layout(path: Path, out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    from deploy.foxglove_scene import TOPICS

    scene = read_scene(path)
    fig = plt.figure(figsize=(13, 7.5))
    ax = fig.add_axes([0.03, 0.06, 0.58, 0.86])
    logs_ax = fig.add_axes([0.63, 0.06, 0.35, 0.86])
    rgba, extent = _grid_image(scene.latest[TOPICS["map"]])
    ax.imshow(rgba, origin="lower", extent=extent, interpolation="nearest")

    def update(what: str):
        msg = scene.latest.get(TOPICS[what])
        return list(msg.entities) if msg is not None else []

    for e in update("links") + update("chain"):
        for line in e.lines:
            pts = [(p.x, p.y) for p in line.points]
            pairs = (
                list(zip(pts[::2], pts[1::2], strict=False))
                if line.type == 1
                else list(zip(pts, pts[1:], strict=False))
            )
            width = 1.2 if e.id == "links" else 3.5
            ax.add_collection(LineCollection(pairs, colors=[_rgba(line.color)], linewidths=width, zorder=2))
    for e in update("goals") + update("mission"):
        for cube in e.cubes:
            p = cube.pose.position
            ax.scatter(
                p.x, p.y, marker="s", s=60, color=_rgba(cube.color), edgecolors="k", linewidths=0.4, zorder=3
            )
        for text in e.texts:
            ax.annotate(
                text.text,
                (text.pose.position.x, text.pose.position.y),
                fontsize=7,
                color=_rgba(text.color),
                xytext=(4, -9),
                textcoords="offset points",
                zorder=5,
            )
    for e in update("agents"):
        sphere, arrow, text = e.spheres[0], e.arrows[0], e.texts[0]
        p, rgb = sphere.pose.position, _rgba(sphere.color)
        ax.scatter(p.x, p.y, s=70, color=rgb, edgecolors="k", linewidths=0.6, zorder=4)
        theta, length = _yaw(arrow.pose.orientation), arrow.shaft_length + arrow.head_length
        ax.annotate(
            "",
            (p.x + length * 1.6 * math.cos(theta), p.y + length * 1.6 * math.sin(theta)),
            (p.x, p.y),
            arrowprops={"arrowstyle": "->", "color": rgb, "lw": 1.4},
            zorder=4,
        )
        ax.annotate(
            text.text, (p.x, p.y), xytext=(5, 5), textcoords="offset points", fontsize=9, weight="bold"
        )
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_xlabel("x (m), frame map")
    ax.set_ylabel("y (m)")
    state = update("agents")
    k = next((kv.value for kv in state[0].metadata if kv.key == "k"), "?") if state else "?"
    ax.set_title(
        f"3D panel from above: {', '.join(t for t in TOPICS.values() if t.startswith('/scene'))}",
        fontsize=8,
        loc="left",
    )
    logs_ax.set_axis_off()
    logs_ax.set_title("Log panel: /log", fontsize=9, loc="left")
    lines = scene.logs[-LOG_LINES:]
    for i, entry in enumerate(lines):
        colour = {3: "#b36b00", 4: "#b00020", 5: "#b00020"}.get(entry.level, "#222222")
        text = f"{LEVELS.get(entry.level, '?'):5} [{entry.name}] {entry.message}"
        logs_ax.text(
            0.0,
            1.0 - (i + 1) / (LOG_LINES + 1),
            text[:76],
            fontsize=7.5,
            family="monospace",
            color=colour,
            transform=logs_ax.transAxes,
        )
    if not lines:
        logs_ax.text(0.0, 0.95, "(no log messages)", fontsize=8, transform=logs_ax.transAxes)
    fig.suptitle(
        f"{Path(path).name} at tick {k}: drawn from the recording's Foxglove channels (not a screenshot)",
        fontsize=10,
    )
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
