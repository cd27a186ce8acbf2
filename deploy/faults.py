"""Fault timelines: a YAML list of faults, each at a time of the trial (s).

```yaml
faults:
  - {t: 10, kind: door-close, door: d12}
  - {t: 20, kind: link-loss, p: 0.3}
  - {t: 25, kind: jam, zone: [40, 40, 8]}
  - {t: 30, kind: agent-freeze, agent: 2, seconds: 5}
  - {t: 40, kind: router-restart}
```

An `agent-kill` at t 0 is a robot lost before it is up; `router-restart` kills the run's router
(SIGKILL), which its launcher starts again while the world holds the clock.

The launcher (or `relink faults run`) publishes each on `ctl/fault` when the world's clock
reaches its time; the world stamps and records it.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

from pydantic import BaseModel, ConfigDict, Field

from protocol.messages import Fault
from world_sim.worldfile import read_text, read_yaml


class TimedFault(BaseModel):
    model_config = ConfigDict(extra="forbid")
    t: float = Field(ge=0)
    kind: str
    door: str | None = None
    rect: tuple[float, float, float, float] | None = None
    p: float | None = Field(None, ge=0.0, le=1.0)
    zone: tuple[float, float, float] | None = None
    sides: list[list[int]] | None = None
    agent: int | None = None
    seconds: float | None = Field(None, gt=0)

    def fault(self) -> Fault:
        return Fault.model_validate(self.model_dump(exclude={"t"}, exclude_none=True))


class Timeline(BaseModel):
    model_config = ConfigDict(extra="forbid")
    faults: list[TimedFault]


NEEDS = {
    "door-close": "door",
    "door-open": "door",
    "obstacle": "rect",
    "link-loss": "p",
    "jam": "zone",
    "partition": "sides",
    "radio-off": "agent",
    "radio-on": "agent",
    "agent-kill": "agent",
    "agent-freeze": "agent",
}
NEED_NOTHING = ("radio-clear", "router-restart")


def load_timeline(path: str | os.PathLike) -> list[tuple[float, Fault]]:
    """(time, fault) in time order; any problem is one WorldFileError naming file and line."""
    source = os.fspath(path)
    doc = read_yaml(read_text(path), source)
    timeline = doc.validate(Timeline)
    out = []
    kinds = ", ".join([*NEEDS, *NEED_NOTHING])
    for i, tf in enumerate(timeline.faults):
        if tf.kind not in NEEDS and tf.kind not in NEED_NOTHING:
            raise doc.error(("faults", i, "kind"), f"unknown fault {tf.kind!r}; one of {kinds}")
        need = NEEDS.get(tf.kind)
        if need is not None and getattr(tf, need) is None:
            raise doc.error(("faults", i), f"{tf.kind} needs `{need}`")
        if tf.kind == "agent-freeze" and tf.seconds is None:
            raise doc.error(("faults", i), "agent-freeze needs `seconds`")
        try:
            out.append((tf.t, tf.fault()))
        except ValueError as exc:
            raise doc.error(("faults", i), str(exc).splitlines()[0]) from None
    return sorted(out, key=lambda tf: tf[0])


def due(timeline: Sequence[tuple[float, Fault]], done: int, t: float) -> int:
    """How many faults of the timeline are due by time t (the first `done` already sent)."""
    n = done
    while n < len(timeline) and timeline[n][0] <= t + 1e-9:
        n += 1
    return n
