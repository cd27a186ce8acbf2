"""The in-process reference runner: world, radio core, base and agents on an in-memory bus,
in the deterministic order of the lockstep tick (DESIGN section 3).

The tick's choreography is protocol.lockstep's, the one the node processes drive over
Zenoh; every message crosses the bus encoded, exactly as it would there, so this run and the
distributed one feed the cores the same bytes.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np

from agent.base_station import BaseStation
from agent.brain import Brain
from agent.fields import Backend, FieldCache
from deploy.trials import generate, solvable
from protocol.codec import decode, encode
from protocol.comms import BASE
from protocol.config import REFERENCE_FIELDS, RunConfig
from protocol.lockstep import RadioSide, WorldSide, frames_of
from protocol.messages import Command, Message
from protocol.results import TrialResult
from radio.model import Radio, RadioSettings
from world_sim.maps import load_map
from world_sim.scenario import Scenario, mission_of
from world_sim.world import World
from world_sim.worldmap import WorldMap

M = TypeVar("M", bound=Message)
SHARED_FIELDS = 48  # fields kept per agent in the team's shared cache (an agent's own keeps 128)
SHARED_BYTES = 512 * 2**20  # and no more than this much of them


@dataclass
class Trace:
    """What a run leaves for plots: positions per tick, the final chain."""

    positions: list[list[tuple[float, float]]] = field(default_factory=list)
    status: dict[int, str] = field(default_factory=dict)  # each agent's last reported status
    intercepts: int = 0  # interception legs planned (Pred), counted over every agent and tick


def trial_world(config: RunConfig) -> WorldMap:
    """The map of a run, with the run's base and goal (the CLI fills them from the map's own)."""
    return load_map(config.map, base=tuple(config.base), goal=tuple(config.goal))


def team_fields(
    n_agents: int, cache: FieldCache | None = None, backend: Backend = REFERENCE_FIELDS
) -> FieldCache:
    """One field cache for the team: the agents of a group plan on one belief, so they would
    compute the same fields (results are the same: a field is a function of map and source).
    A cache given is grown to the team's size and used; it must march on `backend`."""
    if cache is None:
        return FieldCache(capacity=SHARED_FIELDS * n_agents, max_bytes=SHARED_BYTES, backend=backend)
    if cache.backend != backend:
        raise ValueError(f"a field cache on {cache.backend!r} given for a team planning on {backend!r}")
    cache.capacity = max(cache.capacity, SHARED_FIELDS * n_agents)
    return cache


def wire(msg: M) -> M:
    """A message as its receiver gets it: encoded and decoded again."""
    return decode(encode(msg), type(msg))


def run_trial(
    config: RunConfig,
    scenario: Scenario | None = None,
    progress: Callable[[int, int], None] | None = None,
    trace: Trace | None = None,
    kills: Mapping[int, int] | None = None,
    fields: dict[str, FieldCache] | None = None,
) -> TrialResult:
    """`kills` (agent -> tick) ends an agent's process at that tick, as SIGKILL does in the
    distributed run: it stays where it stopped, its radio off from the next tick (the world
    side stamps the radio-off into the next Tick), and the others go on.
    `fields`: field caches by backend to plan with (and to keep, filled in), such as those a
    benchmark worker keeps from trial to trial; the results are the same without (a field is
    a function of map, source and backend), only the time differs. The trial is made and
    judged on REFERENCE_FIELDS, the robots plan on `config.fields`: one trial, whichever engine."""
    start = time.perf_counter()
    caches = {} if fields is None else fields
    for backend in dict.fromkeys((REFERENCE_FIELDS, config.fields)):
        caches[backend] = team_fields(config.team.n_agents, caches.get(backend), backend)
    truth_fields, fields = caches[REFERENCE_FIELDS], caches[config.fields]
    if scenario is None:
        scenario = generate(trial_world(config), config, cache=truth_fields)
    ideal = config.strategy == "full"
    world = World(scenario, config, reveal_truth=ideal)
    mission = mission_of(scenario, config)
    brains = {i: Brain(i, mission, fields) for i in range(mission.n_agents)}
    for brain in brains.values():
        brain.prepare()  # as an agent process does before it says it is up
    base = BaseStation(mission)
    air = config.radio
    settings = RadioSettings(loss=air.loss, latency=air.latency, bandwidth=air.bandwidth)
    # the radio process draws its losses from a generator of the trial's seed: so does this
    radio = Radio(config.team.c_range, ideal=ideal, settings=settings, rng=np.random.default_rng(config.seed))
    world_side, radio_side = WorldSide(mission.n_agents), RadioSide(radio, mission.base)

    def send(cmd: Command, outbox: list[bytes]) -> None:
        """A node's answer: its frames to the radio, its Command to the world."""
        for frame in frames_of(cmd.agent, cmd.k, outbox):
            radio_side.take_frame(wire(frame))
        world_side.take(wire(cmd))

    tick, observations = world.reset()
    if progress is not None:
        progress(tick.k, config.max_ticks)  # tick 0: what a run's rate is counted from
    kills = dict(kills or {})
    while not world.done:
        for i in [i for i, k in kills.items() if k <= tick.k]:
            del kills[i]
            brains.pop(i, None)
            for event in world_side.lose(i):
                world.inject(event)
        if trace is not None:
            trace.positions.append([world.positions[i] for i in sorted(world.positions)])
        radio_side.take_tick(wire(tick))
        if not radio_side.complete(radio_side.pending):  # in one process every frame is in
            raise RuntimeError(f"tick {tick.k}: frames {tick.frames_sent} announced, not all sent")
        batches, _ = radio_side.deliver(world.truth)
        rx = {batch.agent: wire(batch) for batch in batches}
        world_side.open(tick.k)
        for i, brain in brains.items():
            cmd, out = brain.step(wire(observations[i]), rx[i])
            if trace is not None:
                trace.intercepts += sum(1 for leg in brain.strategy.legs if leg.intercepts)
            send(cmd, out)
        send(*base.step(None, rx[BASE]))
        tick, observations = world.step(world_side.moves())
        tick = world_side.next_tick(tick)
        if progress is not None:
            progress(tick.k, config.max_ticks)
    if trace is not None:
        trace.positions.append([world.positions[i] for i in sorted(world.positions)])
        trace.status = dict(world.status)
    judged = solvable(scenario, config, truth_fields)
    return world.result(config.seed, config.strategy, judged, time.perf_counter() - start)


def trial_world_defaults(map_name: str, base=None, goal=None):
    """Base and goal of a run: the user's if given, else the map's own (a map_server map may
    have none of its own: then the user's are needed); and the team the map is drawn for, or
    None."""
    world = load_map(map_name, base=tuple(base) if base else None, goal=tuple(goal) if goal else None)
    return (tuple(base) if base else world.base), (tuple(goal) if goal else world.goal), world.agents
