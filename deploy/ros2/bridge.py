"""`relink ros2-bridge`: a trial on ROS 2 over rmw_zenoh, with no ROS inside relink.

It listens to `relink/<run>/**` as the monitor does and publishes, on the same Zenoh session, what
`convert` makes of each sample the way an rmw_zenoh node would: CDR payloads on
`<domain>/<topic>/<type>/<RIHS01 hash>`, each with rmw_zenoh's attachment, and a liveliness token
for the node and for each publisher, so `ros2 topic list` on the same router sees them. /map is
transient local as rmw_zenoh makes it: an advanced publisher with a cache and publisher detection
(late subscribers query the cache), heartbeats for miss detection since it is reliable too.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass

import zenoh

from protocol.keys import Keys
from protocol.transport.bus import Bus
from protocol.transport.security import Credentials, Tls

from .convert import Messages, Topic, Translator, typestore
from .format import RELIABLE, TRANSIENT_LOCAL, Node, attachment, gid_of, topic_key

NODE_NAME = "relink_bridge"
HEARTBEAT_S = 0.5  # rmw_zenoh's SAMPLE_MISS_DETECTION_HEARTBEAT_PERIOD (500 ms)


def domain_id(value: int | None) -> int:
    """--domain, else ROS_DOMAIN_ID as rmw_zenoh reads it, else 0."""
    if value is None:
        raw = os.environ.get("ROS_DOMAIN_ID", "").strip()
        if not raw:
            return 0
        if not raw.isdigit():
            raise ValueError(f"ROS_DOMAIN_ID={raw!r}: give a whole number (or --domain N)")
        value = int(raw)
    if value < 0:
        raise ValueError(f"--domain {value}: a ROS domain id is 0 or more")
    return value


@dataclass
class _Publisher:
    key: str
    pub: object  # zenoh.Publisher or zenoh.ext.AdvancedPublisher
    token: zenoh.LivelinessToken
    gid: bytes
    seq: int = 1  # rmw_zenoh numbers a publisher's samples from 1


class Ros2Graph:
    """One ROS node on a Zenoh session: its token, and a publisher (with its token) per topic,
    declared when the topic first has something to say."""

    def __init__(self, session: zenoh.Session, domain: int, store, name: str = NODE_NAME) -> None:
        self.session, self.store = session, store
        self.node = Node(domain=domain, zid=str(session.zid()), name=name)
        self.node_token = session.liveliness().declare_token(self.node.token())
        self.publishers: dict[str, _Publisher] = {}
        self.topics: set[str] = set()  # every topic it has published on
        self.sent = 0

    def _declare(self, topic: Topic) -> _Publisher:
        type_hash = self.store.hash_rihs01(topic.msgtype)
        key = topic_key(self.node.domain, topic.name, topic.msgtype, type_hash)
        entity_id = self.node.node_id + 1 + len(self.publishers)
        token_key = self.node.publisher_token(entity_id, topic.name, topic.msgtype, type_hash, topic.qos)
        reliable = topic.qos.reliability == RELIABLE
        options = {
            "reliability": zenoh.Reliability.RELIABLE if reliable else zenoh.Reliability.BEST_EFFORT,
            "congestion_control": zenoh.CongestionControl.DROP,
        }
        if topic.qos.durability == TRANSIENT_LOCAL:
            from zenoh import ext

            misses = None
            if reliable:  # a late sample is recovered from the cache: rmw_zenoh's sporadic heartbeat
                misses = ext.MissDetectionConfig(heartbeat=None, sporadic_heartbeat=HEARTBEAT_S)
            pub = ext.declare_advanced_publisher(
                self.session,
                key,
                cache=ext.CacheConfig(max_samples=topic.qos.depth),
                publisher_detection=True,
                sample_miss_detection=misses,
                **options,
            )
        else:
            pub = self.session.declare_publisher(key, **options)
        token = self.session.liveliness().declare_token(token_key)
        entry = _Publisher(key, pub, token, gid_of(token_key))
        self.publishers[topic.name] = entry
        self.topics.add(topic.name)
        return entry

    def publish(self, topic: Topic, payload: bytes) -> None:
        p = self.publishers.get(topic.name) or self._declare(topic)
        p.pub.put(payload, attachment=attachment(p.seq, time.time_ns(), p.gid))
        p.seq += 1
        self.sent += 1

    def close(self) -> None:
        for p in self.publishers.values():
            for entity in (p.token, p.pub):
                try:
                    entity.undeclare()
                except zenoh.ZError:
                    pass
        self.publishers.clear()
        try:
            self.node_token.undeclare()
        except zenoh.ZError:
            pass


def run_bridge(
    connect: tuple[str, ...],
    run: str = "default",
    domain: int | None = None,
    duration: float | None = None,
    credentials: Credentials | None = None,
    tls: Tls | None = None,
) -> int:
    keys = Keys(run)
    domain = domain_id(domain)
    store = typestore()
    messages = Messages(store)
    translator = Translator(messages, keys)
    start = time.monotonic()
    with Bus("ros2-bridge", connect, credentials=credentials, tls=tls) as bus:
        graph = Ros2Graph(bus.session, domain, store)

        def take(key: str, payload: bytes) -> None:
            for topic, msg in translator.take(key, payload):
                graph.publish(topic, messages.serialize(msg))

        try:
            bus.subscribe(keys.all(), "any")
            for key in (keys.mission(), keys.map()):  # served on query: there before we came
                data = bus.fetch(key, timeout=2.0)
                if data:
                    take(key, data)
            print(
                f"relink ros2-bridge: run {run!r} as ROS 2 node /{NODE_NAME} in domain {domain}",
                file=sys.stderr,
                flush=True,
            )
            while duration is None or time.monotonic() - start < duration:
                d = bus.recv(timeout=0.25)
                if d is None:
                    continue
                if translator.base is None and d.key == keys.tick():  # the world came after us
                    data = bus.fetch(keys.mission(), timeout=2.0)
                    if data:
                        take(keys.mission(), data)
                take(d.key, d.payload)
                if d.key == keys.end():
                    break
        finally:
            graph.close()
    dropped = translator.drops.total
    print(
        f"relink ros2-bridge: published {graph.sent} samples on {len(graph.topics)} topics"
        f"; dropped {dropped} bad samples",
        file=sys.stderr,
    )
    return 0
