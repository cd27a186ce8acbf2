"""Recordings of the bus as MCAP (the robotics log format): every sample on `relink/<run>/**`
becomes a message on the channel named by its key, msgpack-encoded as on the wire. The
mission, which the world only serves on query, is recorded once on `sim/mission` too.
Beside them, the Foxglove scene of deploy.foxglove_scene (the live view's channels, protobuf
with their schemas), so that the Foxglove app plays a recording back as the live view.

Reading one back gives what a figure of the trial needs: the prior and the final true map,
base and goal, every agent's positions per tick, and the result.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np
from mcap.reader import make_reader
from mcap.writer import Writer

from protocol.codec import DecodeError, decode
from protocol.grid import OccupancyGrid
from protocol.messages import MapSnapshot, TrialEnd, WorldState
from protocol.mission import Mission
from protocol.results import TrialResult
from protocol.snapshot import grid_of


class RecordingError(ValueError):
    """A file that is not a usable relink recording: one line for the user."""


class Recorder:
    """`count` is the bus samples written; the scene's messages come on top."""

    def __init__(self, path: str | os.PathLike, scene: bool = True) -> None:
        self._fh: BinaryIO = open(path, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(self._fh)
        self._writer.start(profile="relink", library="relink")
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._scene = None if scene else False  # made on the first key: it names the run
        self.count = 0

    def write(self, key: str, payload: bytes, time_ns: int) -> None:
        channel = self._channels.get(key)
        if channel is None:
            channel = self._writer.register_channel(topic=key, message_encoding="msgpack", schema_id=0)
            self._channels[key] = channel
        self._writer.add_message(channel, log_time=time_ns, data=payload, publish_time=time_ns)
        self.count += 1
        if self._scene is None:
            self._scene = _scene_for(key)
        if self._scene:
            for topic, msg in self._scene.take(key, payload, time_ns):
                self._write_scene(topic, msg, time_ns)

    def _write_scene(self, topic: str, msg, time_ns: int) -> None:
        channel = self._channels.get(topic)
        if channel is None:
            schema = msg.get_schema()
            sid = self._schemas.get(schema.name)
            if sid is None:
                sid = self._writer.register_schema(
                    name=schema.name, encoding=schema.encoding, data=schema.data
                )
                self._schemas[schema.name] = sid
            channel = self._writer.register_channel(topic=topic, message_encoding="protobuf", schema_id=sid)
            self._channels[topic] = channel
        self._writer.add_message(channel, log_time=time_ns, data=msg.encode(), publish_time=time_ns)

    def close(self) -> None:
        self._writer.finish()
        self._fh.close()


def _scene_for(key: str):
    """The Foxglove scene of the run a key belongs to (False for a key of no run)."""
    from deploy.foxglove_scene import Scene
    from protocol.keys import Keys

    parts = key.split("/")
    try:
        return Scene(Keys(parts[1])) if len(parts) > 2 and parts[0] == "relink" else False
    except ValueError:
        return False


@dataclass(frozen=True)
class Playback:
    prior: OccupancyGrid
    truth: OccupancyGrid
    base: tuple[float, float]
    goal: tuple[float, float]
    positions: np.ndarray  # (ticks, agents, 2)
    result: TrialResult


def read_recording(path: str | os.PathLike) -> Playback:
    source = os.fspath(path)
    mission = truth = result = None
    version = -1
    states: dict[int, WorldState] = {}
    try:
        with open(path, "rb") as fh:
            for _, channel, message in make_reader(fh).iter_messages():
                topic = channel.topic
                try:
                    if topic.endswith("/sim/mission"):
                        mission = Mission.from_bytes(message.data)
                    elif topic.endswith("/sim/map"):
                        snap = decode(message.data, MapSnapshot)
                        if snap.version >= version:
                            truth, version = grid_of(snap), snap.version
                    elif topic.endswith("/sim/state"):
                        state = decode(message.data, WorldState)
                        states[state.k] = state
                    elif topic.endswith("/sim/end"):
                        result = decode(message.data, TrialEnd).result
                except (DecodeError, KeyError, ValueError, TypeError):
                    continue  # a recording keeps garbage that was on the bus; the figure ignores it
    except FileNotFoundError:
        raise
    except Exception as exc:  # the mcap reader raises several unrelated types
        raise RecordingError(f"{source}: not an MCAP recording ({type(exc).__name__})") from None
    missing = [n for n, v in (("mission", mission), ("map", truth), ("end of trial", result)) if v is None]
    if missing or not states:
        what = ", ".join(missing + ([] if states else ["world states"]))
        hint = "was the monitor attached before the trial started?"
        raise RecordingError(f"{source}: the recording has no {what} ({hint})")
    ticks = sorted(states)
    positions = np.asarray([[(p.x, p.y) for p in states[k].poses] for k in ticks], dtype=np.float64)
    return Playback(mission.prior, truth, mission.base, mission.goal, positions, result)


def plot_recording(path: Path, out: Path | None) -> Path:
    from deploy.report import draw

    play = read_recording(path)
    out = out or path.with_suffix(".png")
    return draw(play.prior, play.truth, play.base, play.goal, play.result, play.positions, out)
