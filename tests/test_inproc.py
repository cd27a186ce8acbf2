"""The in-process reference runner: determinism, the Full baseline's success and its bound."""

from __future__ import annotations

import math

import pytest

from deploy.export import scenario_arrays
from deploy.inproc import run_trial, trial_world
from deploy.trials import generate, truth_plan
from protocol.config import RunConfig
from protocol.geometry import distance, line_of_sight
from protocol.grid import OccupancyGrid

SOLVABLE_SEED = 8  # office trials: seed 8 has a chain on the true map, seed 95 has none


@pytest.fixture(scope="module")
def office():
    return trial_world(RunConfig())


def test_same_seed_gives_the_same_scenario(office):
    a = generate(office, RunConfig(seed=5))
    b = generate(office, RunConfig(seed=5))
    c = generate(office, RunConfig(seed=6))
    assert a.to_bytes() == b.to_bytes()
    assert a.to_bytes() != c.to_bytes()
    kinds = [e.kind for e in a.events]
    assert kinds.count("door-close") == 3 and kinds.count("door-open") == 5 and kinds.count("obstacle") == 5


def test_trial_changes_really_change_the_map(office):
    sc = generate(office, RunConfig(seed=5))
    assert (sc.final_truth.occupied != office.prior.occupied).sum() > 20
    for ev in sc.events:
        if ev.kind == "obstacle":
            assert all(
                distance(p, (ev.rect[0] + ev.rect[2] / 2, ev.rect[1] + ev.rect[3] / 2)) > 3.0
                for p in sc.agents
            )


def test_same_seed_gives_the_same_result():
    cfg = RunConfig(seed=SOLVABLE_SEED, strategy="full")
    a = run_trial(cfg).model_dump(exclude={"wall_s"})
    b = run_trial(cfg).model_dump(exclude={"wall_s"})
    assert a == b


@pytest.mark.e2e  # eight whole office trials, about 15 s
def test_field_caches_kept_from_trial_to_trial_change_no_result():
    """A benchmark worker keeps its fields between trials, per backend: trials on one building
    share the prior map's (the staging plan, every agent's first plans), and the results stay
    the same, also when the robots plan on `fast` beside a trial made on `skfmm`."""
    kept: dict = {}
    runs = ((SOLVABLE_SEED, "pred", "skfmm"), (SOLVABLE_SEED + 1, "pred", "fast"))
    for n, (seed, strategy, backend) in enumerate(runs):
        cfg = RunConfig(seed=seed, strategy=strategy, fields=backend)
        before = sum(c.computed for c in kept.values())
        warm = run_trial(cfg, fields=kept).model_dump(exclude={"wall_s"})
        fresh: dict = {}
        assert warm == run_trial(cfg, fields=fresh).model_dump(exclude={"wall_s"})
        assert set(fresh) == {"skfmm", backend}  # the trial made on skfmm, the plans on backend
        if n:  # it did serve the later trials
            assert sum(c.computed for c in kept.values()) - before < sum(c.computed for c in fresh.values())


def test_full_succeeds_on_a_solvable_trial_within_its_bound_and_the_chain_holds_on_the_truth(office):
    cfg = RunConfig(seed=SOLVABLE_SEED, strategy="full")
    scenario = generate(office, cfg)
    plan = truth_plan(scenario, cfg)
    assert plan.ok
    result = run_trial(cfg, scenario=scenario)
    assert result.solvable and result.status == "success"
    longest = max(plan.path_length(a) for a in plan.assignment)
    assert result.mission_time_s <= 1.05 * longest / cfg.team.speed + 2 * cfg.dt
    # the chain, checked on the exported truth grid alone
    z = scenario_arrays(scenario, cfg)
    truth = OccupancyGrid(z["truth"].astype(bool), float(z["resolution"]), tuple(z["origin"]))
    hops = [tuple(z["base"])] + [(c.x, c.y) for c in result.chain]
    assert distance(hops[-1], tuple(z["goal"])) <= cfg.team.goal_tolerance
    for a, b in zip(hops, hops[1:], strict=False):
        assert distance(a, b) <= float(z["c_range"]) and line_of_sight(truth, a, b)


def test_full_concludes_infeasible_at_once_on_an_unsolvable_trial(office):
    cfg = RunConfig(seed=95, strategy="full")  # a chain needs 8 robots
    result = run_trial(cfg)
    assert result.solvable is False and result.status == "infeasible"
    assert result.mission_time_s is None and result.chain == []
    assert result.ticks <= 2 and math.isclose(result.distance_m, 0.0)


def test_the_in_process_radio_loses_frames_when_told():
    from deploy.inproc import run_trial
    from protocol.config import RadioConfig

    clean = run_trial(RunConfig(seed=8, strategy="pred", time_limit=20))
    lossy = run_trial(RunConfig(seed=8, strategy="pred", time_limit=20, radio=RadioConfig(loss=0.5)))
    assert clean.model_dump(exclude={"wall_s"}) != lossy.model_dump(exclude={"wall_s"})
