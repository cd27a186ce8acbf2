"""Key expressions, run-scoped: relink/<run>/... One builder; nobody writes keys by hand."""

from __future__ import annotations

import re
from dataclasses import dataclass

_RUN = re.compile(r"[A-Za-z0-9_\-]+")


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

    def all(self) -> str:
        return f"{self.root}/**"
