"""The suite of built-in maps: different floor plans, each one a team of 7 can hold and trials
with closures, openings and obstacles can be drawn on."""

from __future__ import annotations

import pytest

from agent.existence import min_chain
from agent.fields import FieldCache
from deploy.trials import generate
from protocol.config import RunConfig
from tests.procs import relink
from world_sim.maps import BUILTIN_MAPS, SUITE, builtin_text, description, load_map


@pytest.mark.parametrize("name", SUITE)
def test_every_suite_map_is_a_world_file_that_says_what_it_is(name):
    assert builtin_text(name).startswith("# relink built-in map: ")
    assert len(description(name)) > 20 and description(name).endswith(".")


@pytest.mark.parametrize("name", SUITE)
def test_every_suite_map_has_a_chain_on_its_prior_and_doors_for_a_trial(name):
    w = load_map(name)
    config = RunConfig(map=name)
    shut = sum(not d.open for d in w.doors)
    assert len(w.doors) - shut >= config.trial.closures and shut >= config.trial.openings
    chain = min_chain(w.prior, w.base, w.goal, config.team.c_range, config.team.n_agents, FieldCache())
    assert chain is not None and len(chain) < config.team.n_agents  # a robot to spare on the prior


@pytest.mark.parametrize("name", SUITE)
def test_every_suite_map_gives_seeded_trials_that_change_the_map(name):
    w = load_map(name)
    cache = FieldCache()
    for seed in (0, 1):
        sc = generate(w, RunConfig(map=name, seed=seed), cache=cache)
        kinds = [e.kind for e in sc.events]
        assert (
            kinds.count("door-close") == 3 and kinds.count("door-open") == 5 and kinds.count("obstacle") == 5
        )
        assert sc.final_truth.digest != w.prior.digest and len(sc.agents) == 7
    assert generate(w, RunConfig(map=name, seed=0), cache=cache).events != sc.events


def test_relink_maps_lists_every_built_in_with_its_size_and_doors():
    done = relink("maps")
    assert done.returncode == 0, done.stderr
    for name in BUILTIN_MAPS:
        assert f"\n{name}" in "\n" + done.stdout
    assert "wing (suite): a hospital wing" in done.stdout and "26 doors (16 open, 10 closed)" in done.stdout
    bad = relink("maps", "no/such.yaml")
    assert bad.returncode == 2 and bad.stderr.strip() == "relink: error: no/such.yaml: no such map file"
