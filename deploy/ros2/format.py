"""rmw_zenoh's wire format, as its docs/design.md states it: key expressions of topics, liveliness
tokens of nodes and publishers, the attachment every sample carries. Pure: strings and bytes.

Checked against ros2/rmw_zenoh docs/design.md at commit 2feea92b2e423b74ae2a4c0171c56ac851db45af
(sections "Topic and Service name mapping to Zenoh key expressions", "Graph Cache", "Publishers")
and its `qos_to_keyexpr` and `AttachmentData` sources; the ROS 2 distribution pinned is Jazzy
(the type hashes are those of rosbags' ROS2_JAZZY store).
"""

from __future__ import annotations

import hashlib
import re
import struct
from dataclasses import dataclass

DISTRO = "jazzy"
DESIGN_COMMIT = "2feea92b2e423b74ae2a4c0171c56ac851db45af"
ADMIN_SPACE = "@ros2_lv"  # a hermetic chunk: `*` and `**` never match it
GID_SIZE = 16
ATTACHMENT_SIZE = 8 + 8 + 1 + GID_SIZE
_ATTACHMENT = struct.Struct(f"<qqB{GID_SIZE}s")
_MSGTYPE = re.compile(r"([A-Za-z][A-Za-z0-9_]*)/(msg|srv)/([A-Za-z][A-Za-z0-9_]*)")

# rmw's enums (rmw/types.h)
RELIABLE, BEST_EFFORT = 1, 2
TRANSIENT_LOCAL, VOLATILE = 1, 2
KEEP_LAST, KEEP_ALL = 1, 2


class FormatError(ValueError):
    """A name or an attachment that rmw_zenoh's format cannot carry."""


def dds_type_name(msgtype: str) -> str:
    """`std_msgs/msg/String` -> `std_msgs::msg::dds_::String_`, the name rmw_zenoh puts in keys."""
    m = _MSGTYPE.fullmatch(msgtype)
    if m is None:
        raise FormatError(f"message type {msgtype!r}: expected PACKAGE/msg/NAME")
    package, kind, name = m.groups()
    return f"{package}::{kind}::dds_::{name}_"


def topic_key(domain: int, topic: str, msgtype: str, type_hash: str) -> str:
    """`<domain_id>/<fully_qualified_name>/<type_name>/<type_hash>`, the topic's slashes stripped
    at both ends (a Zenoh key has none there)."""
    name = topic.strip("/")
    if domain < 0 or not name or "//" in name:
        raise FormatError(f"topic {topic!r} in domain {domain}: not a fully qualified ROS name")
    return f"{domain}/{name}/{dds_type_name(msgtype)}/{type_hash}"


def mangle(name: str) -> str:
    """A ROS name inside a token: every `/` becomes `%` (so the empty namespace `/` is `%`)."""
    return name.replace("/", "%")


@dataclass(frozen=True)
class Qos:
    """The QoS of an endpoint; `keyexpr` leaves out what equals rmw_zenoh's defaults (reliable,
    volatile, keep last 42, infinite deadline, lifespan and lease, automatic liveliness)."""

    reliability: int = RELIABLE
    durability: int = VOLATILE
    history: int = KEEP_LAST
    depth: int = 42

    @property
    def keyexpr(self) -> str:
        def part(value: int, default: int) -> str:
            return "" if value == default else str(value)

        # reliability : durability : history,depth : deadline s,ns : lifespan s,ns : liveliness,s,ns
        return (
            f"{part(self.reliability, RELIABLE)}:{part(self.durability, VOLATILE)}:"
            f"{part(self.history, KEEP_LAST)},{part(self.depth, 42)}:,:,:,,"
        )


@dataclass(frozen=True)
class Node:
    """A ROS node as rmw_zenoh announces it: domain, the Zenoh session id, the node's id in its
    context, namespace, name and SROS enclave."""

    domain: int
    zid: str
    name: str
    namespace: str = "/"
    node_id: int = 0
    enclave: str = "/"

    def _head(self, entity_id: int, kind: str) -> str:
        return (
            f"{ADMIN_SPACE}/{self.domain}/{self.zid}/{self.node_id}/{entity_id}/{kind}/"
            f"{mangle(self.enclave)}/{mangle(self.namespace)}/{self.name}"
        )

    def token(self) -> str:
        """The node's own liveliness token (kind NN; its entity id is its node id)."""
        return self._head(self.node_id, "NN")

    def publisher_token(self, entity_id: int, topic: str, msgtype: str, type_hash: str, qos: Qos) -> str:
        """A publisher's token (kind MP): the node's head, then topic, type, hash and QoS."""
        fq = topic if topic.startswith("/") else f"/{topic}"
        tail = f"{mangle(fq)}/{dds_type_name(msgtype)}/{type_hash}/{qos.keyexpr}"
        return f"{self._head(entity_id, 'MP')}/{tail}"


def gid_of(token: str) -> bytes:
    """A publisher's 16-byte GID, a hash of its liveliness token as rmw_zenoh makes it. rmw_zenoh
    hashes with XXH3-128; blake2b-128 here (no xxhash dependency): as unique, not the same bytes."""
    return hashlib.blake2b(token.encode(), digest_size=GID_SIZE).digest()


def attachment(seq: int, timestamp_ns: int, gid: bytes) -> bytes:
    """Sequence number (int64 LE), source timestamp (ns since the epoch, int64 LE), the GID's
    length as one byte (16) and the GID: zenoh-ext's serialisation of rmw_zenoh's AttachmentData."""
    if len(gid) != GID_SIZE:
        raise FormatError(f"a publisher GID has {GID_SIZE} bytes, not {len(gid)}")
    return _ATTACHMENT.pack(seq, timestamp_ns, GID_SIZE, gid)


def parse_attachment(data: bytes) -> tuple[int, int, bytes]:
    """(sequence number, source timestamp ns, GID) of an attachment; FormatError if it is not one."""
    if len(data) != ATTACHMENT_SIZE:
        raise FormatError(f"an attachment has {ATTACHMENT_SIZE} bytes, not {len(data)}")
    seq, stamp, size, gid = _ATTACHMENT.unpack(data)
    if size != GID_SIZE:
        raise FormatError(f"attachment GID length {size}, expected {GID_SIZE}")
    return seq, stamp, gid
