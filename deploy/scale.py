"""`relink bench scale`: how the cost grows with the team and with the map.

Teams of 7, 15, 30 and 50 agents on the office (200 x 200 cells) and on 2 x 2 and 4 x 4 offices side
by side (400 x 400 and 800 x 800 cells, `world_sim.maps.TILED`). The communication range of each pair
is the shortest, in half-metre steps, at which Alg. 1 on the prior map needs at most n - 1 relays, so
a chain needs the team (as the paper's 7 agents and 30 m need about 6); a pair where no range does
(a 4 x 4 office has two dozen corners on its shortest route) is reported and skipped. Each pair runs
the first seconds of one Pred trial (`window_s`) in process and, on maps up to 400 x 400 cells, as a
distributed run; cost is wall seconds per tick from tick 0 to the last, in both (the scenario, the
deployment plans and the judgement of solvability are not counted). Plus, per pair, one distance
field and one cold Alg. 1 plan of the team at its start.
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from protocol.config import DEFAULT_FIELDS, FieldBackend, RunConfig, TeamConfig

TEAMS: tuple[int, ...] = (7, 15, 30, 50)
MAPS: tuple[str, ...] = ("office", "office-2x2", "office-4x4")
MAX_RANGE = 60.0  # m: longer than any room or corridor of the office; farther no range is needed
COLUMNS: tuple[str, ...] = (
    "map", "cells", "agents", "c_range", "relays", "fields", "mode", "status", "ticks", "wall_s",
    "s_per_tick", "ticks_per_s", "field_ms", "alg1_cold_ms", "peak_agent_mb", "same_as_inprocess",
)  # fmt: skip
# s a distributed tick may wait for a command: a team this big on 2 cores plans for long, and an
# agent slower than the deadline would be taken for hung and the run would not be the same
SCALE_DEADLINE_S = 900.0
# s an agent's heartbeat may stay silent: dozens of agent processes on 2 cores starve each
# other's heartbeat threads for seconds (at 2 s, 50 agents were taken for hung at tick 0)
SCALE_HANG_S = 120.0


def same_result(a: dict, b: dict) -> bool:
    """Two results of one trial agree in every field but the wall time."""
    drop = ("wall_s",)
    return {k: v for k, v in a.items() if k not in drop} == {k: v for k, v in b.items() if k not in drop}


def range_for(map_name: str, agents: int) -> tuple[float, int] | None:
    """The shortest range (0.5 m steps) at which Alg. 1's chain on the map's prior needs at
    most agents - 1 relay goals, and how many it needs there."""
    from agent.chain import chain_goals
    from agent.fields import FieldCache
    from deploy.trials import door_centres
    from world_sim.maps import load_map

    world = load_map(map_name)
    cache, grid, vias = FieldCache(), world.prior, door_centres(world)
    for c in np.arange(1.0, MAX_RANGE + 0.25, 0.5):
        found = chain_goals(grid, world.base, world.goal, float(c), 10**6, vias, cache)
        if found.ok and len(found.goals) <= agents - 1:
            return float(c), len(found.goals)
    return None


def window_s(cells: int, agents: int) -> float:
    """Simulated seconds a pair runs for: the first 10 s of a trial (every group sees the
    changes and plans: the dearest part), shortened where a tick costs seconds of planning."""
    if cells > 400 * 400:
        return 0.6  # three ticks: at 800 x 800 one tick of 30 agents plans for minutes
    return 10.0 if agents * cells <= 15 * 400 * 400 else 2.0


def config_for(
    map_name: str,
    agents: int,
    c_range: float,
    seed: int,
    time_limit: float,
    fields: FieldBackend = DEFAULT_FIELDS,
) -> RunConfig:
    from deploy.inproc import trial_world_defaults

    base, goal, _ = trial_world_defaults(map_name)
    return RunConfig(
        seed=seed, strategy="pred", map=map_name, base=base, goal=goal, time_limit=time_limit,
        team=TeamConfig(n_agents=agents, c_range=c_range), fields=fields,
    )  # fmt: skip


def kernel_ms(config: RunConfig) -> tuple[float, float]:
    """One distance field from the goal, and one cold Alg. 1 plan of the team at its start (ms),
    on the robots' backend."""
    import time

    from agent.chain import plan_chain
    from agent.fields import FieldCache, distance_field
    from deploy.inproc import trial_world
    from deploy.trials import door_centres, generate

    world = trial_world(config)
    scenario = generate(world, config)
    grid, backend = world.prior, config.fields
    t = time.perf_counter()
    distance_field(grid, world.goal, backend=backend)
    field_ms = (time.perf_counter() - t) * 1e3
    agents = dict(enumerate(scenario.agents))
    t = time.perf_counter()
    plan_chain(
        grid,
        agents,
        world.base,
        world.goal,
        config.team.c_range,
        FieldCache(backend=backend),
        door_centres(world),
    )
    return field_ms, (time.perf_counter() - t) * 1e3


def measure(config: RunConfig, distributed: bool) -> list[dict]:
    from deploy.perf import distributed as distributed_run
    from deploy.perf import loop_rate
    from world_sim.maps import load_map

    shape = load_map(config.map).walls.shape
    field_ms, alg1_ms = kernel_ms(config)
    common = {
        "map": config.map, "cells": shape[0] * shape[1], "agents": config.team.n_agents,
        "fields": config.fields, "c_range": config.team.c_range, "field_ms": round(field_ms, 2),
        "alg1_cold_ms": round(alg1_ms, 1),
    }  # fmt: skip
    r, per_s = loop_rate(config)
    rows = [{
        **common, "mode": "inprocess", "status": r.status, "ticks": r.ticks, "wall_s": round(r.wall_s, 2),
        "s_per_tick": 1.0 / per_s if per_s else None, "ticks_per_s": per_s, "peak_agent_mb": None,
    }]  # fmt: skip
    if distributed:
        d = distributed_run(config, startup_s=None, deadline_s=SCALE_DEADLINE_S, hang_s=SCALE_HANG_S)
        rows.append({
            **common, "mode": "distributed", "status": d["status"], "ticks": d["ticks"], "wall_s": None,
            "s_per_tick": 1.0 / d["ticks_per_s"] if d["ticks_per_s"] else None,
            "ticks_per_s": d["ticks_per_s"],
            "peak_agent_mb": round(d["peak_rss_mb"].get("agent", 0.0)),
            "same_as_inprocess": d["result"] is not None
            and same_result(d["result"], r.model_dump(mode="json")),
        })  # fmt: skip
    return rows


def bench_scale(
    out: Path,
    maps: Sequence[str] = MAPS,
    teams: Sequence[int] = TEAMS,
    seed: int = 0,
    time_limit: float | None = None,
    distributed: bool = True,
    distributed_cells: int = 400 * 400,
    fields: FieldBackend = DEFAULT_FIELDS,
    say: Callable[[str], None] = lambda _msg: None,
) -> list[dict]:
    from world_sim.maps import load_map

    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []
    for map_name in maps:
        for agents in teams:
            found = range_for(map_name, agents)
            if found is None:
                say(
                    f"{map_name}, {agents} agents: no range up to {MAX_RANGE:g} m makes a chain "
                    "of so few; skipped"
                )
                continue
            c_range, relays = found
            say(f"{map_name}, {agents} agents, c_range {c_range:g} m ({relays} relays)")
            cells = int(np.prod(load_map(map_name).walls.shape))
            window = time_limit if time_limit is not None else window_s(cells, agents)
            config = config_for(map_name, agents, c_range, seed, window, fields)
            for row in measure(config, distributed and cells <= distributed_cells):
                rows.append({**row, "relays": relays})
                say(f"  {row['mode']}: {row['ticks_per_s']:.2f} ticks/s ({row['status']})")
            write_csv(rows, out / "scale.csv")
    figure(rows, out / "scale.png")
    return rows


def write_csv(rows: list[dict], path: Path) -> None:
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r[k]) for k in COLUMNS})


def read_csv(path: Path) -> list[dict]:
    def num(v: str):
        if v in ("True", "False"):
            return v == "True"
        return None if v == "" else float(v)

    with path.open() as f:
        return [
            {k: (v if k in ("map", "fields", "mode", "status") else num(v)) for k, v in r.items()}
            for r in csv.DictReader(f)
        ]


def figure(rows: list[dict], path: Path) -> None:
    """Log-log: seconds per tick against team size (a line per map) and against map cells (a
    line per team size); in process solid, distributed dashed; and the cold Alg. 1 plan."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    style = {"inprocess": "-o", "distributed": "--s"}
    maps, teams = sorted({r["map"] for r in rows}), sorted({r["agents"] for r in rows})
    colour = plt.rcParams["axes.prop_cycle"].by_key()["color"]

    def line(ax, pts, fmt, i, label):
        pts = [p for p in sorted(pts) if p[1]]
        if pts:
            ax.plot(*zip(*pts, strict=True), fmt, color=colour[i % len(colour)], label=label)

    for mode, fmt in style.items():
        mine = [r for r in rows if r["mode"] == mode]
        for i, m in enumerate(maps):
            line(
                axes[0],
                [(r["agents"], r["s_per_tick"]) for r in mine if r["map"] == m],
                fmt,
                i,
                f"{m}, {mode}",
            )
        for i, n in enumerate(teams):
            pts = [(r["cells"], r["s_per_tick"]) for r in mine if r["agents"] == n]
            line(axes[1], pts, fmt, i, f"{int(n)} agents, {mode}")
    for i, m in enumerate(maps):
        line(axes[2], {(r["agents"], r["alg1_cold_ms"]) for r in rows if r["map"] == m}, "-o", i, m)
    titles = ("cost per tick against team size", "cost per tick against map size", "one cold Alg. 1 plan")
    xlabels = ("agents", "map cells", "agents")
    ylabels = ("wall s per tick", "wall s per tick", "ms")
    for ax, title, xl, yl in zip(axes, titles, xlabels, ylabels, strict=True):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(title)
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def table_text(rows: list[dict]) -> str:
    head = f"{'map':<11} {'cells':>7} {'agents':>6} {'c m':>5} {'relays':>6} {'mode':<11} {'ticks/s':>8} " \
        f"{'field ms':>8} {'Alg.1 ms':>9} {'agent MB':>8}"  # fmt: skip
    lines = [head]
    for r in rows:
        mb = "" if r.get("peak_agent_mb") in (None, "") else f"{r['peak_agent_mb']:.0f}"
        tps = r["ticks_per_s"]
        lines.append(
            f"{r['map']:<11} {int(r['cells']):>7} {int(r['agents']):>6} {r['c_range']:>5g} "
            f"{int(r['relays']):>6} {r['mode']:<11} {'-' if tps is None else f'{tps:.2f}':>8} "
            f"{r['field_ms']:>8.1f} {r['alg1_cold_ms']:>9.0f} {mb:>8}"
        )
    return "\n".join(lines)
