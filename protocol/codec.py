"""msgpack codec. Anything that does not decode or validate raises DecodeError, and only that."""

from __future__ import annotations

from typing import TypeVar

import msgpack
from pydantic import ValidationError

from protocol.messages import MESSAGE_TYPES, SCHEMA_VERSION, Message

M = TypeVar("M", bound=Message)

MAX_PAYLOAD = 4 * 1024 * 1024


class DecodeError(ValueError):
    """A payload that is not a valid relink message; `reason` is a short, stable tag."""

    def __init__(self, reason: str, detail: str = "") -> None:
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


def encode(msg: Message) -> bytes:
    return encode_body(type(msg), msg.model_dump(mode="python"))


def encode_body(cls: type[Message], body: dict) -> bytes:
    """The bytes of `encode(cls(**body))` for a body its sender already holds in the form
    `model_dump` gives (fields in order, values of the fields' types): a node's own packet,
    every tick, without building the model only to take it apart again. The body is taken:
    the type tag and schema version are added to it."""
    body["type"] = cls.TYPE
    body["v"] = SCHEMA_VERSION
    return msgpack.packb(body, use_bin_type=True)


def decode(data: bytes, expected: type[M] | None = None) -> M:
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise DecodeError("not-bytes", type(data).__name__)
    if len(data) > MAX_PAYLOAD:
        raise DecodeError("oversize", f"{len(data)} bytes")
    try:
        body = msgpack.unpackb(bytes(data), raw=False, strict_map_key=False)
    except Exception as exc:  # msgpack raises several unrelated types
        raise DecodeError("undecodable", type(exc).__name__) from None
    if not isinstance(body, dict):
        raise DecodeError("not-a-map", type(body).__name__)
    tag, version = body.pop("type", None), body.pop("v", None)
    cls = MESSAGE_TYPES.get(tag) if isinstance(tag, str) else None
    if cls is None:
        raise DecodeError("unknown-type", repr(tag)[:40])
    if type(version) is not int or version != SCHEMA_VERSION:  # True == 1 and 1.0 == 1 in Python
        raise DecodeError("schema-version", repr(version)[:20])
    if expected is not None and cls is not expected:
        raise DecodeError("wrong-type", f"{tag} where {expected.TYPE} expected")
    try:
        return cls.model_validate(body)
    except ValidationError as exc:
        raise DecodeError("invalid", str(exc.errors()[0].get("msg", ""))[:80]) from None
