"""`relink export --rosbag2 DIR --from REC.mcap`: a recording of the bus as a rosbag2 (MCAP storage,
Jazzy's default) with the topics the bridge publishes, so `ros2 bag play` replays a trial.

Each message is stamped in the bag with the wall time it was recorded at; the messages' own
headers carry simulated time (play it with /clock and use_sim_time).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from mcap.reader import make_reader

from deploy.recording import RecordingError
from protocol.keys import Keys

from .convert import Messages, Topic, Translator, typestore

INFINITE = (0x7FFFFFFF, 0xFFFFFFFF)  # rmw's "infinite" durations, as rosbag2 writes them


def _qos(topic: Topic):
    from rosbags.rosbag2.metadata import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    forever = QosTime(*INFINITE)
    return Qos(
        history=QosHistory(topic.qos.history),
        depth=topic.qos.depth,
        reliability=QosReliability(topic.qos.reliability),
        durability=QosDurability(topic.qos.durability),
        deadline=forever,
        lifespan=forever,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=forever,
        avoid_ros_namespace_conventions=False,
    )


def _run_of(topic: str) -> str | None:
    parts = topic.split("/")
    return parts[1] if len(parts) > 2 and parts[0] == "relink" else None


def export_rosbag2(recording: str | os.PathLike, out: str | os.PathLike) -> dict[str, int]:
    """Write the bag; returns the number of messages per topic. A recording that is not MCAP, or
    holds no relink sample, is a RecordingError; an existing `out` is refused (rosbag2 never
    overwrites)."""
    from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

    source, out = os.fspath(recording), Path(out)
    if out.exists():
        raise RecordingError(f"{out}: exists already; a rosbag2 is written to a new directory")
    store = typestore()
    messages = Messages(store)
    translator: Translator | None = None
    counts: dict[str, int] = {}
    connections = {}
    writer = Writer(out, version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP)
    try:
        with open(source, "rb") as fh:
            samples = make_reader(fh).iter_messages(log_time_order=True)
            writer.open()
            try:
                for _, channel, message in samples:
                    if translator is None:
                        run = _run_of(channel.topic)
                        if run is None:
                            continue
                        translator = Translator(messages, Keys(run))
                    for topic, msg in translator.take(channel.topic, message.data):
                        conn = connections.get(topic.name)
                        if conn is None:
                            conn = writer.add_connection(
                                topic.name, topic.msgtype, typestore=store, offered_qos_profiles=[_qos(topic)]
                            )
                            connections[topic.name] = conn
                        writer.write(conn, message.log_time, messages.serialize(msg))
                        counts[topic.name] = counts.get(topic.name, 0) + 1
            finally:
                writer.close()
    except FileNotFoundError:
        raise
    except (WriterError, OSError) as exc:
        shutil.rmtree(out, ignore_errors=True)
        raise RecordingError(f"{out}: cannot write the rosbag2 ({exc})") from None
    except Exception as exc:  # the mcap reader raises several unrelated types
        shutil.rmtree(out, ignore_errors=True)  # no half-written bag left behind
        raise RecordingError(f"{source}: not an MCAP recording ({type(exc).__name__})") from None
    if not counts:
        shutil.rmtree(out, ignore_errors=True)
        raise RecordingError(f"{source}: no relink sample to export")
    return counts
