"""`relink bench perf`: what the system costs on this machine, measured.

Three kinds of figure, each from a function that returns plain numbers:

- kernels timed alone on one office trial: a distance field, one Alg. 1 plan cold (no field
  cached) and warm (the same map, the agents moved);
- costs inside real in-process trials, from timers wrapped round the very methods the run calls
  (restored after): Pred's planning step by the number of groups its information shows, the
  world's lidar and a robot's belief update per tick, the runner's ticks per second, the radio
  payload an agent sends per tick;
- the distributed run: a listener beside a launched run (router, world, radio, base and agents as
  OS processes, a secured bus, as users run it) counts ticks, radio latency and bytes on the bus,
  and /proc gives each process's peak memory.
"""

from __future__ import annotations

import math
import os
import platform
import statistics
import tempfile
import threading
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from protocol.config import DEFAULT_FIELDS, FIELD_BACKENDS, FieldBackend, RunConfig
from protocol.results import TrialResult

PERF_SEED = 8  # a trial where the team splits and Pred re-forms the chain (README's first run)
# Pred's planning steps are timed in a trial that replans: in trial 8 the team keeps its
# deployment plan (the news leaves that chain standing), so no step is taken at all
STEP_SEEDS = (3,)  # starts in 3 groups; 417 ticks


def stats_ms(times_s: list[float]) -> dict:
    """Median and p90 in ms of a list of durations in s (None where there are none)."""
    if not times_s:
        return {"median_ms": None, "p90_ms": None, "n": 0}
    ms = np.asarray(times_s) * 1e3
    return {"median_ms": float(np.median(ms)), "p90_ms": float(np.percentile(ms, 90)), "n": len(ms)}


def repeat(fn: Callable[[], object], repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def loop_rate(config: RunConfig) -> tuple[TrialResult, float]:
    """An in-process trial, and its ticks per second from tick 0 to the last, as the distributed
    run's are counted: the scenario, the agents' deployment plans (made before an agent process
    says it is up) and the judgement of the trial's solvability are left out."""
    from deploy.inproc import run_trial

    at: list[float] = []
    result = run_trial(config, progress=lambda _k, _total: at.append(time.perf_counter()))
    return result, (len(at) - 1) / (at[-1] - at[0]) if len(at) > 1 else 0.0


@contextmanager
def timed(owner: object, name: str, sink: list, label: Callable | None = None) -> Iterator[list]:
    """Wrap `owner.name` (a method or function) so that each call appends its duration (s) to sink,
    or (label(self_or_first_arg), duration) when `label` is given; the original is put back."""
    original = getattr(owner, name)

    def wrapper(*args, **kwargs):
        t = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            dt = time.perf_counter() - t
            sink.append(dt if label is None else (label(args[0]), dt))

    setattr(owner, name, wrapper)
    try:
        yield sink
    finally:
        setattr(owner, name, original)


# -- kernels --------------------------------------------------------------------------------
def planning_scene(config: RunConfig | None = None):
    """The first office trial on whose true map Alg. 1 itself places the chain (a failed plan,
    or the fewest-robot search that follows one, would time the wrong thing): (grid, agents,
    base, goal, c_range, seed)."""
    from agent.chain import plan_chain
    from deploy.inproc import trial_world
    from deploy.trials import generate

    config = config or RunConfig(strategy="full")
    world = trial_world(config)
    for seed in range(100):
        cfg = config.model_copy(update={"seed": seed})
        scenario = generate(world, cfg)
        grid, w = scenario.final_truth, scenario.world
        agents = dict(enumerate(scenario.agents))
        if plan_chain(grid, agents, w.base, w.goal, cfg.team.c_range, fewest=False).ok:
            return grid, agents, w.base, w.goal, cfg.team.c_range, seed
    raise RuntimeError("no office trial among seeds 0..99 has an Alg. 1 chain on its true map")


def kernels(repeats: int = 30, config: RunConfig | None = None) -> dict:
    """The kernels on the default backend, and each figure again per backend, beside it
    (`distance_field.fast`, say), timed in turns so that both see the machine's same hour."""
    from agent.chain import plan_chain
    from agent.fields import BACKENDS, FieldCache, distance_field, scikit_fmm_field

    grid, agents, base, goal, c, seed = planning_scene(config)
    moved = {i: (x + 0.4, y) if grid.is_free(x + 0.4, y) else (x, y) for i, (x, y) in agents.items()}

    def full_plan(positions, cache):  # with line 4, every assigned agent's path (lazy otherwise)
        plan = plan_chain(grid, positions, base, goal, c, cache)
        for a in plan.assignment:
            plan.paths[a]
        return plan

    times: dict[str, dict[str, list[float]]] = {b: defaultdict(list) for b in BACKENDS}
    warm_caches = {b: FieldCache(backend=b) for b in BACKENDS}
    plan = {b: full_plan(agents, warm_caches[b]) for b in BACKENDS}["skfmm"]
    library: list[float] = []  # scikit-fmm itself, the library the skfmm backend's march is ported from
    for _ in range(repeats):
        library += repeat(lambda: scikit_fmm_field(grid, goal), 1)
        for b in BACKENDS:
            times[b]["distance_field"] += repeat(lambda b=b: distance_field(grid, goal, backend=b), 1)
            times[b]["alg1_cold"] += repeat(lambda b=b: full_plan(agents, FieldCache(backend=b)), 1)
            times[b]["alg1_warm"] += repeat(lambda b=b: full_plan(moved, warm_caches[b]), 1)
    out = {
        "scene": {
            "seed": seed, "cells": [grid.shape[1], grid.shape[0]], "agents": len(agents),
            "goals": len(plan.goals),
        },
    }  # fmt: skip
    for name in ("distance_field", "alg1_cold", "alg1_warm"):
        out[name] = {**stats_ms(times["skfmm"][name]), **{b: stats_ms(times[b][name]) for b in BACKENDS}}
    out["distance_field"]["scikit-fmm"] = stats_ms(library)
    return out


def split_team(mission, n_groups: int, rng: np.random.Generator, spread: float = 3.0):
    """Start positions where agent 0, alone, sees the others in n_groups - 1 groups (by range
    and line of sight on the prior): clusters round random free centres, redrawn until so."""
    from protocol.comms import comm_graph, components
    from protocol.geometry import line_of_sight

    grid, c = mission.prior, mission.team.c_range
    free = np.argwhere(~grid.occupied)
    n = mission.n_agents

    def free_point():
        r, col = free[rng.integers(len(free))]
        return grid.center_of(int(r), int(col))

    for _ in range(10_000):
        centres = [free_point() for _ in range(n_groups - 1)]
        pos = {0: free_point()}
        for i in range(1, n):
            cx, cy = centres[(i - 1) % len(centres)]
            p = (cx + rng.uniform(-spread, spread), cy + rng.uniform(-spread, spread))
            pos[i] = p if grid.is_free(*p) and line_of_sight(grid, (cx, cy), p) else (cx, cy)
        adj = comm_graph(grid, pos, c)
        others = {i: adj[i] - {0} for i in range(1, n)}
        if not adj[0] and len(components(others)) == n_groups - 1:
            return tuple(pos[i] for i in range(n))
    raise RuntimeError(f"no split of {n} agents into {n_groups} groups found")


def pred_steps(
    groups: tuple[int, ...] = (2, 3, 5),
    repeats: int = 5,
    seed: int = 0,
    fields: FieldBackend = DEFAULT_FIELDS,
) -> dict:
    """One Pred planning step (Alg. 2 and 3: every other group's predicted information and
    plan, then my group's plan) of an agent that sees `groups` groups: cold (no field cached,
    as after news that changed the map) and warm (the same step again)."""
    from dataclasses import replace

    from agent.brain import Brain
    from deploy.inproc import trial_world
    from deploy.trials import generate
    from world_sim.scenario import mission_of

    config = RunConfig(strategy="pred", seed=PERF_SEED, fields=fields)
    scenario = generate(trial_world(config), config)
    mission = mission_of(scenario, config)
    # what changed in the world, seen by agent 0 alone since the split: the others' predicted
    # information lacks it, so their predicted plans are on maps of their own
    prior, truth = scenario.world.prior.occupied, scenario.final_truth.occupied
    news = [(int(r), int(c), bool(truth[r, c]), 1.0, 0) for r, c in np.argwhere(prior != truth)]
    rng = np.random.default_rng(seed)
    out = {}
    for n in groups:
        cold, warm = [], []
        for _ in range(repeats):
            brain = Brain(0, replace(mission, start=split_team(mission, n, rng)))
            brain.belief.merge(news)
            brain.k = 50  # 5 s after the split: the others are predicted on their way
            cold += repeat(lambda b=brain: b.strategy.compute({0}), 1)
            warm += repeat(lambda b=brain: b.strategy.compute({0}), 1)
        out[str(n)] = {"cold": stats_ms(cold), "warm": stats_ms(warm)}
    return out


# -- inside in-process trials ---------------------------------------------------------------
def inprocess(
    seeds: tuple[int, ...] = (PERF_SEED,),
    time_limit: float = 600.0,
    step_seeds: tuple[int, ...] = STEP_SEEDS,
    fields: FieldBackend = DEFAULT_FIELDS,
) -> dict:
    """Pred's planning step by groups, lidar and belief per tick (in the trials of `seeds` and
    `step_seeds`); ticks per second and radio payload (of `seeds`).

    The wrappers add a timer call to each wrapped call: the ticks per second come from runs of
    their own, without them."""
    from agent.belief import Belief
    from agent.brain import Brain
    from agent.strategies.pred import PredStrategy
    from deploy.inproc import run_trial
    from world_sim.world import World

    steps: list[tuple[int, float]] = []
    lidar: list[float] = []
    beliefs: list[float] = []
    sent: list[tuple[int, int]] = []  # (frames, bytes) an agent hands its radio in one tick
    original_step = Brain.step

    def counting_step(self, obs, inbox):
        cmd, out = original_step(self, obs, inbox)
        sent.append((len(out), sum(len(p) for p in out)))
        return cmd, out

    with (
        timed(PredStrategy, "compute", steps, label=lambda s: s.groups_seen),
        timed(World, "_observations", lidar),
        timed(Belief, "observe", beliefs),
    ):
        Brain.step = counting_step
        try:
            for seed in seeds:
                run_trial(RunConfig(seed=seed, strategy="pred", time_limit=time_limit, fields=fields))
        finally:
            Brain.step = original_step
        for seed in step_seeds:
            if seed not in seeds:
                run_trial(RunConfig(seed=seed, strategy="pred", time_limit=time_limit, fields=fields))
    by_groups = defaultdict(list)
    for groups, dt in steps:
        by_groups[groups].append(dt)
    rate = {}
    for strategy in ("full", "pred"):
        r, per_s = loop_rate(
            RunConfig(seed=seeds[0], strategy=strategy, time_limit=time_limit, fields=fields)
        )
        rate[strategy] = {"ticks": r.ticks, "wall_s": r.wall_s, "ticks_per_s": per_s}
    return {
        "seeds": list(seeds),
        "step_seeds": sorted({*seeds, *step_seeds}),
        "pred_step_by_groups": {str(g): stats_ms(by_groups[g]) for g in sorted(by_groups)},
        "world_lidar_per_tick": stats_ms(lidar),
        "belief_update_per_agent_tick": stats_ms(beliefs),
        "ticks_per_s": rate,
        "radio_payload_per_agent_tick": {
            "bytes_mean": float(np.mean([b for _, b in sent])) if sent else 0.0,
            "frames_mean": float(np.mean([f for f, _ in sent])) if sent else 0.0,
        },
    }


# -- the distributed run --------------------------------------------------------------------
def _children_peak_kb() -> dict[str, int]:
    """Peak resident memory (VmHWM, kB) of each descendant of this process (a run's nodes are
    the children of its fork server), keyed role:pid."""
    parents, peaks, cmds = {}, {}, {}
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            status = Path(f"/proc/{pid}/status").read_text()
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        fields = dict(line.split(":", 1) for line in status.splitlines() if ":" in line)
        parents[int(pid)] = int(fields.get("PPid", "0"))
        if "VmHWM" in fields:
            peaks[int(pid)], cmds[int(pid)] = int(fields["VmHWM"].split()[0]), cmd

    def descends(pid: int) -> bool:
        seen = set()
        while pid in parents and pid not in seen:
            seen.add(pid)
            pid = parents[pid]
            if pid == me:
                return True
        return False

    me = os.getpid()
    return {f"{_role(cmds[pid])}:{pid}": kb for pid, kb in peaks.items() if descends(pid)}


def _role(cmd: list[bytes]) -> str:
    words = [w.decode(errors="replace") for w in cmd]
    for role in ("router", "world", "radio", "base", "agent"):
        if role in words:
            return role
    return "forkserver" if "deploy.forkserver" in words else "other"


def distributed(
    config: RunConfig, startup_s: float | None = None, deadline_s: float = 10.0, hang_s: float = 2.0
) -> dict:
    """One launched run, watched: ticks/s from tick 0 to the end (start-up not counted) and the
    intervals between ticks; radio latency per tick, from the Tick reaching this listener to
    the last RxBatch of that tick reaching it, and the radio's own processing time as it
    reports it; bytes on the bus per agent per tick of radio frames sent (tx), delivered (rx)
    and observations; peak memory."""
    from deploy.launcher import LaunchOptions, launch
    from protocol.codec import decode
    from protocol.keys import Keys
    from protocol.messages import LinkGraph
    from protocol.transport.bus import Bus
    from protocol.transport.security import Credentials, write_secrets
    from protocol.transport.session import free_loopback_endpoint

    ep = free_loopback_endpoint()
    n = config.team.n_agents
    secrets = write_secrets(Path(tempfile.mkdtemp(prefix="relink-perf-")) / "secrets", "default", n)
    options = LaunchOptions(
        listen=ep, secrets=secrets, startup_s=startup_s, deadline_s=deadline_s, hang_s=hang_s
    )
    out: dict = {}
    runner = threading.Thread(target=lambda: out.update(result=launch(config, options)))
    runner.start()
    keys = Keys("default")
    tick_at: dict[int, float] = {}
    last_rx: dict[int, float] = defaultdict(float)
    radio_ms: list[float] = []
    volume = {"tx": 0, "rx": 0, "obs": 0}
    peaks: dict[str, int] = {}
    polled = -math.inf
    with Bus("perf", [ep], credentials=Credentials.load(secrets / "monitor.cred")) as bus:
        bus.subscribe(keys.tick(), "tick")
        bus.subscribe(keys.radio_rx("*"), "rx")
        bus.subscribe(keys.radio_tx("*"), "tx")
        bus.subscribe(keys.obs("*"), "obs")
        bus.subscribe(keys.radio_links(), "links")
        bus.subscribe(keys.end(), "end")
        while True:
            d = bus.recv(timeout=120)
            if time.monotonic() - polled > 1.0:
                peaks.update(_children_peak_kb())
                polled = time.monotonic()
            if d is None or d.tag == "end":
                break
            now = d.at  # when it arrived: with dozens of agents this reader falls behind
            if d.tag in volume:
                volume[d.tag] += len(d.payload)
            if d.tag == "tick":
                tick_at[len(tick_at)] = now
            elif d.tag == "rx":
                k = decode(d.payload).k
                last_rx[k] = max(last_rx[k], now)
            elif d.tag == "links":
                radio_ms.append(decode(d.payload, LinkGraph).latency_ms)
        peaks.update(_children_peak_kb())
        end = d.at if d is not None else time.monotonic()
    runner.join()
    ticks = len(tick_at)
    lat = [last_rx[k] - tick_at[k] for k in tick_at if k in last_rx]
    gaps = [tick_at[k + 1] - tick_at[k] for k in range(ticks - 1)]
    per = max(1, ticks) * n
    by_role: dict[str, list[int]] = defaultdict(list)
    for name, kb in peaks.items():
        by_role[name.split(":")[0]].append(kb)
    return {
        "seed": config.seed,
        "strategy": config.strategy,
        "agents": n,
        "status": out["result"].status if "result" in out else "?",
        "result": out["result"].model_dump(mode="json") if "result" in out else None,
        "ticks": ticks,
        "ticks_per_s": (ticks - 1) / (end - tick_at[0]) if ticks > 1 else 0.0,
        # a run's rate moves with the few ticks where agents plan cold; the intervals say which
        "tick_interval": stats_ms(gaps),
        "first_tick_interval_ms": gaps[0] * 1000.0 if gaps else None,
        "delivery": stats_ms(lat),
        "radio_processing_ms_median": statistics.median(radio_ms) if radio_ms else None,
        "bus_bytes_per_agent_tick": {k: v / per for k, v in volume.items()},
        "peak_rss_mb": {role: max(v) / 1024 for role, v in sorted(by_role.items())},
    }


def end_to_end(config: RunConfig) -> float:
    """Wall seconds of `relink run` as a user types it (the CLI's own start-up, the scenario,
    every process started, the trial, everything stopped), on a free loopback port."""
    import subprocess
    import sys

    from protocol.transport.session import free_loopback_endpoint

    args = [sys.executable, "-m", "deploy.cli", "run", "--seed", str(config.seed), "--json"]
    args += ["--strategy", config.strategy, "--fields", config.fields, "--listen", free_loopback_endpoint()]
    args += ["--time-limit", str(config.time_limit)]
    t = time.perf_counter()
    p = subprocess.run(args, capture_output=True, text=True, timeout=600)
    wall = time.perf_counter() - t
    if p.returncode != 0:
        raise RuntimeError(f"relink run failed: {p.stderr.strip().splitlines()[-1:]}")
    return wall


def machine() -> dict:
    return {
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "system": platform.system(),
    }


def perf(repeats: int = 30, seeds: tuple[int, ...] = (PERF_SEED,), time_limit: float = 600.0,
         distributed_run: bool = True, progress: Callable[[str], None] | None = None,
         fields: FieldBackend = DEFAULT_FIELDS) -> dict:  # fmt: skip
    """Every figure; the kernels on both field backends, the rest with the robots on `fields`."""
    say = progress or (lambda _msg: None)
    out = {"machine": machine(), "fields": fields}
    say("kernels: distance field, Alg. 1 cold and warm")
    out["kernels"] = kernels(repeats)
    say("pred planning steps at 2, 3 and 5 groups")
    out["pred_step"] = pred_steps(repeats=max(3, repeats // 3), fields=fields)
    say(f"in-process trials (seeds {', '.join(map(str, sorted({*seeds, *STEP_SEEDS})))})")
    out["inprocess"] = inprocess(seeds, time_limit, fields=fields)
    if distributed_run:
        say("a distributed run (router, world, radio, base, agents as processes)")
        config = RunConfig(seed=seeds[0], strategy="pred", time_limit=time_limit, fields=fields)
        out["distributed"] = distributed(config)
        say(f"relink run --seed {seeds[0]}, end to end")
        out["distributed"]["end_to_end_s"] = end_to_end(config)
    return out


def _ms(s: dict) -> str:
    return "-" if s["median_ms"] is None else f"{s['median_ms']:.1f} / {s['p90_ms']:.1f}"


def table_text(p: dict) -> str:
    """The figures as a table: median / p90 where a figure is a distribution."""
    m, k, i = p["machine"], p["kernels"], p["inprocess"]
    sc = k["scene"]
    field = k["distance_field"]["median_ms"]

    def cold(s: dict) -> str:
        """A cold figure is mostly fields, and the VM's speed varies by hours: in fields too."""
        if not field or s["median_ms"] is None:
            return _ms(s)
        return f"{_ms(s)}  ({s['median_ms'] / field:.1f} fields)"

    rows = [
        ("machine", f"{m['machine']}, {m['cpus']} CPUs, Python {m['python']}"),
        ("the robots' field backend (trials, Pred steps)", p.get("fields", DEFAULT_FIELDS)),
        (f"distance field, {sc['cells'][0]} x {sc['cells'][1]} cells (ms)", _ms(k["distance_field"])),
        (f"Alg. 1 plan, {sc['agents']} agents, {sc['goals']} goals, cold (ms)", cold(k["alg1_cold"])),
        ("Alg. 1 plan, warm: same map, agents moved (ms)", _ms(k["alg1_warm"])),
    ]
    for b in [b for b in FIELD_BACKENDS if b in k["distance_field"]]:
        rows += [
            (f"  backend {b}: distance field / Alg. 1 cold / warm (ms, median)",
             " / ".join(f"{k[n][b]['median_ms']:.2f}" for n in ("distance_field", "alg1_cold", "alg1_warm"))),
        ]  # fmt: skip
    lib = k["distance_field"].get("scikit-fmm")
    if lib and lib["median_ms"]:
        rows.append((
            "  scikit-fmm itself: distance field (ms, median; backends as a share of it)",
            f"{lib['median_ms']:.2f}  ("
            + ", ".join(f"{b} {k['distance_field'][b]['median_ms'] / lib['median_ms']:.2f}x"
                        for b in FIELD_BACKENDS if b in k["distance_field"]) + ")",
        ))  # fmt: skip
    for g, s in p["pred_step"].items():
        rows.append((f"pred planning step, {g} groups, cold (ms)", cold(s["cold"])))
        rows.append((f"pred planning step, {g} groups, warm (ms)", _ms(s["warm"])))
    for g, s in i["pred_step_by_groups"].items():
        rows.append((f"pred planning step in a trial, {g} groups (ms; {s['n']} steps)", _ms(s)))
    rows += [
        ("world lidar, every agent, per tick (ms)", _ms(i["world_lidar_per_tick"])),
        ("belief update per agent per tick (ms)", _ms(i["belief_update_per_agent_tick"])),
    ]
    for strategy, r in i["ticks_per_s"].items():
        rows.append((f"in-process run, {strategy} (ticks/s)", f"{r['ticks_per_s']:.1f}"))
    payload = i["radio_payload_per_agent_tick"]["bytes_mean"]
    rows.append(("radio payload per agent per tick, in process (B)", f"{payload:.0f}"))
    d = p.get("distributed")
    if d:
        b = d["bus_bytes_per_agent_tick"]
        rows += [
            (f"distributed run, {d['strategy']}, {d['agents']} agents (ticks/s)", f"{d['ticks_per_s']:.1f}"),
            ("distributed run, tick to tick (ms)", _ms(d["tick_interval"])),
            ("distributed run, tick 0 to tick 1 (ms)", f"{d['first_tick_interval_ms']:.0f}"),
            (
                "relink run, end to end (s)",
                "-" if d.get("end_to_end_s") is None else f"{d['end_to_end_s']:.1f}",
            ),
            ("radio delivery per tick (ms)", _ms(d["delivery"])),
            ("radio processing per tick (ms, median)", f"{d['radio_processing_ms_median']:.2f}"),
            ("bus bytes per agent per tick: radio sent / delivered", f"{b['tx']:.0f} / {b['rx']:.0f}"),
            ("bus bytes per agent per tick: observations", f"{b['obs']:.0f}"),
        ]
        rows += [(f"peak memory, {role} process (MB)", f"{mb:.0f}") for role, mb in d["peak_rss_mb"].items()]
    width = max(len(r[0]) for r in rows)
    return "\n".join(f"{name:<{width}}  {value}" for name, value in rows)
