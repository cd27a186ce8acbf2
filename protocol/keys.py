"""Key expressions, run-scoped: relink/<run>/... One builder; nobody writes keys by hand."""

from __future__ import annotations

import re
from dataclasses import dataclass

_RUN = re.compile(r"[A-Za-z0-9_\-]+")
_ID = re.compile(r"-?[0-9]+")  # a node id in a key: agents 0..N-1, the base -1


@dataclass(frozen=True)
class Keys:
    run: str = "default"

    def __post_init__(self) -> None:
        if not _RUN.fullmatch(self.run):
            raise ValueError(f"run id {self.run!r}: use letters, digits, '-' and '_' only")

    @property
    def root(self) -> str:
        return f"relink/{self.run}"

    def tick(self) -> str:
        return f"{self.root}/sim/tick"

    def obs(self, agent: int | str) -> str:
        return f"{self.root}/sim/obs/{agent}"

    def cmd(self, agent: int | str) -> str:
        return f"{self.root}/sim/cmd/{agent}"

    def state(self) -> str:
        return f"{self.root}/sim/state"

    def map(self) -> str:
        return f"{self.root}/sim/map"

    def mission(self) -> str:
        return f"{self.root}/sim/mission"

    def end(self) -> str:
        return f"{self.root}/sim/end"

    def resync(self) -> str:
        return f"{self.root}/sim/resync"

    def radio_tx(self, node: int | str) -> str:
        return f"{self.root}/radio/tx/{node}"

    def radio_rx(self, node: int | str) -> str:
        return f"{self.root}/radio/rx/{node}"

    def radio_links(self) -> str:
        return f"{self.root}/radio/links"

    def agent_status(self, agent: int | str) -> str:
        return f"{self.root}/agent/{agent}/status"

    def heartbeat(self, node: int | str) -> str:
        return f"{self.root}/agent/{node}/beat"

    def ctl(self, name: str) -> str:
        return f"{self.root}/ctl/{name}"

    def alive(self, role: str, ident: int | str) -> str:
        return f"{self.root}/alive/{role}/{ident}"

    def alive_all(self) -> str:
        """Every liveliness token of the run (the world watches them all)."""
        return f"{self.root}/alive/**"

    # -- reading keys back: a key is taken only if its builder gives it again ------------
    def parse_alive(self, key: str) -> tuple[str, int] | None:
        """(role, id) of a liveliness token of this run; None for any other key."""
        rest, _, ident = key.rpartition("/")
        role = rest.rpartition("/")[2]
        if not role or not _ID.fullmatch(ident) or self.alive(role, int(ident)) != key:
            return None
        return role, int(ident)

    def node_of(self, key: str) -> int | None:
        """The node id a per-node key of this run names (`sim/obs`, `sim/cmd`, `radio/tx`,
        `radio/rx`, `agent/<id>/status`, `agent/<id>/beat`); None for any other key. A node
        checks with it that a message came on the key of the sender it names."""
        per_node = (self.obs, self.cmd, self.radio_tx, self.radio_rx, self.agent_status, self.heartbeat)
        for part in key.split("/")[2:]:  # after relink/<run>: a run id may be all digits
            if _ID.fullmatch(part) and any(build(int(part)) == key for build in per_node):
                return int(part)
        return None

    def all(self) -> str:
        return f"{self.root}/**"
