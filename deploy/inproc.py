"""The in-process reference runner: world, radio core, base and agents on an in-memory bus,
in the deterministic order of the lockstep tick (DESIGN section 3).

Every message crosses the bus encoded, exactly as it would over Zenoh, so this run and the
distributed one feed the brains the same bytes.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from agent.base_station import BaseStation
from agent.brain import Brain
from agent.fields import FieldCache
from deploy.trials import generate, solvable
from protocol.codec import decode, encode
from protocol.comms import BASE
from protocol.config import RunConfig
from protocol.lockstep import AgentLost
from protocol.messages import Command, Fault, Frame, Observation, RxBatch
from protocol.results import TrialResult
from radio.model import Radio, RadioSettings
from world_sim.maps import load_map
from world_sim.scenario import Scenario, mission_of
from world_sim.world import World
from world_sim.worldmap import WorldMap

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


def team_fields(n_agents: int, cache: FieldCache | None = None) -> FieldCache:
    """One field cache for the team: the agents of a group plan on one belief, so they would
    compute the same fields (results are the same: a field is a function of map and source).
    A cache given is grown to the team's size and used."""
    if cache is None:
        return FieldCache(capacity=SHARED_FIELDS * n_agents, max_bytes=SHARED_BYTES)
    cache.capacity = max(cache.capacity, SHARED_FIELDS * n_agents)
    return cache


def run_trial(
    config: RunConfig,
    scenario: Scenario | None = None,
    progress: Callable[[int, int], None] | None = None,
    trace: Trace | None = None,
    kills: Mapping[int, int] | None = None,
    fields: FieldCache | None = None,
) -> TrialResult:
    """`kills` (agent -> tick) ends an agent's process at that tick, as SIGKILL does in the
    distributed run: it stays where it stopped, its radio off, and the others go on.
    `fields`: a field cache to plan with (and to keep), such as one a benchmark worker keeps
    from trial to trial; the results are the same without (a field is a function of map and
    source), only the time differs."""
    start = time.perf_counter()
    fields = team_fields(config.team.n_agents, fields)
    if scenario is None:
        scenario = generate(trial_world(config), config, cache=fields)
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
    tick, observations = world.reset()
    if progress is not None:
        progress(tick.k, config.max_ticks)  # tick 0: what a run's rate is counted from
    inboxes: dict[int, list[Frame]] = {n: [] for n in [BASE, *brains]}
    kills = dict(kills or {})
    while not world.done:
        for i in [i for i, k in kills.items() if k <= tick.k]:
            del kills[i]
            brains.pop(i, None)
            world.inject(AgentLost(i))
            radio.apply(Fault(kind="radio-off", agent=i))
            world.inject(Fault(kind="radio-off", agent=i))
        if trace is not None:
            trace.positions.append([world.positions[i] for i in sorted(world.positions)])
        frames: list[Frame] = []
        commands: dict[int, Command] = {}
        inboxes = {n: inboxes.get(n, []) for n in [BASE, *brains]}
        for i, brain in brains.items():
            obs = decode(encode(observations[i]), Observation)
            rx = decode(encode(RxBatch(k=tick.k, agent=i, frames=inboxes[i])), RxBatch)
            cmd, out = brain.step(obs, rx)
            if trace is not None:
                trace.intercepts += sum(1 for leg in getattr(brain.strategy, "legs", ()) if leg[2] >= 0)
            commands[i] = decode(encode(cmd), Command)
            frames += [Frame(src=i, seq=s, k=tick.k, payload=p) for s, p in enumerate(out)]
        _, base_out = base.step(None, RxBatch(k=tick.k, agent=BASE, frames=inboxes[BASE]))
        frames += [Frame(src=BASE, seq=s, k=tick.k, payload=p) for s, p in enumerate(base_out)]
        tick, observations = world.step(commands)
        if progress is not None:
            progress(tick.k, config.max_ticks)
        positions = {**world.positions, BASE: scenario.world.base}
        inboxes, _ = radio.step(tick.k, frames, positions, world.truth)
    if trace is not None:
        trace.positions.append([world.positions[i] for i in sorted(world.positions)])
        trace.status = dict(world.status)
    judged = solvable(scenario, config, fields)
    return world.result(config.seed, config.strategy, judged, time.perf_counter() - start)


def trial_world_defaults(map_name: str, base=None, goal=None):
    """Base and goal of a run: the user's if given, else the map's own."""
    world = load_map(map_name)
    return (tuple(base) if base else world.base), (tuple(goal) if goal else world.goal)
