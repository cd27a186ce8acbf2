"""`relink scenario export`: a trial's maps and team as .npz, so anyone can check a result
against the true map without relink."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from deploy.inproc import trial_world
from deploy.trials import generate
from protocol.config import RunConfig
from world_sim.scenario import Scenario


def scenario_arrays(scenario: Scenario, config: RunConfig) -> dict[str, np.ndarray]:
    w = scenario.world
    prior = w.prior
    return {
        "prior": prior.occupied.astype(np.uint8),
        "truth": scenario.final_truth.occupied.astype(np.uint8),
        "resolution": np.float64(prior.resolution),
        "origin": np.asarray(prior.origin, dtype=np.float64),
        "base": np.asarray(w.base, dtype=np.float64),
        "goal": np.asarray(w.goal, dtype=np.float64),
        "agents": np.asarray(scenario.agents, dtype=np.float64).reshape(-1, 2),
        "c_range": np.float64(config.team.c_range),
        "v_range": np.float64(config.team.v_range),
        "seed": np.int64(scenario.seed if scenario.seed is not None else -1),
    }


def export_npz(config: RunConfig, out: Path) -> Scenario:
    scenario = generate(trial_world(config), config)
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "wb") as fh:
        np.savez_compressed(fh, **scenario_arrays(scenario, config))
    return scenario
