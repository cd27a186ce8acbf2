"""The suite of built-in maps: different floor plans, each one the team it is drawn for (7, or
the map's own `agents`) can hold, and trials with closures, openings and obstacles can be drawn on."""

from __future__ import annotations

import numpy as np
import pytest

from agent.existence import min_chain
from agent.fields import FieldCache
from deploy.trials import generate
from protocol.config import RunConfig, TeamConfig
from tests.procs import relink
from world_sim.maps import BUILTIN_MAPS, SUITE, builtin_text, description, load_map


@pytest.mark.parametrize("name", SUITE)
def test_every_suite_map_is_a_world_file_that_says_what_it_is(name):
    assert builtin_text(name).startswith(("# relink built-in map: ", "# relink generated map: "))
    assert len(description(name)) > 20 and description(name).endswith(".")


@pytest.mark.parametrize("name", SUITE)
def test_every_suite_map_has_a_chain_on_its_prior_and_doors_for_a_trial(name):
    w = load_map(name)
    config = _drawn_for(w)
    shut = sum(not d.open for d in w.doors)
    assert len(w.doors) - shut >= config.trial.closures and shut >= config.trial.openings
    chain = min_chain(w.prior, w.base, w.goal, config.team.c_range, config.team.n_agents, FieldCache())
    assert chain is not None and len(chain) < config.team.n_agents  # a robot to spare on the prior


@pytest.mark.parametrize("name", SUITE)
def test_every_suite_map_gives_seeded_trials_that_change_the_map(name):
    w = load_map(name)
    cache = FieldCache()
    for seed in (0, 1):
        sc = generate(w, _drawn_for(w, seed), cache=cache)
        kinds = [e.kind for e in sc.events]
        assert (
            kinds.count("door-close") == 3 and kinds.count("door-open") == 5 and kinds.count("obstacle") == 5
        )
        assert sc.final_truth.digest != w.prior.digest and len(sc.agents) == (w.agents or 7)
    assert generate(w, _drawn_for(w, 0), cache=cache).events != sc.events


def _drawn_for(w, seed: int = 0) -> RunConfig:
    return RunConfig(map=w.name, seed=seed, team=TeamConfig(n_agents=w.agents or TeamConfig().n_agents))


def test_a_run_on_a_map_drawn_for_a_team_takes_that_team_unless_told_otherwise(tmp_path):
    """office-2x2 is drawn for 15 robots (7 cannot reach its goal): a run takes them by default."""
    assert load_map("office-2x2").agents == 15 and load_map("office").agents is None
    for extra, n in (((), 15), (("--agents", "20"), 20)):
        out = tmp_path / f"team{n}.npz"
        done = relink("scenario", "export", "--map", "office-2x2", "--seed", "0", "--out", str(out), *extra)
        assert done.returncode == 0, done.stderr
        assert len(np.load(out)["agents"]) == n


def test_relink_maps_lists_every_built_in_with_its_size_and_doors():
    done = relink("maps")
    assert done.returncode == 0, done.stderr
    for name in BUILTIN_MAPS:
        assert f"\n{name}" in "\n" + done.stdout
    assert "wing (suite): a hospital wing" in done.stdout and "26 doors (16 open, 10 closed)" in done.stdout
    bad = relink("maps", "no/such.yaml")
    assert bad.returncode == 2 and bad.stderr.strip() == "relink: error: no/such.yaml: no such map file"
