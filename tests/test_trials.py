"""The trial generator's profiles: `default` changes the world anywhere; `paper` puts each
closure on the route a chain takes at that moment and each obstacle across it at a narrow point,
so that every change forces the next route elsewhere (the paper's share of unsolvable trials)."""

from __future__ import annotations

import pytest

from agent.fields import FieldCache
from deploy.inproc import trial_world
from deploy.trials import _route, generate, solvable
from protocol.config import RunConfig, TeamConfig, TrialConfig
from world_sim.worldfile import parse_world

# A corridor (y 8-12) from the base to the goal, cut by a fire door half way; a room north of
# it with two doors onto the corridor, either side of the fire door: the way round.
SCENE = """
name: cut
size: [40, 20]
resolution: 0.5
origin: [0, 0]
base: [2, 10]
goal: [38, 10]
walls:
  - [0, 0, 40, 1]
  - [0, 19, 40, 1]
  - [0, 0, 1, 20]
  - [39, 0, 1, 20]
  - [0, 7, 40, 1]
  - [0, 12, 40, 1]
  - [20, 8, 1, 4]
doors:
  - {name: fire, rect: [20, 8, 1, 4], open: true}
  - {name: room_w, rect: [8, 12, 2, 1], open: true}
  - {name: room_e, rect: [30, 12, 2, 1], open: true}
"""


def scene_config(profile: str, seed: int) -> RunConfig:
    return RunConfig(
        seed=seed, base=(2.0, 10.0), goal=(38.0, 10.0), team=TeamConfig(n_agents=3),
        trial=TrialConfig(profile=profile, closures=1, openings=0, obstacles=1, obstacle_max=2.0),
    )  # fmt: skip


@pytest.mark.parametrize("seed", range(4))
def test_a_paper_closure_cuts_the_route_and_its_obstacle_stands_on_the_next(seed):
    """The route goes through the fire door: the paper profile closes it (the default one closes
    any of the three), then drops its obstacle across the way round, in the room or a doorway."""
    world = parse_world(SCENE)
    config = scene_config("paper", seed)
    scenario = generate(world, config)
    closes = [e.door for e in scenario.events if e.kind == "door-close"]
    assert closes == ["fire"]
    (rect,) = [e.rect for e in scenario.events if e.kind == "obstacle"]
    round_way = _route(world, world.grid({"fire": False, "room_w": True, "room_e": True}), FieldCache())
    x, y, w, h = rect
    assert any(x <= px <= x + w and y <= py <= y + h for px, py in round_way)


def test_the_default_profile_closes_doors_anywhere():
    world = parse_world(SCENE)
    closed = {
        e.door for s in range(12) for e in generate(world, scene_config("default", s)).events
        if e.kind == "door-close"
    }  # fmt: skip
    assert closed == {"fire", "room_w", "room_e"}


def test_paper_trials_on_the_office_are_unsolvable_far_more_often():
    """Office seeds 0-7: the default profile's trials are all solvable (a chain exists for the
    team where it starts), about half of the paper profile's are not."""
    counts = {}
    for profile in ("default", "paper"):
        config = RunConfig(trial=TrialConfig(profile=profile))
        world, cache = trial_world(config), FieldCache()
        configs = [config.model_copy(update={"seed": s}) for s in range(8)]
        counts[profile] = sum(not solvable(generate(world, c, cache=cache), c, cache) for c in configs)
    assert counts["default"] == 0
    assert 2 <= counts["paper"] <= 6
