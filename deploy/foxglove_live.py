"""`relink monitor --foxglove HOST:PORT`: the scene of deploy.foxglove_scene served live to
the Foxglove app over the SDK's WebSocket server (subprotocol `foxglove.sdk.v1`).

Every channel is advertised when the server starts, so a viewer sees the topics before the
first tick; the map, base and goal are sent again every few seconds for viewers that connect
mid-trial (the server keeps no history).
"""

from __future__ import annotations

import re
import time

DEFAULT_ADDRESS = "127.0.0.1:8765"
REFRESH_S = 2.0  # how often the latched part of the scene is sent again

_ADDRESS = re.compile(r"(?:(?P<host>\[[0-9A-Fa-f:.]+\]|[^:\s]+):)?(?P<port>[0-9]{1,5})")


class FoxgloveError(ValueError):
    """A Foxglove address that cannot be served: one line for the user."""


def parse_address(text: str) -> tuple[str, int]:
    """HOST:PORT, or PORT alone on 127.0.0.1 (port 0: any free one)."""
    m = _ADDRESS.fullmatch(text.strip())
    if m is None or int(m["port"]) > 65535:
        raise FoxgloveError(f"--foxglove {text!r}: give HOST:PORT, such as {DEFAULT_ADDRESS}")
    return (m["host"] or "127.0.0.1").strip("[]"), int(m["port"])


class LiveScene:
    """The SDK server with one channel per scene topic, on a context of its own (nothing
    else logged in the process reaches it)."""

    def __init__(self, host: str, port: int, name: str = "relink") -> None:
        import foxglove
        from foxglove import channels

        from deploy.foxglove_scene import SCHEMAS, TOPICS

        self._context = foxglove.Context()
        try:
            self._server = foxglove.start_server(name=name, host=host, port=port, context=self._context)
        except RuntimeError as exc:  # the SDK reports every failure to bind as a RuntimeError
            reason = str(exc).removeprefix("FoxgloveError: ")
            raise FoxgloveError(f"--foxglove {host}:{port}: cannot serve there: {reason}") from None
        self.host = host
        self._channels = {}
        for what, topic in TOPICS.items():
            kind = getattr(channels, SCHEMAS[what].removeprefix("foxglove.") + "Channel")
            self._channels[topic] = kind(topic, context=self._context)

    @property
    def port(self) -> int:
        return self._server.port

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def publish(self, out, time_ns: int) -> None:
        for topic, msg in out:
            self._channels[topic].log(msg, log_time=time_ns)

    def close(self) -> None:
        for channel in self._channels.values():
            channel.close()
        self._server.stop()


class LiveView:
    """A bus tap serving the scene: every sample in, the latched part again every REFRESH_S."""

    def __init__(self, address: tuple[str, int], keys) -> None:
        from deploy.foxglove_scene import Scene

        self.server = LiveScene(*address)
        self.scene = Scene(keys)
        self._refreshed = time.monotonic()

    @property
    def url(self) -> str:
        return self.server.url

    def write(self, key: str, payload: bytes, time_ns: int) -> None:
        """As Recorder.write: one bus sample."""
        self.server.publish(self.scene.take(key, payload, time_ns), time_ns)

    def refresh_if_due(self) -> None:
        if time.monotonic() - self._refreshed > REFRESH_S:
            now_ns = time.time_ns()
            self.server.publish(self.scene.refresh(now_ns), now_ns)
            self._refreshed = time.monotonic()

    def close(self) -> None:
        self.server.close()
