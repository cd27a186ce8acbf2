"""The Mission as a robot gets it: what the world says at t = 0 survives the bytes."""

from __future__ import annotations

import msgpack
import pytest

from agent.brain import Brain
from agent.fields import FieldCache
from deploy.inproc import trial_world
from deploy.trials import generate
from protocol.config import RunConfig
from protocol.mission import Mission
from world_sim.scenario import mission_of


@pytest.fixture(scope="module")
def scenario():
    config = RunConfig(seed=3)
    return generate(trial_world(config), config)


@pytest.mark.parametrize("fields", ["skfmm", "fast"])
def test_a_mission_round_trips_with_its_field_engine(scenario, fields):
    mission = mission_of(scenario, RunConfig(seed=3, strategy="search", fields=fields, cycle_fix=False))
    back = Mission.from_bytes(mission.to_bytes())
    assert back.fields == fields and back.strategy == "search" and back.cycle_fix is False
    assert (back.prior.occupied == mission.prior.occupied).all()
    assert (back.base, back.goal, back.start, back.doors, back.team) == (
        mission.base, mission.goal, mission.start, mission.doors, mission.team,
    )  # fmt: skip


def test_a_mission_without_an_engine_plans_on_the_reference(scenario):
    d = msgpack.unpackb(mission_of(scenario, RunConfig(seed=3, fields="fast")).to_bytes(), raw=False)
    del d["fields"]
    assert Mission.from_bytes(msgpack.packb(d, use_bin_type=True)).fields == "skfmm"


def test_a_brain_plans_on_its_missions_engine_and_refuses_a_cache_on_another(scenario):
    mission = mission_of(scenario, RunConfig(seed=3, fields="fast"))
    assert Brain(0, mission).cache.backend == "fast"
    with pytest.raises(ValueError, match="a field cache on 'skfmm' for a mission on 'fast'"):
        Brain(0, mission, FieldCache(backend="skfmm"))
